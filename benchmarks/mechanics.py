"""Timing of the shell homogenization on a hand-built periodic cell.

Usage::

    .venv/bin/python benchmarks/mechanics.py [--cell voronoi3|foam] [--n 32] [--directions 100]

The cell is the corrugated cubic foam (:func:`starvoronoi.mechanics.meshes.cubic_foam`,
``n x n`` squares per wall, each cut into 4 triangles): both stretching and bending
matter and the junctions are non-manifold, like a Voronoi foam. Reported: one stretch
(Newton steps x factorizations, and its time as a multiple of one factorization of the
same Hessian, the floor for a Newton step), the elasticity tensor, a stiffness profile
over many directions (nonlinear and linear), and the sparse solvers on that Hessian.
"""

import argparse
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

import starvoronoi as sv
from starvoronoi.mechanics import Homogenization, sphere_directions
from starvoronoi.mechanics.homogenization import strain_parametrization
from starvoronoi.mechanics.meshes import cubic_foam
from starvoronoi.mechanics.solvers import Factorization


def best_of(repeats, fn):
    """Smallest wall time of ``repeats`` calls (s), and the last result."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def solver_table(hessian):
    """Factorization (and one solve) times of the available sparse solvers on ``hessian``."""
    rhs = np.ones(hessian.shape[0])
    csc = sp.csc_matrix(hessian)
    rows = [("SuperLU, symmetric mode + inertia (used)", lambda: Factorization(csc).solve(rhs))]
    rows.append(("SuperLU, default (COLAMD, partial pivoting)", lambda: splu(csc).solve(rhs)))
    try:
        from sksparse.cholmod import cholesky

        rows.append(("CHOLMOD (scikit-sparse)", lambda: cholesky(csc)(rhs)))
    except ImportError:
        print("  (scikit-sparse not installed: CHOLMOD not measured)")
    try:
        import pypardiso

        def pardiso():
            solver = pypardiso.PyPardisoSolver(mtype=2)  # real symmetric positive definite
            return solver.solve(sp.triu(csc, format="csr"), rhs)

        rows.append(("MKL PARDISO (pypardiso), SPD", pardiso))
    except ImportError:
        print("  (pypardiso not installed: MKL PARDISO not measured)")
    reference = None
    for name, fn in rows:
        seconds, x = best_of(3, fn)
        error = np.linalg.norm(csc @ x - rhs) / np.linalg.norm(rhs)
        reference = reference or seconds
        print(f"  {name:46s} {seconds * 1e3:9.1f} ms  ({seconds / reference:5.2f}x)  residual {error:.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=32, help="squares per wall side (even)")
    parser.add_argument("--directions", type=int, default=100)
    parser.add_argument("--strain", type=float, default=0.01)
    parser.add_argument("--cell", choices=["foam", "voronoi3"], default="voronoi3",
                        help="the paper's 3-site icosahedral Voronoi cell (default) or the hand-built foam")
    args = parser.parse_args()

    if args.cell == "voronoi3":
        # the paper's Table 2 start: 3 random sites with randomly rotated icosahedra, default refinement
        rng = np.random.default_rng(1)
        metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(3)]
        start = time.perf_counter()
        shell = sv.UnitCell.random(3, metrics, size=0.01, seed=1).shell_mesh()
        print(f"3-site icosahedral cell: parameters -> shell mesh {time.perf_counter() - start:.2f} s")
    else:
        shell = cubic_foam(0.01, args.n, amplitude=0.05)
    Homogenization(cubic_foam(0.01, 2, amplitude=0.05)).stretch([1, 0, 0], 0.01)  # compile / load kernels
    seconds, sim = best_of(1, lambda: Homogenization(shell))
    energy = sim.shell_energy
    print(
        f"cell: {shell.rest_vertices.shape[0]} vertices, {shell.triangles.shape[0]} triangles, "
        f"{energy.topology.hinges.source.shape[0]} hinges, {energy.n_dofs} dofs; setup {seconds:.2f} s"
    )

    # Linear path first: the tensor (one rest factorization) also seeds every stretch test.
    seconds_tensor, _ = best_of(1, sim.elasticity_tensor)
    direction = np.array([1.0, 0.4, 0.2])
    seconds_stretch, result = best_of(1, lambda: sim.stretch(direction, args.strain))
    t = result.timings
    hessian = sim.hessian(result)
    seconds_factor, _ = best_of(3, lambda: Factorization(hessian))
    pmat = strain_parametrization(result.basis)
    y = result.x[energy.topology.free]
    seconds_assembly, _ = best_of(3, lambda: energy.evaluate(y, result.F, pmat, order=2))
    seconds_energy, _ = best_of(3, lambda: energy.evaluate(y, result.F, pmat, order=0))
    print(f"\none factorization of the Hessian: {seconds_factor * 1e3:.1f} ms")
    print(f"one assembly (energy, gradient, Hessian): {seconds_assembly * 1e3:.1f} ms; energy only: {seconds_energy * 1e3:.1f} ms")
    print(
        f"stretch eps={args.strain} along {direction.tolist()}: {seconds_stretch * 1e3:.1f} ms, "
        f"{result.iterations} Newton steps, {t['factorizations']} factorizations, converged={result.converged}"
    )
    print(
        f"  split: assembly {t['assembly'] * 1e3:.1f} ms, factorization {t['factorization'] * 1e3:.1f} ms, "
        f"solves {t['solve'] * 1e3:.1f} ms, line search {t['line_search'] * 1e3:.1f} ms"
    )
    print(f"  Newton time = {seconds_stretch / seconds_factor:.1f} x one factorization "
          f"({seconds_stretch / seconds_factor / max(t['factorizations'], 1):.2f} x per factorization done)")
    print(f"elasticity tensor (assembly + factorization + 6 solves): {seconds_tensor * 1e3:.1f} ms "
          f"= {seconds_tensor / seconds_factor:.1f} x one factorization")

    directions = sphere_directions(args.directions)
    seconds_profile, profile = best_of(1, lambda: sim.stiffness_profile(directions, args.strain))
    seconds_linear, linear = best_of(3, lambda: sim.stiffness_profile(directions, args.strain, linear=True))
    gap = np.max(np.abs(profile.energy / linear.energy - 1))
    print(
        f"\n{args.directions}-direction profile, nonlinear: {seconds_profile:.2f} s "
        f"({seconds_profile / args.directions * 1e3:.0f} ms per direction, "
        f"{profile.iterations.mean():.1f} Newton steps on average, all converged={profile.converged.all()})"
    )
    print(f"{args.directions}-direction profile, linear (from C): {seconds_linear * 1e3:.2f} ms "
          f"(+ the tensor once); nonlinear / linear = {seconds_profile / (seconds_linear + seconds_tensor):.0f}x; "
          f"largest relative gap at eps={args.strain}: {gap:.2%}")

    print("\nsparse solvers on the stretch Hessian (best of 3, factorization + one solve):")
    solver_table(hessian)


if __name__ == "__main__":
    main()
