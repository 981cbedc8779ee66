"""Benchmark of the periodic unit cell: from parameters to the shell mesh (speed is measured, not asserted).

    .venv/bin/python benchmarks/periodic.py                 # the paper's three cases
    .venv/bin/python benchmarks/periodic.py --target 0.1    # refinement target, relative to a
    .venv/bin/python benchmarks/periodic.py --mechanics     # also time elasticity_tensor()

Cases (paper §4): 3 random sites with regular icosahedra, 2 with subdivided octahedra, 4 with
tetrahedra; every site's metric randomly rotated, cell size ``a = 1 cm``, interface exclusion on.
For each: the wall-clock and CPU time of every stage from ``UnitCell(...)`` to ``shell_mesh(...)`` (copy
selection, the tiled bounded diagram, cut + periodic weld + merging + flips, refinement) and of
``shell.jacobian()``, best of ``--repeats`` after a JIT warm-up; the shares of the stages and the cost of
the default merging against the exact shell (``merge_tolerance=0``, the reference); then the mesh sizes
and quality of the exact, default and refined shells.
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


def _timed(t, name, fn):
    """Run ``fn``, adding its wall-clock and CPU seconds to ``t[name]`` (the machine may be shared: CPU
    time is the steadier figure)."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    t[name] = (time.perf_counter() - w0, time.process_time() - c0)
    return out


def _cell_with_copies(sites, metrics):
    cell = sv.UnitCell(sites, metrics, A)
    cell.copies
    return cell


def run(sites, metrics, target, mechanics):
    t = {}
    cell = _timed(t, "copies", lambda: _cell_with_copies(sites, metrics))
    _timed(t, "diagram", lambda: cell.periodic_diagram)
    exact = _timed(t, "shell, merge_tolerance=0 (reference)", lambda: cell.shell_mesh(exclude_self=True, merge_tolerance=0))
    coarse = _timed(t, "shell", lambda: cell.shell_mesh(exclude_self=True))
    fine = _timed(t, "refined shell", lambda: cell.shell_mesh(exclude_self=True, target_edge_length=target * A))
    _timed(t, "jacobian (refined)", fine.jacobian)
    if mechanics:
        _timed(t, "elasticity_tensor (refined)", lambda: sv.Homogenization(fine, sv.Material()).elasticity_tensor())
    for key, shell in (("parameters -> shell", "shell"), ("parameters -> refined shell", "refined shell")):
        t[key] = tuple(t["copies"][k] + t["diagram"][k] + t[shell][k] for k in range(2))
    return t, cell, exact, coarse, fine


def _quality(shell):
    q = shell.quality()
    return {"vertices": len(shell.vertices), "free": q["free_vertices"], "triangles": q["triangles"],
            "min angle": q["min_angle"], "mean min angle": q["mean_min_angle"], "under 1 deg": q["slivers"],
            "under 5 deg": q["under_5_degrees"], "merged": q["merged_vertices"], "snapped": q["snapped_to_plane"],
            "caps removed": q["caps_removed"], "max displacement / a": q["max_merge_displacement"]}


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
            t, cell, exact, coarse, fine = run(sites, metrics, args.target, args.mechanics)
            best = t if best is None else {k: tuple(min(a, b) for a, b in zip(v, t[k])) for k, v in best.items()}
        d = cell.periodic_diagram
        info = {
            "sites": len(sites), "copies": len(cell.copies[0]), "diagram vertices": len(d.vertices),
            "exact": _quality(exact), "coarse": _quality(coarse), "refined": _quality(fine),
            "area / a^2": coarse.area / A**2, "exact area / a^2": exact.area / A**2,
            "relative density at h = 0.3 mm": coarse.relative_density(3e-4),
            "connectivity": coarse.connectivity["message"],
            "seconds (best: wall, cpu)": best,
        }
        figures[name] = info
        print(f"\n== {len(sites)} sites, {name}: {info['copies']} copies, {info['diagram vertices']} diagram vertices")
        print(f"   {'':38s} {'wall ms':>8s} {'cpu ms':>8s}")
        for k, (wall, cpu) in best.items():
            print(f"   {k:38s} {wall * 1e3:8.1f} {cpu * 1e3:8.1f}")
        ref = best["parameters -> refined shell"][1]
        print(f"   cpu shares of parameters -> refined shell: diagram {best['diagram'][1] / ref:.0%}, "
              f"copies {best['copies'][1] / ref:.0%}, cut + mesh + refinement {best['refined shell'][1] / ref:.0%}; "
              f"merging costs x{best['shell'][1] / best['shell, merge_tolerance=0 (reference)'][1]:.2f} "
              "of the exact shell")
        for key in ("exact", "coarse", "refined"):
            m = info[key]
            print(f"   {key:8s} mesh: {m['vertices']} vertices ({m['free']} free), {m['triangles']} triangles, "
                  f"min angle {m['min angle']:.2f} deg (mean {m['mean min angle']:.1f}), {m['under 1 deg']} under 1 deg, "
                  f"{m['under 5 deg']} under 5 deg; {m['merged']} merged, {m['snapped']} onto cell planes, "
                  f"{m['caps removed']} caps removed, moved <= {m['max displacement / a']:.3f} a")
        print(f"   area {info['area / a^2']:.4f} a^2 (exact {info['exact area / a^2']:.4f}), relative density "
              f"{info['relative density at h = 0.3 mm']:.4f} at h = 0.3 mm; {info['connectivity']}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2, default=float))


if __name__ == "__main__":
    main()
