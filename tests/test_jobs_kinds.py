"""The job kinds of ``starvoronoi.jobs`` (run in-process) against the backend called directly."""

import threading

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading, specs
from starvoronoi.geometry.orientation import orient_pieces
from starvoronoi.jobs import JOB_KINDS, run
from starvoronoi.mechanics import sphere_directions


def run_job(kind, params, inputs=None, out_dir=None, stop=None, on_event=None):
    """The events of one job run in this process; the last one is its outcome."""
    events = []

    def emit(event):
        events.append(event)
        if on_event is not None:
            on_event(event)

    run({"job": "t", "kind": kind, "params": params, "inputs": inputs or {},
         "out_dir": None if out_dir is None else str(out_dir)}, emit, stop or threading.Event(), JOB_KINDS)
    return events


def outcome(kind, params, **kwargs):
    events = run_job(kind, params, **kwargs)
    assert events[-1]["event"] == "result", events[-1]
    return events[-1]


def load(path):
    with np.load(path) as archive:
        return {key: archive[key] for key in archive.files}


# ------------------------------------------------------------------ specs


def test_metric_spec_scale_rotation_and_random_radii():
    base = sv.Metric.icosahedron()
    euler = [0.3, -0.2, 1.1]
    metric = specs.metric_from_spec({"shape": "icosahedron", "euler": euler, "scale": [2.0, 1.0, 0.5]})
    radii = np.linalg.norm(base.directions * [2.0, 1.0, 0.5], axis=1)
    np.testing.assert_allclose(metric.vertices, base.with_radii(radii).rotated(euler).vertices, atol=1e-15)
    per_site = specs.metrics_from_spec({"radii": {"random": [0.5, 1.5]}, "euler": "random", "seed": 4}, 3)
    assert len({m.vertices.tobytes() for m in per_site}) == 3
    for m in per_site:
        assert np.all((m.radii >= 0.5 - 1e-12) & (m.radii <= 1.5 + 1e-12))
    again = specs.metrics_from_spec({"radii": {"random": [0.5, 1.5]}, "euler": "random", "seed": 4}, 3)
    assert all(np.array_equal(a.vertices, b.vertices) for a, b in zip(per_site, again))
    shared = specs.metrics_from_spec({"shape": "cube"}, 4)
    assert all(m is shared[0] for m in shared)


@pytest.mark.parametrize("spec, words", [
    ({"shape": "dodecahedron"}, "metric.shape"),
    ({"radii": [1.0, 2.0]}, "12 vertices"),
    ({"euler": "sometimes"}, "metric.euler"),
    ({"scale": [1.0, 0.0, 1.0]}, "metric.scale"),
    ({"rotation": [0, 0, 0]}, "unknown keys"),
    ({"radii": {"random": [1.5, 0.5]}}, "0 < lo <= hi"),
])
def test_bad_metric_specs_name_the_problem(spec, words):
    with pytest.raises(ValueError, match=words):
        specs.metric_from_spec(spec)


def test_explicit_cell_spec_rebuilds_the_same_shell():
    size = 0.01
    sites = np.array([[-0.004, -0.003, -0.002], [0.001, 0.002, 0.0015], [0.003, -0.001, 0.004]])
    euler = [[0.1, 0.2, 0.3], [1.0, -0.5, 0.2], [0.0, 2.0, -1.0]]
    radii = [list(np.linspace(0.8, 1.2, 12)), [1.0] * 12, list(np.linspace(1.1, 0.9, 12))]
    spec = {"sites": sites.tolist(), "size": size,
            "metric": [{"shape": "icosahedron", "euler": e, "radii": r} for e, r in zip(euler, radii)]}
    _, shell = specs.shell_from_spec(spec)
    base = sv.Metric.icosahedron()
    direct = sv.UnitCell(sites, [base.with_radii(r).rotated(e) for e, r in zip(euler, radii)], size).shell_mesh()
    np.testing.assert_array_equal(shell.vertices, direct.vertices)
    np.testing.assert_array_equal(shell.triangles, direct.triangles)
    # merge_tolerance 0: the exact diagram (not the default merging)
    _, exact = specs.shell_from_spec({**spec, "merge_tolerance": 0})
    np.testing.assert_array_equal(exact.vertices, sv.UnitCell(sites, [base.with_radii(r).rotated(e) for e, r in
                                                                     zip(euler, radii)], size)
                                  .shell_mesh(merge_tolerance=0).vertices)
    with pytest.raises(ValueError, match="either lattice or sites"):
        specs.cell_sites({"sites": sites.tolist(), "lattice": "bcc"})
    with pytest.raises(ValueError, match="2 metric specs for 3 sites"):
        specs.cell_from_spec({**spec, "metric": spec["metric"][:2]})


