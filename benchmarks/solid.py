"""Benchmark of printable solids (issue 21); speed is measured, not asserted.

    .venv/bin/python benchmarks/solid.py            # cells: SC, BCC, the paper's 3 icosahedra
    .venv/bin/python benchmarks/solid.py --no-cells --infill sample_files/grading/fig1_beam.toml

For each cell: wall-clock and CPU seconds of ``shell.cell_solid(h)`` and ``shell.solid(h, k=2)`` (best of
``--repeats``), the triangle counts and the exact relative density against the thin-shell estimate. The
reference in the same run is ``shell.shell_mesh()``-free: the SC cell's solid (one site, three walls).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

import starvoronoi as sv  # noqa: E402
from periodic import case  # noqa: E402
from timing import best_of  # noqa: E402

A = 0.01
H = 3e-4


def shells():
    yield "SC (octahedron, no exclusion)", sv.UnitCell(np.zeros((1, 3)), [sv.Metric.octahedron()], A).shell_mesh(
        exclude_self=False)
    yield "BCC icosahedron", sv.UnitCell.bcc(sv.Metric.icosahedron(), size=A).shell_mesh()
    sites, metrics = case("icosahedra")
    yield "paper: 3 icosahedra", sv.UnitCell(sites, metrics, A).shell_mesh()


TARGETS = {"cell_solid": 1.0, "solid k=2": 2.0, "infill": 60.0}
"""Issue 21's targets (s): the ratios printed are CPU seconds over these."""


def run_cell(name, shell, repeats):
    for label, build in (("cell_solid", lambda: shell.cell_solid(H)), ("solid k=2", lambda: shell.solid(H, k=2))):
        cpu = []
        try:
            wall, solid = best_of(repeats, build, cpu)
        except RuntimeError as error:
            print(f"{name:32s} {label:10s} FAILED: {error}")
            continue
        print(f"{name:32s} {label:10s} {wall:7.2f} s wall {cpu[0]:7.2f} s CPU (x{cpu[0] / TARGETS[label]:.1f} the "
              f"target)  {len(solid.triangles):7d} triangles  "
              f"density {solid.relative_density:.4f} (estimate {shell.relative_density(H) :.4f})")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--infill", help="a grading configuration: time infill.solid(h) with skin")
    parser.add_argument("--infill-thickness", type=float, default=0.015,
                        help="wall thickness of the infill (m; default 3 %% of the Fig. 1 beam's 0.5 m cells)")
    parser.add_argument("--no-cells", action="store_true", help="time the infill only")
    args = parser.parse_args()
    for name, shell in () if args.no_cells else shells():
        run_cell(name, shell, args.repeats)
    if args.infill:
        from starvoronoi.commands.solidify import _infill

        infill = _infill(Path(args.infill))
        start, cpu = time.perf_counter(), time.process_time()
        solid = infill.solid(args.infill_thickness)
        cpu = time.process_time() - cpu
        print(f"infill {args.infill}: {time.perf_counter() - start:.1f} s wall {cpu:.1f} s CPU "
              f"(x{cpu / TARGETS['infill']:.2f} the target), "
              f"{len(solid.triangles)} triangles")


if __name__ == "__main__":
    main()
