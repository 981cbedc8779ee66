"""Timing of the shell homogenization on the paper's 3-site Voronoi cell (or a hand-built foam, or a saved mesh).

Usage::

    .venv/bin/python benchmarks/mechanics.py [--cell voronoi3|foam] [--n 32] [--mesh shell.npz] [--directions 100]

The default cell is the paper's Table 2 start (3 random sites with randomly rotated
icosahedra, a = 1 cm, default refinement); ``--cell foam`` is the corrugated cubic foam
(:func:`starvoronoi.mechanics.meshes.cubic_foam`, ``n x n`` squares per wall), and
``--mesh`` loads the five arrays of a ``PeriodicShell`` from an ``.npz`` file (e.g. a mesh
with needle triangles). Reported: one stretch (Newton steps x factorizations, and its time
as a multiple of one factorization of the same Hessian, the floor for a Newton step), the
elasticity tensor, a stiffness profile over many directions (nonlinear and linear), and
the sparse solvers on that Hessian.
"""

import argparse
import os
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

import starvoronoi as sv
from starvoronoi.mechanics import Homogenization, PeriodicShell, sphere_directions
from starvoronoi.mechanics.gauge import strain_parametrization
from starvoronoi.mechanics.meshes import cubic_foam
from starvoronoi.mechanics.solvers import Factorization
from timing import best_of  # benchmarks/timing.py


def solver_table(hessian, threads):
    """Factorization (and one solve) times of the available sparse solvers on ``hessian``.

    Wheels measured when installed (none is a dependency): CHOLMOD through scikit-sparse
    (needs a system SuiteSparse) or cholespy (bundles it; no refactorization call),
    QDLDL (qdldl; ``update`` refactors on the same pattern) and MKL PARDISO (pypardiso;
    phase 22 refactors after one symbolic analysis, through its private phase API).
    """
    rhs = np.ones(hessian.shape[0])
    n = hessian.shape[0]
    csc = sp.csc_matrix(hessian)
    upper = sp.triu(csc, format="csc")
    rows = [("SuperLU, symmetric mode + inertia (used)", lambda: Factorization(csc).solve(rhs))]
    rows.append(("SuperLU, default (COLAMD, partial pivoting)", lambda: splu(csc).solve(rhs)))
    try:
        from sksparse.cholmod import cholesky

        rows.append(("CHOLMOD (scikit-sparse)", lambda: cholesky(csc)(rhs)))
    except ImportError:
        print("  (scikit-sparse not installed: it builds only against a system SuiteSparse)")
    try:
        from cholespy import CholeskySolverD, MatrixType

        def cholespy_solve():
            solver = CholeskySolverD(n, csc.indptr.astype(np.int32), csc.indices.astype(np.int32), csc.data, MatrixType.CSC)
            x = np.zeros(n)
            solver.solve(rhs, x)
            return x

        rows.append(("CHOLMOD (cholespy), analysis + factorization", cholespy_solve))
    except ImportError:
        print("  (cholespy not installed)")
    try:
        import qdldl

        rows.append(("QDLDL (qdldl), analysis + factorization", lambda: qdldl.Solver(upper).solve(rhs)))
        reused = qdldl.Solver(upper)

        def qdldl_update():
            reused.update(upper)
            return reused.solve(rhs)

        rows.append(("QDLDL, refactorization (pattern reused)", qdldl_update))
    except ImportError:
        print("  (qdldl not installed)")
    try:
        import pypardiso

        upper_csr = sp.triu(csc, format="csr")

        def pardiso_fresh():
            return pypardiso.PyPardisoSolver(mtype=2).solve(upper_csr, rhs)  # real symmetric positive definite

        rows.append((f"MKL PARDISO (pypardiso), analysis + factorization, {threads}", pardiso_fresh))
        analysed = pypardiso.PyPardisoSolver(mtype=2)
        analysed.set_phase(11)
        analysed._call_pardiso(upper_csr, np.zeros((n, 1)))

        def pardiso_refactor():
            analysed.set_phase(22)
            analysed._call_pardiso(upper_csr, np.zeros((n, 1)))
            analysed.set_phase(33)
            return analysed._call_pardiso(upper_csr, rhs[:, None]).ravel()

        rows.append((f"MKL PARDISO, refactorization (analysis reused), {threads}", pardiso_refactor))
    except ImportError:
        print("  (pypardiso not installed: it brings MKL, ~0.9 GB installed)")
    reference = None
    for name, fn in rows:
        seconds, x = best_of(5, fn)
        error = np.linalg.norm(csc @ x - rhs) / np.linalg.norm(rhs)
        reference = reference or seconds
        print(f"  {name:58s} {seconds * 1e3:9.2f} ms  ({seconds / reference:5.2f}x)  residual {error:.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=32, help="squares per wall side (even)")
    parser.add_argument("--directions", type=int, default=100)
    parser.add_argument("--strain", type=float, default=0.01)
    parser.add_argument("--cell", choices=["foam", "voronoi3"], default="voronoi3",
                        help="the paper's 3-site icosahedral Voronoi cell (default) or the hand-built foam")
    parser.add_argument("--mesh", help="an .npz with the five PeriodicShell arrays (overrides --cell)")
    args = parser.parse_args()

    if args.mesh:
        arrays = np.load(args.mesh)
        shell = PeriodicShell(arrays["rest_vertices"], arrays["triangles"], float(arrays["size"]),
                              arrays["periodic_source"], arrays["periodic_shift"])
    elif args.cell == "voronoi3":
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
    seconds_stretch, result = best_of(3, lambda: sim.stretch(direction, args.strain))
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
    per_direction = seconds_profile / args.directions
    print(
        f"\n{args.directions}-direction profile, nonlinear: {seconds_profile:.2f} s "
        f"({per_direction * 1e3:.0f} ms = {per_direction / seconds_factor:.1f} x one factorization per direction; "
        f"Newton steps mean {profile.iterations.mean():.1f}, max {profile.iterations.max()}; "
        f"converged {profile.converged.sum()}/{args.directions})"
    )
    print(f"{args.directions}-direction profile, linear (from C): {seconds_linear * 1e3:.2f} ms "
          f"(+ the tensor once); nonlinear / linear = {seconds_profile / (seconds_linear + seconds_tensor):.0f}x; "
          f"largest relative gap at eps={args.strain}: {gap:.2%}")

    threads = os.environ.get("OMP_NUM_THREADS", "default threads")
    print("\nsparse solvers on the stretch Hessian (best of 5, factorization + one solve):")
    solver_table(hessian, f"OMP_NUM_THREADS={threads}")


if __name__ == "__main__":
    main()