# ------------------------------------------------------------------ mechanics jobs


def _bcc_cell(size=0.01):
    return sv.UnitCell.bcc(sv.Metric.icosahedron(), size).shell_mesh(exclude_self=True)


def test_stretch_positions_are_the_equilibrium_of_the_tiled_block():
    strains = [0.02, 0.05]
    params = {"cell": {"lattice": "bcc"}, "direction": [1.0, 0.5, 0.0], "strains": strains}
    one = load(outcome("stretch", {**params, "tiles": 1})["files"]["deformation"])
    two = load(outcome("stretch", {**params, "tiles": 2})["files"]["deformation"])
    shell = _bcc_cell()
    simulation = sv.Homogenization(shell, sv.Material())
    first = simulation.stretch([1.0, 0.5, 0.0], strains[0])
    # k = 1: the block is the cell itself; match its vertices by rest position, compare with the solver's x
    order = np.array([np.argmin(np.linalg.norm(shell.vertices - p, axis=1)) for p in one["rest"]])
    np.testing.assert_allclose(one["rest"], shell.vertices[order], atol=1e-15)
    np.testing.assert_allclose(one["positions"][0], first.x[order], atol=1e-9 * shell.size)
    np.testing.assert_allclose(one["F"][0], first.F, atol=1e-9)
    np.testing.assert_allclose(one["energy"][0], first.energy, rtol=1e-8)
    # k = 2: a vertex one lattice vector a e away from another is deformed by F a e away from it
    rest, moved = two["rest"], two["positions"]
    a = shell.size
    checked = 0
    for axis in range(3):
        shifted = rest + a * np.eye(3)[axis]
        for v in range(len(rest)):
            w = np.flatnonzero(np.linalg.norm(rest - shifted[v], axis=1) < 1e-12)
            if w.size:
                for step in range(len(strains)):
                    np.testing.assert_allclose(moved[step, w[0]] - moved[step, v], two["F"][step] @ (a * np.eye(3)[axis]),
                                               atol=1e-9 * a)
                checked += 1
    assert checked > len(rest)
    np.testing.assert_array_equal(two["strains"], strains)
    assert np.all(np.diff(two["energy"]) > 0)


def test_profile_energies_mesh_and_deviation():
    count = 10
    result = outcome("profile", {"cell": {"lattice": "bcc"}, "directions": count, "linear": True})
    profile = load(result["files"]["profile"])
    simulation = sv.Homogenization(_bcc_cell(), sv.Material())
    direct = simulation.stiffness_profile(sphere_directions(count), 0.01, linear=True)
    np.testing.assert_allclose(profile["directions"], direct.directions)
    np.testing.assert_allclose(profile["energy"], direct.energy, rtol=1e-10)
    np.testing.assert_allclose(profile["deviation"], direct.energy / direct.energy.mean() - 1.0, rtol=1e-10)
    assert result["summary"]["target"] == pytest.approx(direct.energy.mean())
    # the hull is closed and faces outward
    t = profile["triangles"]
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert np.all(uses == 2) and len(np.unique(t)) == count
    corners = profile["directions"][t]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.all(np.einsum("ij,ij->i", normals, corners.mean(axis=1)) > 0)
    fixed = load(outcome("profile", {"cell": {"lattice": "bcc"}, "directions": count, "linear": True,
                                     "target": 1e-3})["files"]["profile"])
    np.testing.assert_allclose(fixed["deviation"], direct.energy / 1e-3 - 1.0, rtol=1e-10)


def test_backend_errors_reach_the_event_stream():
    # one site with interface exclusion leaves no face: the backend's ValueError, word for word
    event = run_job("stretch", {"cell": {"lattice": "sc"}, "steps": 2})[-1]
    assert event["event"] == "error" and event["type"] == "ValueError"
    assert "exclude_self removes every face" in event["message"]
    event = run_job("profile", {"cell": {"lattice": "bcc"}, "directions": 3})[-1]
    assert event["event"] == "error" and "at least 4" in event["message"]


# ------------------------------------------------------------------ infills


@pytest.fixture
def box_domain(tmp_path):
    box = sv.Box([0.0, 0.0, 0.0], [1.0, 0.8, 0.6])
    path = tmp_path / "domain.npz"
    np.savez(path, vertices=box.vertices, faces=box.faces)
    return box, str(path)


