"""Benchmark of the periodic unit cell: from parameters to the shell mesh (speed is measured, not asserted).

    .venv/bin/python benchmarks/periodic.py                 # the paper's three cases
    .venv/bin/python benchmarks/periodic.py --target 0.1    # refinement target, relative to a
    .venv/bin/python benchmarks/periodic.py --mechanics     # also time elasticity_tensor()

Cases (paper §4): 3 random sites with regular icosahedra, 2 with subdivided octahedra, 4 with
tetrahedra; every site's metric randomly rotated, cell size ``a = 1 cm``, interface exclusion on.
For each: the time of every stage from ``UnitCell(...)`` to ``shell_mesh(...)`` (copy selection, the
tiled bounded diagram, cut + periodic weld + flips, refinement) and of ``shell.jacobian()``, best of
``--repeats`` after a JIT warm-up, then the mesh sizes and quality.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

import starvoronoi as sv  # noqa: E402

A = 0.01


def case(name, seed=0):
    rng = np.random.default_rng(seed)
    shape, n = {"icosahedra": ("icosahedron", 3), "subdivided octahedra": ("subdivided_octahedron", 2),
                "tetrahedra": ("tetrahedron", 4)}[name]
    base = getattr(sv.Metric, shape)()
    metrics = [base.rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(n)]
    sites = sv.periodic.random_sites(n, A, seed=rng)
    return sites, metrics


def run(sites, metrics, target, mechanics):
    t = {}
    t0 = time.perf_counter()
    cell = sv.UnitCell(sites, metrics, A)
    cell.copies
    t["copies"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cell.periodic_diagram
    t["diagram"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    coarse = cell.shell_mesh(exclude_self=True)
    t["shell"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fine = cell.shell_mesh(exclude_self=True, target_edge_length=target * A)
    t["refined shell"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fine.jacobian()
    t["jacobian (refined)"] = time.perf_counter() - t0
    if mechanics:
        t0 = time.perf_counter()
        sv.Homogenization(fine, sv.Material()).elasticity_tensor()
        t["elasticity_tensor (refined)"] = time.perf_counter() - t0
    t["parameters -> coarse shell"] = t["copies"] + t["diagram"] + t["shell"]
    t["parameters -> refined shell"] = t["copies"] + t["diagram"] + t["refined shell"]
    return t, cell, coarse, fine


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--target", type=float, default=0.125, help="refinement edge length / a (default 1/8)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mechanics", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    warm = sv.UnitCell.bcc(sv.Metric.icosahedron(), A).shell_mesh(target_edge_length=0.25 * A)
    warm.jacobian()
    figures = {}
    for name in ("icosahedra", "subdivided octahedra", "tetrahedra"):
        sites, metrics = case(name, args.seed)
        best = None
        for _ in range(args.repeats):
            t, cell, coarse, fine = run(sites, metrics, args.target, args.mechanics)
            best = t if best is None else {k: min(v, t[k]) for k, v in best.items()}
        d = cell.periodic_diagram
        qc, qf = coarse.quality(), fine.quality()
        info = {
            "sites": len(sites), "copies": len(cell.copies[0]), "diagram vertices": len(d.vertices),
            "coarse": {"vertices": len(coarse.vertices), "free": qc["free_vertices"], "triangles": qc["triangles"],
                       "min angle": qc["min_angle"], "mean min angle": qc["mean_min_angle"],
                       "slivers": qc["slivers"], "merged": qc["merged_vertices"]},
            "refined": {"vertices": len(fine.vertices), "free": qf["free_vertices"], "triangles": qf["triangles"],
                        "min angle": qf["min_angle"], "mean min angle": qf["mean_min_angle"],
                        "slivers": qf["slivers"]},
            "area / a^2": coarse.area / A**2, "relative density at h = 0.3 mm": coarse.relative_density(3e-4),
            "connectivity": coarse.connectivity["message"], "seconds (best)": best,
        }
        figures[name] = info
        print(f"\n== {len(sites)} sites, {name}: {info['copies']} copies, {info['diagram vertices']} diagram vertices")
        for k, v in best.items():
            print(f"   {k:30s} {v * 1e3:8.1f} ms")
        for key in ("coarse", "refined"):
            m = info[key]
            print(f"   {key:8s} mesh: {m['vertices']} vertices ({m['free']} free), {m['triangles']} triangles, "
                  f"min angle {m['min angle']:.2f} deg (mean {m['mean min angle']:.1f}), {m['slivers']} slivers")
        print(f"   area {info['area / a^2']:.4f} a^2, relative density {info['relative density at h = 0.3 mm']:.4f}"
              f" at h = 0.3 mm; {info['connectivity']}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2, default=float))


if __name__ == "__main__":
    main()
