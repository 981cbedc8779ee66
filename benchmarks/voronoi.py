"""Benchmark of the exact construction ``sv.voronoi`` (speed is measured, not asserted).

    .venv/bin/python benchmarks/voronoi.py            # full run (a few minutes)
    .venv/bin/python benchmarks/voronoi.py --quick    # small sizes, under a minute

Measured, all after JIT warm-up unless said otherwise:

(i)   1000 random sites in the unit box, one randomly rotated regular icosahedron
      per site: ``sv.voronoi`` vs voro++ (``pyvoro2``, Euclidean) on the same
      sites in the same run; ratio sv / voro++. Also the output sizes (planar faces
      between two cells, once per cell) and the ratio of time per face.
(ii)  the same star-shaped diagram rasterized at 128^3: every voxel centre
      labelled by its nearest site under the star distance (a serial Numba
      kernel with a uniform site grid and exact ring pruning); ratio raster / sv,
      plus the cell-volume error of the raster against the exact diagram.
(iii) scaling over 1k, 5k, 20k sites: time per site and the exponent p of
      time ~ n^p (least squares on log-log).
(iv)  first call in a fresh process (``import starvoronoi``; ``sv.voronoi`` on a
      small case), with a cold Numba cache and with a warm one.

The cold cache is an empty ``NUMBA_CACHE_DIR`` given to the child process, so the
package's own cache is left alone; ``--delete-cache`` instead deletes the
``*.nbi`` / ``*.nbc`` files under ``backend/starvoronoi`` (only those) and
measures the package's default cache location.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

import starvoronoi as sv  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)


# --------------------------------------------------------------------------- inputs


def random_case(n, seed=0, pool=None):
    """``n`` uniform random sites in the unit box, each with a randomly rotated
    icosahedron. ``pool``: draw the rotations from that many distinct metrics
    (building 20k Metric objects is itself slow and not what is measured)."""
    rng = np.random.default_rng(seed)
    sites = rng.random((n, 3))
    ico = sv.Metric.icosahedron()
    k = n if pool is None else min(n, pool)
    distinct = [ico.rotated(rng.uniform(0.0, 2.0 * np.pi, 3)) for _ in range(k)]
    metrics = distinct if k == n else [distinct[j] for j in rng.integers(0, k, n)]
    return sites, metrics, sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])


# --------------------------------------------------------------------------- voro++


def time_voropp(sites, repeats):
    import pyvoro2

    box = pyvoro2.Box(((0.0, 1.0), (0.0, 1.0), (0.0, 1.0)))

    def run():
        return pyvoro2.compute(sites, domain=box, return_adjacency=False, output="cells")

    t, cells = best_of(repeats, run)
    vol = sum(c["volume"] for c in cells)
    # output size: faces between two cells, counted once per cell (as each cell's surface has them)
    faces = sum(sum(1 for f in c["faces"] if f["adjacent_cell"] >= 0) for c in cells)
    return t, vol, faces


def interface_faces(d):
    """Planar faces between two cells, counted once per cell: a face is one cone pair's piece of a
    bisector, ``(i, j, cone of i, cone of j)`` (``Diagram.interface_cones``)."""
    return 2 * len(np.unique(np.column_stack([d.interface_sites, d.interface_cones]), axis=0))


# --------------------------------------------------------------------------- voxel rasterization


@njit(cache=True)
def _star_distance(px, py, pz, site, inv, first, last):
    x0 = px - site[0]
    x1 = py - site[1]
    x2 = pz - site[2]
    best_score = -np.inf
    best_d = 0.0
    for c in range(first, last):
        m = inv[c]
        w0 = m[0, 0] * x0 + m[0, 1] * x1 + m[0, 2] * x2
        w1 = m[1, 0] * x0 + m[1, 1] * x1 + m[1, 2] * x2
        w2 = m[2, 0] * x0 + m[2, 1] * x1 + m[2, 2] * x2
        lo = min(w0, min(w1, w2))
        if lo >= 0.0:
            return w0 + w1 + w2
        if lo > best_score:  # rounding at a cone boundary: keep the least violated cone
            best_score = lo
            best_d = w0 + w1 + w2
    return best_d


@njit(cache=True)
def rasterize(sites, inv, cone_offset, r_max, lo, hi, res):
    """Label of the nearest site (star distance) of every voxel centre of a res^3 grid.

    Sites are bucketed in a uniform grid of about one site per cell; each voxel
    starts from the previous voxel's site (a tight bound), visits cells in
    growing Chebyshev rings around its own and stops when every unvisited site
    is Euclidean-farther than ``r_max * best`` (since ``d_k(p) >= |p - c_k| /
    r_max``); sites beyond that bound are skipped without evaluating their
    star distance. The labels are exact, not approximate.
    """
    n = sites.shape[0]
    ext = hi - lo
    g = max(1, int(np.ceil((n / 1.0) ** (1.0 / 3.0))))
    h = np.empty(3)
    for a in range(3):
        h[a] = ext[a] / g
    cell_of = np.empty(n, np.int64)
    count = np.zeros(g * g * g + 1, np.int64)
    for k in range(n):
        ix = min(g - 1, max(0, int((sites[k, 0] - lo[0]) / h[0])))
        iy = min(g - 1, max(0, int((sites[k, 1] - lo[1]) / h[1])))
        iz = min(g - 1, max(0, int((sites[k, 2] - lo[2]) / h[2])))
        cell_of[k] = (ix * g + iy) * g + iz
        count[cell_of[k] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for k in range(n):
        order[fill[cell_of[k]]] = k
        fill[cell_of[k]] += 1
    hmin = min(h[0], min(h[1], h[2]))

    labels = np.empty((res, res, res), np.int32)
    vs = ext / res
    rmax_all = r_max.max()
    prev = -1
    for i in range(res):
        px = lo[0] + (i + 0.5) * vs[0]
        cx = min(g - 1, int((px - lo[0]) / h[0]))
        for j in range(res):
            py = lo[1] + (j + 0.5) * vs[1]
            cy = min(g - 1, int((py - lo[1]) / h[1]))
            for l in range(res):
                pz = lo[2] + (l + 0.5) * vs[2]
                cz = min(g - 1, int((pz - lo[2]) / h[2]))
                best = np.inf
                arg = -1
                if prev >= 0:  # the previous voxel's site: usually the answer, a tight bound
                    best = _star_distance(px, py, pz, sites[prev], inv, cone_offset[prev], cone_offset[prev + 1])
                    arg = prev
                r = 0
                while True:
                    for ax in range(max(0, cx - r), min(g, cx + r + 1)):
                        for ay in range(max(0, cy - r), min(g, cy + r + 1)):
                            for az in range(max(0, cz - r), min(g, cz + r + 1)):
                                if max(abs(ax - cx), max(abs(ay - cy), abs(az - cz))) != r:
                                    continue  # only the shell of ring r
                                cell = (ax * g + ay) * g + az
                                for q in range(start[cell], start[cell + 1]):
                                    k = order[q]
                                    if k == arg:
                                        continue
                                    dx = px - sites[k, 0]
                                    dy = py - sites[k, 1]
                                    dz = pz - sites[k, 2]
                                    e2 = dx * dx + dy * dy + dz * dz
                                    bound = r_max[k] * best
                                    if e2 >= bound * bound:
                                        continue
                                    d = _star_distance(px, py, pz, sites[k], inv, cone_offset[k], cone_offset[k + 1])
                                    if d < best:
                                        best = d
                                        arg = k
                    # every site in ring r + 1 or beyond is at least r * hmin away
                    if arg >= 0 and r * hmin >= rmax_all * best:
                        break
                    if r > g:
                        break
                    r += 1
                labels[i, j, l] = arg
                prev = arg
    return labels


def cone_tables(metrics):
    inv, offset, rmax = [], [0], []
    for m in metrics:
        v = np.asarray(m.vertices, float)
        f = np.asarray(m.faces, np.int64)
        inv.append(np.linalg.inv(np.transpose(v[f], (0, 2, 1))))
        offset.append(offset[-1] + len(f))
        rmax.append(np.linalg.norm(v, axis=1).max())
    return np.ascontiguousarray(np.concatenate(inv)), np.array(offset, np.int64), np.array(rmax)


def time_raster(sites, metrics, res, repeats):
    inv, offset, rmax = cone_tables(metrics)
    lo, hi = np.zeros(3), np.ones(3)
    rasterize(sites[:8], inv, offset[:9], rmax[:8], lo, hi, 4)  # JIT warm-up
    return best_of(repeats, lambda: rasterize(sites, inv, offset, rmax, lo, hi, res))


def cell_volumes(d, n):
    """Cell volumes of a diagram (divergence theorem on each cell surface)."""
    v = d.vertices
    vols = np.zeros(n)

    def add(tris, cells, sign):
        a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
        np.add.at(vols, cells, sign * np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0)

    add(d.interfaces, d.interface_sites[:, 0], 1.0)
    add(d.interfaces, d.interface_sites[:, 1], -1.0)
    add(d.boundary, d.boundary_sites, 1.0)
    return vols


# --------------------------------------------------------------------------- first call


CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
sys.path.insert(0, {backend!r})
import numpy as np
import starvoronoi as sv
t1 = time.perf_counter()
rng = np.random.default_rng(1)
sites = rng.random((50, 3))
metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 6.3, 3)) for _ in sites]
t2 = time.perf_counter()
sv.voronoi(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))
t3 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "first_call": t3 - t2, "total": t3 - t0}}))
"""