def test_bounded_infill_is_the_bounded_diagram(box_domain):
    box, path = box_domain
    metric = {"shape": "octahedron", "euler": [0.2, 0.4, 0.1]}
    result = outcome("infill", {"layout": {"kind": "random", "count": 12, "seed": 3},
                                "field": {"kind": "constant", "metric": metric}}, inputs={"domain": path})
    infill = load(result["files"]["infill"])
    sites = grading.random_layout(sv.Domain(box.vertices, box.faces), 12, 3).sites
    np.testing.assert_array_equal(infill["sites"], sites)
    d = sv.voronoi(sites, sv.Metric.octahedron().rotated([0.2, 0.4, 0.1]), box)
    assert len(infill["triangles"]) == len(d.interfaces) + len(d.boundary)
    assert len(infill["vertices"]) == len(np.unique(np.vstack([d.interfaces, d.boundary])))
    np.testing.assert_array_equal(np.sort(infill["cells"]),
                                  np.sort(np.concatenate([d.interface_sites[:, 0], d.boundary_sites])))
    assert result["summary"]["excluded"] == 0


def test_graded_infill_with_ranges_and_exclusion(box_domain):
    box, path = box_domain
    ranges = [{"hi": 0.3, "metric": {}}, {"lo": 0.7, "metric": {"scale": [1.4, 1.0, 1.0]}}]
    params = {"layout": {"kind": "lattice", "lattice": "bcc", "cell_size": 0.2, "origin": [0.1, 0.1, 0.1]},
              "field": {"kind": "ranges", "axis": "x", "ranges": ranges}, "exclusion": "same_metric", "skin": False}
    result = outcome("infill", params, inputs={"domain": path})
    infill = load(result["files"]["infill"])
    domain = sv.Domain(box.vertices, box.faces)
    layout = grading.lattice_layout(domain, "bcc", 0.2, [0.1, 0.1, 0.1])
    base = sv.Metric.icosahedron()
    stretched = base.with_radii(np.linalg.norm(base.directions * [1.4, 1.0, 1.0], axis=1))
    direct = grading.graded_infill(domain, layout, grading.AxisRanges([base, stretched], [[-np.inf, 0.3], [0.7, np.inf]]),
                                   "same_metric")
    shell = direct.shell(skin=False)
    np.testing.assert_array_equal(infill["vertices"], shell.vertices)
    np.testing.assert_array_equal(infill["triangles"], orient_pieces(shell.vertices, shell.triangles))
    np.testing.assert_array_equal(infill["metric_index"], direct.metric_index)
    assert result["summary"]["excluded"] == int(direct.excluded.sum()) > 0
    assert result["summary"]["distinct_metrics"] > 2  # the blend between the ranges


