"""Jacobian assembly time relative to construction time (speed is measured, not asserted).

    .venv/bin/python benchmarks/jacobian.py            # 1000 sites (construction takes a while)
    .venv/bin/python benchmarks/jacobian.py --n 300    # smaller

The case is the construction benchmark's (benchmarks/voronoi.py (i)): uniform random sites in the unit box,
one randomly rotated regular icosahedron per site. Measured after a JIT warm-up call: ``sv.voronoi`` (best of
``--repeats``), then ``d.jacobian()``, ``d.domain_jacobian()`` and ``d.parameter_jacobian(...)`` (best of 3
each), and each one's ratio to the construction time. The issue's aim: ``jacobian / voronoi <= 1``. Then the
3 x 3 inverses of the vertices' plane normals: the kernel used (``_inverses``) against ``np.linalg.inv``.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

import starvoronoi as sv  # noqa: E402
from starvoronoi.diagram.jacobian import (_inverses, diagram_inputs, plane_coefficients,  # noqa: E402
                                          vertex_plane_inputs)
from starvoronoi.geometry.metric_parameters import design_metrics  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)


def case(n, seed=0):
    """Sites, the base icosahedron, per-site Euler angles (unit radii), and the design metrics."""
    rng = np.random.default_rng(seed)
    sites = rng.random((n, 3))
    base = sv.Metric.icosahedron()
    euler = rng.uniform(0.0, 2.0 * np.pi, (n, 3))
    return sites, base, euler, design_metrics(base, euler)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000, help="sites (default 1000)")
    ap.add_argument("--repeats", type=int, default=1, help="construction repeats, best kept (default 1)")
    args = ap.parse_args(argv)

    print(f"jacobian benchmark  (python {sys.version.split()[0]}, numpy {np.__version__})")
    t = time.perf_counter()
    s, b, e, m = case(40, seed=99)
    w = sv.voronoi(s, m, sv.Box([0, 0, 0], [1, 1, 1]))
    w.jacobian()
    w.domain_jacobian()
    w.parameter_jacobian(b, e)
    print(f"      warm-up (JIT) {time.perf_counter() - t:.2f} s")

    sites, base, euler, metrics = case(args.n)
    box = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    t_build, d = best_of(args.repeats, lambda: sv.voronoi(sites, metrics, box))
    print(f"\n{args.n} sites, rotated icosahedra, unit box: {len(d.vertices)} vertices")
    print(f"      sv.voronoi               {t_build:8.3f} s")
    rows = [("d.jacobian()", d.jacobian),
            ("d.domain_jacobian()", d.domain_jacobian),
            ("d.parameter_jacobian(...)", lambda: d.parameter_jacobian(base, euler))]
    for name, fn in rows:
        seconds, j = best_of(3, fn)
        print(f"      {name:26s} {seconds:8.3f} s   {j.shape[0]} x {j.shape[1]}, {j.nnz:,} nonzeros;"
              f"  ratio to construction {seconds / t_build:.3f}x")
    normal = plane_coefficients(vertex_plane_inputs(d), diagram_inputs(d))[0]
    t_kernel, mine = best_of(3, lambda: _inverses(normal))
    t_lapack, theirs = best_of(3, lambda: np.linalg.inv(normal))
    print(f"      {len(normal)} plane-normal inverses: _inverses {t_kernel:.4f} s, np.linalg.inv {t_lapack:.4f} s "
          f"(ratio {t_lapack / t_kernel:.1f}x; largest relative difference "
          f"{np.abs(mine - theirs).max() / np.abs(theirs).max():.1e})")


if __name__ == "__main__":
    main()