def delete_package_numba_cache():
    removed = 0
    for p in (ROOT / "backend" / "starvoronoi").rglob("*"):
        if p.is_file() and p.suffix in (".nbi", ".nbc"):
            p.unlink()
            removed += 1
    return removed


def first_call(delete_cache):
    code = CHILD.format(backend=str(ROOT / "backend"))

    def child(env_extra):
        env = dict(os.environ)
        env.update(env_extra)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1800)
        if out.returncode != 0:
            raise RuntimeError(out.stderr[-2000:])
        return json.loads(out.stdout.strip().splitlines()[-1])

    if delete_cache:
        removed = delete_package_numba_cache()
        print(f"      deleted {removed} numba cache files under backend/starvoronoi")
        cold = child({})
        warm = child({})
    else:
        with tempfile.TemporaryDirectory(prefix="numba-cold-") as tmp:
            cold = child({"NUMBA_CACHE_DIR": tmp})
            warm = child({"NUMBA_CACHE_DIR": tmp})
    return cold, warm


# --------------------------------------------------------------------------- main


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes: n=300, raster 48^3, scaling 300/1000/3000")
    ap.add_argument("--n", type=int, default=None, help="sites for (i) and (ii) (default 1000)")
    ap.add_argument("--res", type=int, default=None, help="raster resolution for (ii) (default 128)")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="scaling sizes (default 1000 5000 20000)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats, best time kept (default 3)")
    ap.add_argument("--skip", nargs="*", default=[], choices=["voro", "raster", "scaling", "first"])
    ap.add_argument("--delete-cache", action="store_true", help="(iv): delete backend/starvoronoi *.nbi/*.nbc instead of an empty NUMBA_CACHE_DIR")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)

    n = args.n or (300 if args.quick else 1000)
    res = args.res or (48 if args.quick else 128)
    sizes = args.sizes or ([300, 1000, 3000] if args.quick else [1000, 5000, 20000])
    repeats = args.repeats or (1 if args.quick else 3)
    figures = {"n": n, "res": res, "sizes": sizes}

    print(f"starvoronoi benchmark  (python {sys.version.split()[0]}, numpy {np.__version__})")
    print("warm-up (JIT) ...", flush=True)
    t = time.perf_counter()
    ws, wm, wb = random_case(40, seed=99)
    sv.voronoi(ws, wm, wb)
    print(f"      warm-up call {time.perf_counter() - t:.2f} s")

    sites, metrics, box = random_case(n, seed=0)
    t_sv, d = best_of(repeats, lambda: sv.voronoi(sites, metrics, box))
    vols = cell_volumes(d, n)
    figures["sv_time"] = t_sv
    print(f"\n(i) {n} sites, rotated icosahedra, unit box")
    print(f"      sv.voronoi       {t_sv:8.3f} s   ({len(d.vertices)} vertices, {len(d.interfaces)} interface "
          f"+ {len(d.boundary)} boundary triangles; volume sum - 1 = {vols.sum() - 1:.1e})")

    if "voro" not in args.skip:
        t_vo, vol, faces_vo = time_voropp(sites, max(repeats, 3))
        faces_sv = interface_faces(d)
        figures["voropp_time"] = t_vo
        figures["ratio_sv_over_voropp"] = t_sv / t_vo
        figures["faces_per_cell_sv"] = faces_sv / n
        figures["faces_per_cell_voropp"] = faces_vo / n
        figures["ratio_per_face"] = (t_sv / faces_sv) / (t_vo / faces_vo)
        print(f"      voro++ (pyvoro2) {t_vo:8.3f} s   (Euclidean; volume sum - 1 = {vol - 1:.1e})")
        print(f"      ratio sv / voro++ = {t_sv / t_vo:.3g}x")
        # the star diagram is the larger output: each bisector is split where either site's cone changes
        print(f"      faces per cell: sv {faces_sv / n:.1f}, voro++ {faces_vo / n:.1f} "
              f"({faces_sv / faces_vo:.3g}x as many); time per face: sv / voro++ = "
              f"{figures['ratio_per_face']:.3g}x")

    if "raster" not in args.skip:
        print(f"\n(ii) voxel rasterization of the same diagram at {res}^3", flush=True)
        t_r, labels = time_raster(sites, metrics, res, 1 if res >= 128 else repeats)
        counts = np.bincount(labels.ravel(), minlength=n) / res**3
        err = np.abs(counts - vols)
        figures["raster_time"] = t_r
        figures["ratio_raster_over_sv"] = t_r / t_sv
        figures["raster_volume_error_rel_median"] = float(np.median(err / vols))
        print(f"      raster           {t_r:8.3f} s   ({res**3:,} voxels, serial Numba, exact ring pruning)")
        print(f"      ratio raster / sv = {t_r / t_sv:.3g}x   (sv / raster = {t_sv / t_r:.3g}x)")
        print(f"      raster cell-volume error vs exact: median {np.median(err / vols):.1%}, "
              f"max {np.max(err / vols):.1%}")

    if "scaling" not in args.skip:
        print("\n(iii) scaling", flush=True)
        times = []
        for m in sizes:
            s, mm, b = random_case(m, seed=m, pool=512)
            t_m, _ = best_of(1 if m > 5000 else repeats, lambda: sv.voronoi(s, mm, b))
            times.append(t_m)
            print(f"      n = {m:6d}   {t_m:8.3f} s   {1e3 * t_m / m:7.3f} ms/site", flush=True)
        p = np.polyfit(np.log(sizes), np.log(times), 1)[0] if len(sizes) > 1 else float("nan")
        figures["scaling_times"] = times
        figures["scaling_exponent"] = float(p)
        print(f"      fitted exponent: time ~ n^{p:.2f}")

    if "first" not in args.skip:
        print("\n(iv) first call in a fresh process (50 sites)", flush=True)
        try:
            cold, warm = first_call(args.delete_cache)
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            print(f"      child process failed:\n{e}")
            cold = warm = None
        if cold is not None:
            _report_first_call(figures, cold, warm)

    if args.json:
        args.json.write_text(json.dumps(figures, indent=2, default=float))
    return figures


def _report_first_call(figures, cold, warm):
    figures["first_call_cold"] = cold
    figures["first_call_warm"] = warm
    for name, r in (("cold cache", cold), ("warm cache", warm)):
        print(f"      {name}: import {r['import']:.2f} s, first sv.voronoi {r['first_call']:.2f} s, "
              f"total {r['total']:.2f} s")


if __name__ == "__main__":
    main()
