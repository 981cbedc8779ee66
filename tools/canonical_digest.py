"""Digests of the canonical outputs, to show that a refactor changed no bit.

Run on two checkouts (``PYTHONPATH=<checkout>/backend python tools/canonical_digest.py``) and compare the
printed lines: a refactor that keeps behaviour prints the same digests. The cases are the README's quick
start, a jittered BCC lattice in a non-convex domain, the paper's 3-site unit cell (shell, stretch,
elasticity tensor, site Jacobian), a graded-infill sample config, and the strut frame of a BCC cell.
"""
import hashlib
import json
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

import starvoronoi as sv

ROOT = Path(__file__).resolve().parents[1]


def digest(name, *arrays):
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    print(f"{name:32s} {h.hexdigest()[:20]}")


def quick_start():
    rng = np.random.default_rng(0)
    sites = rng.uniform(0.1, 0.9, (20, 3))
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3))
               .with_radii(rng.uniform(0.6, 1.4, 12)) for _ in sites]
    d = sv.voronoi(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))
    digest("quick_start.diagram", d.vertices, d.interfaces, d.interface_sites, d.boundary,
           d.boundary_sites, d.vertex_types, d.vertex_planes)
    digest("quick_start.jacobian", d.jacobian().toarray())


def l_shaped_domain():
    # an L-shaped prism: the unit cube without the corner block [0.5,1]x[0.5,1]x[0,1]
    v = np.array([[0, 0, 0], [1, 0, 0], [1, .5, 0], [.5, .5, 0], [.5, 1, 0], [0, 1, 0]], float)
    top = v + [0, 0, 1]
    verts = np.vstack([v, top])
    bottom = [[0, 2, 1], [0, 3, 2], [0, 5, 3], [3, 5, 4]]
    faces = [list(f) for f in bottom] + [[a + 6, c + 6, b + 6] for a, b, c in bottom]
    for i in range(6):
        j = (i + 1) % 6
        faces += [[i, j, j + 6], [i, j + 6, i + 6]]
    domain = sv.Domain(verts, np.array(faces))
    rng = np.random.default_rng(3)
    sites = rng.uniform(0.05, 0.45, (12, 3)) * [1, 1, 2]
    d = sv.voronoi(sites, sv.Metric.octahedron().rotated([0.3, 0.2, 0.1]), domain)
    digest("l_domain.diagram", d.vertices, d.interfaces, d.interface_sites, d.boundary, d.boundary_sites)


def paper_cell():
    sites = np.array([[0.1, 0.2, -0.3], [-0.25, 0.05, 0.2], [0.3, -0.35, 0.0]]) * 0.01
    metrics = [sv.Metric.icosahedron(), sv.Metric.cube().rotated([0.2, 0.4, 0.1]),
               sv.Metric.subdivided_octahedron()]
    cell = sv.UnitCell(sites, metrics, size=0.01)
    shell = cell.shell_mesh()
    digest("paper_cell.shell", shell.vertices, shell.triangles)
    sim = sv.Homogenization(shell, sv.Material())
    r = sim.stretch([1, 0, 0], 0.01)
    digest("paper_cell.stretch", np.array([r.energy]), r.F)
    digest("paper_cell.tensor", sim.elasticity_tensor())
    net = cell.strut_network()
    digest("paper_cell.struts", net.nodes, net.edges)


def bcc_frame():
    cell = sv.UnitCell([[-0.0025] * 3, [0.0025] * 3], sv.Metric.octahedron(), size=0.01)
    net = cell.strut_network()
    frame = sv.FrameHomogenization(net, sv.Material(), radius=2e-4)
    digest("bcc.frame_tensor", frame.elasticity_tensor())


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in sorted(value.items())
                if not any(w in k for w in ("time", "timing", "second", "elapsed", "dir", "path", "files", "code_version"))}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def digest_folder(name, folder):
    h = hashlib.sha256()
    for path in sorted(Path(folder).rglob("*")):
        if path.suffix == ".json":
            h.update(json.dumps(_without_timings(json.loads(path.read_text())), sort_keys=True).encode())
        elif path.suffix == ".npz":     # a zip: its member times differ from run to run
            with np.load(path) as arrays:
                for key in sorted(arrays.files):
                    h.update(key.encode() + np.ascontiguousarray(arrays[key]).tobytes())
        elif path.suffix in (".obj", ".ply", ".stl", ".npy"):
            h.update(path.read_bytes())
    print(f"{name:32s} {h.hexdigest()[:20]}")


def grading_and_design():
    from starvoronoi.design.run import run_optimization
    from starvoronoi.grading.run import run_grading

    with tempfile.TemporaryDirectory() as tmp:
        run_grading(ROOT / "sample_files/grading/l_shape_small.toml", Path(tmp) / "grading")
        digest_folder("grading.l_shape_small", Path(tmp) / "grading")
        config = tomllib.loads((ROOT / "sample_files/design/table2_axial.toml").read_text())
        config["objective"]["directions"] = 6
        config["objective"]["model"] = "linear"
        config["optimizer"]["max_iterations"] = 2
        config.pop("output", None)
        run_optimization(config, Path(tmp) / "design")
        digest_folder("design.table2_axial_2it", Path(tmp) / "design")


def cases():
    quick_start()
    l_shaped_domain()
    paper_cell()
    bcc_frame()
    grading_and_design()


if __name__ == "__main__":
    sys.exit(cases())