def test_infill_errors_name_the_input(box_domain, tmp_path):
    _, path = box_domain
    open_mesh = tmp_path / "open.npz"
    np.savez(open_mesh, vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    bad = [({}, {"domain": str(open_mesh)}, "domain"),
           ({"layout": {"kind": "hexagonal"}}, {"domain": path}, "layout.kind"),
           ({"field": {"kind": "points", "points": []}}, {"domain": path}, "non-empty"),
           ({}, {}, "needs the input 'domain'")]
    for params, inputs, words in bad:
        event = run_job("infill", params, inputs=inputs)[-1]
        assert event["event"] == "error" and words in event["message"], (words, event)


def test_grade_job_runs_a_config_on_a_given_domain(box_domain, tmp_path):
    box, path = box_domain
    config = tmp_path / "grade.toml"
    config.write_text("""
name = "small"
[domain]
box = { lo = [0, 0, 0], hi = [2, 2, 2] }
[layout]
lattice = "bcc"
cell_size = 0.25
origin = [0.125, 0.125, 0.125]
[metrics.A]
shape = "octahedron"
[metrics.B]
shape = "octahedron"
radii = [1.3, 1.3, 0.8, 0.8, 1.0, 1.0]
[field]
kind = "ranges"
ranges = [{ metric = "A", hi = 0.3 }, { metric = "B", lo = 0.7 }]
[infill]
formats = ["ply"]
[stiffness]
enabled = false
""")
    result = outcome("grade", {"config_file": str(config)}, inputs={"domain": path}, out_dir=tmp_path / "run")
    infill = load(result["files"]["infill"])
    # the run used the given box (inside [0, 1] x [0, 0.8] x [0, 0.6]), not the config's
    assert np.all(infill["vertices"].max(axis=0) <= [1.0, 0.8, 0.6])
    assert len(infill["triangles"]) == result["summary"]["shell_triangles"]
    assert infill["cells"].max() < result["summary"]["sites"] == len(infill["sites"])
    assert len(np.unique(infill["metric_index"])) == result["summary"]["distinct_metrics"] > 2
    assert (tmp_path / "run" / "result.json").is_file()


# ------------------------------------------------------------------ design


def test_optimize_cancel_keeps_the_best_design_and_resume_finishes(tmp_path):
    config = {"name": "t", "cell": {"sites": 1, "metric": "icosahedron", "seed": 1}, "mesh": {"exclude_self": False},
              "objective": {"type": "profile", "target": "isotropic", "directions": 4, "model": "linear"},
              "optimizer": {"max_iterations": 3}, "output": {"plots": False}}
    stop = threading.Event()

    def on_event(event):  # stop once the start design is evaluated
        if event["event"] == "progress" and event.get("iteration") == 0:
            stop.set()

    events = run_job("optimize", {"config": config, "tiles": 2}, out_dir=tmp_path, stop=stop, on_event=on_event)
    cancelled = events[-1]
    assert cancelled["event"] == "cancelled"
    mesh = load(cancelled["files"]["mesh"])
    spec = cancelled["summary"]["cell"]
    assert cancelled["summary"]["status"] == "stopped"
    # the cell spec rebuilds exactly the mesh that was sent (public API only)
    metrics = [getattr(sv.Metric, m["shape"])().with_radii(m["radii"]).rotated(m["euler"]) for m in spec["metric"]]
    shell = sv.UnitCell(spec["sites"], metrics, spec["size"]).shell_mesh(exclude_self=False)
    vertices, triangles = shell.tiled(2)
    np.testing.assert_array_equal(mesh["vertices"], vertices)
    np.testing.assert_array_equal(mesh["triangles"], triangles)
    # resume the same run to its end
    config["optimizer"]["max_iterations"] = 1
    done = run_job("optimize", {"config": config, "resume": True, "tiles": 1}, out_dir=tmp_path)[-1]
    assert done["event"] == "result", done
    assert done["summary"]["iterations"] == 1
    assert done["summary"]["objective_final"] <= done["summary"]["objective_initial"]
    again = run_job("optimize", {"config": config}, out_dir=tmp_path)[-1]
    assert again["event"] == "error" and "resume" in again["message"]


def test_optimize_progress_fraction_spans_every_start(tmp_path):
    """Three starts of two iterations: start k's iteration i is (2 k + i) / 6 of the job, not i / 2 again."""
    config = {"name": "t", "cell": {"sites": 2, "metric": "octahedron", "seed": 3},
              "objective": {"type": "auxetic_l1"}, "optimizer": {"max_iterations": 2, "starts": 3},
              "output": {"plots": False}}
    events = run_job("optimize", {"config": config}, out_dir=tmp_path)
    assert events[-1]["event"] == "result", events[-1]
    progress = [e for e in events if e["event"] == "progress"]
    assert [e["iteration"] for e in progress] == [0, 1, 2] * 3
    assert [e["fraction"] for e in progress] == pytest.approx([(2 * k + i) / 6 for k in range(3) for i in range(3)])
    assert [e["message"][:len("start 2/3")] for e in progress[3:6]] == ["start 2/3"] * 3


def test_printable_infill_is_its_walls_and_its_parts_skin_and_stops_when_asked(tmp_path):
    """The ``printable`` job of an infill mesh (walls and skin triangles, as the add-on's object holds them)
    and its part: the backend's infill solid (skin from the diagram's boundary, not the part's faces)."""
    domain = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    sites = grading.random_layout(domain, 6, 2).sites
    d = sv.voronoi(sites, sv.Metric.octahedron(), domain)
    inputs = {"infill": str(tmp_path / "infill.npz"), "domain": str(tmp_path / "domain.npz")}
    np.savez(inputs["infill"], vertices=d.vertices, triangles=np.vstack([d.interfaces, d.boundary]))
    np.savez(inputs["domain"], vertices=domain.vertices, faces=domain.faces)
    done = outcome("printable", {"thickness": 0.04}, inputs=inputs)
    expected = grading.graded_infill(domain, sites, sv.Metric.octahedron(), exclusion="none").solid(0.04)
    assert done["summary"]["volume"] == pytest.approx(expected.volume, rel=1e-9)
    assert done["summary"]["bodies"] == 1
    stop = threading.Event()

    def on_event(event):
        if event["event"] == "progress":
            stop.set()

    stopped = run_job("printable", {"thickness": 0.04}, inputs=inputs, stop=stop, on_event=on_event)[-1]
    assert stopped["event"] == "cancelled"
    bad = run_job("printable", {"thickness": 0.04, "chamfer": 0.01}, inputs=inputs)[-1]
    assert bad["event"] == "error" and "an infill is one part" in bad["message"]
