"""Overhead of the background-job protocol (``starvoronoi.jobs``) and of turning results into Blender meshes.

    .venv/bin/python benchmarks/jobs.py [--tiles 3] [--repeats 3] [--no-blender]

For a BCC icosahedron cell tiled k x k x k and a 5-step stretch test of it, prints the time of
(a) the backend called directly, (b) the same job through ``starvoronoi.jobs.run`` in this process (spec
parsing, .npz files), (c) through the protocol in a fresh ``python -m starvoronoi.jobs`` process (interpreter
start, imports, Numba cache loading included) and (d) as a second job of an already running server, each as
a ratio to (a). With Blender (the bpy module) it also times building the object from the result (mesh,
attributes, colours) and adding the shape keys, against (a).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import starvoronoi as sv
from starvoronoi.jobs import run
from timing import best_of  # benchmarks/timing.py

REPO = Path(__file__).resolve().parents[1]


def direct_cell(k):
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    return shell.tiled(k, return_sources=True)


def direct_stretch(k):
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    simulation = sv.Homogenization(shell, sv.Material())
    vertices, _, sources = shell.tiled(k, return_sources=True)
    shifts = np.rint((vertices - shell.vertices[sources]) / shell.size)
    previous, positions = None, []
    for strain in 0.1 * np.arange(1, 6) / 5:
        previous = simulation.stretch([1.0, 0.0, 0.0], strain, initial=None if previous is None else previous.dofs)
        positions.append(previous.x[sources] + shell.size * shifts @ previous.F.T)
    return np.array(positions)


def in_process(kind, params):
    events = []
    with tempfile.TemporaryDirectory() as folder:
        run({"job": "b", "kind": kind, "params": params, "out_dir": folder}, events.append, threading.Event())
    assert events[-1]["event"] == "result", events[-1]
    return events[-1]


def through_server(requests):
    """Seconds from process start to each job's result, for jobs sent one after the other to one server."""
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "starvoronoi.jobs"], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, bufsize=1)
    finished = []
    with tempfile.TemporaryDirectory() as folder:
        for k, (kind, params) in enumerate(requests):
            sent = time.perf_counter()
            process.stdin.write(json.dumps({"request": "run", "job": str(k), "kind": kind, "params": params,
                                            "out_dir": folder}) + "\n")
            process.stdin.flush()
            for line in process.stdout:
                event = json.loads(line)
                if event["event"] in ("result", "error", "cancelled"):
                    assert event["event"] == "result", event
                    finished.append(time.perf_counter() - (start if k == 0 else sent))
                    break
        process.stdin.write(json.dumps({"request": "shutdown"}) + "\n")
        process.stdin.close()
        process.wait()
    return finished


def blender_times(k, repeats):
    """Seconds to build the cell object and to add the stretch shape keys in Blender (bpy module)."""
    sys.path.insert(0, str(REPO))
    import bpy

    from addon import scene_objects

    vertices, triangles, _ = direct_cell(k)
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    labels = np.tile(shell.face_sites.min(axis=1), k**3)
    arrays = {"vertices": vertices, "triangles": triangles, "labels": labels}
    positions = direct_stretch(k)
    context = bpy.context

    def build():
        return scene_objects.cell_object(context, "bench", arrays, {"lattice": "bcc"}, k, 100.0)

    build_time, obj = best_of(repeats, build)

    def keys():
        return scene_objects.add_strain_shape_keys(obj, 0.1 * np.arange(1, 6) / 5, positions, 1, 5)

    keys_time, _ = best_of(repeats, keys)
    return build_time, keys_time, len(vertices)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiles", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-blender", action="store_true")
    args = parser.parse_args()
    k = args.tiles
    cell_params = {"cell": {"lattice": "bcc"}, "tiles": k}
    stretch_params = {"cell": {"lattice": "bcc"}, "max_strain": 0.1, "steps": 5, "tiles": k}
    direct_cell(k), direct_stretch(k)  # JIT warm-up
    rows = []
    for name, kind, params, direct in (("unit_cell", "unit_cell", cell_params, direct_cell),
                                       ("stretch", "stretch", stretch_params, direct_stretch)):
        a, _ = best_of(args.repeats, lambda: direct(k))
        b, _ = best_of(args.repeats, lambda: in_process(kind, params))
        fresh, warm = [], []
        for _ in range(args.repeats):
            first, second = through_server([(kind, params), (kind, params)])
            fresh.append(first)
            warm.append(second)
        rows.append((name, a, b, min(fresh), min(warm)))
    print(f"BCC icosahedron cell, {k}x{k}x{k} tiling; best of {args.repeats}; seconds (ratio to direct)")
    print(f"{'job':10s} {'direct':>8s} {'in-process':>18s} {'fresh process':>18s} {'warm server':>18s}")
    for name, a, b, c, d in rows:
        print(f"{name:10s} {a:8.3f} {b:10.3f} ({b / a:4.2f}x) {c:10.3f} ({c / a:4.2f}x) {d:10.3f} ({d / a:4.2f}x)")
    if not args.no_blender:
        build_time, keys_time, count = blender_times(k, args.repeats)
        cell_direct = rows[0][1]
        print(f"Blender, {count} vertices: cell object {build_time:.3f} s ({build_time / cell_direct:.2f}x the direct "
              f"cell), 5 shape keys + keyframes {keys_time:.3f} s")


if __name__ == "__main__":
    main()
