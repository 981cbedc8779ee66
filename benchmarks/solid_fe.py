"""SC cubic foam by periodic solid FE (``sv.SolidHomogenization``) against the plate formulas; unknowns and times.

Usage::

    .venv/bin/python benchmarks/solid_fe.py                        # h/a = 0.05, 0.02, 0.01, 0.005
    .venv/bin/python benchmarks/solid_fe.py --h 0.02 --convergence # and the tensor's change under refinement
    .venv/bin/python benchmarks/solid_fe.py --h 0.05 --solvers     # the sparse solvers on one cell system

Cell a = 1 cm, E = 1 GPa, nu = 0.3. Plate values (walls in plane stress, junctions ignored):
C11 = 2Eh/((1-nu^2)a), C12 = nu E h/((1-nu^2)a), C44 = Eh/(2(1+nu)a); the solid's deviation from
them is O(h/a) (the junctions). Element size: the default (4 mean wall thicknesses) or ``a / --cap``,
whichever is larger (thin walls then get flat elements, aspect ratio printed), so that every row fits
in memory; ``--size`` sets it in wall thicknesses instead. Times: mesh (checks, surface refinement,
TetGen, P2 basis), assembly (scikit-fem), solve (periodic reduction, six strains, tensor); wall and
CPU seconds of one run (the machine is shared: see CPU).
"""

import argparse
import time

import numpy as np
from scipy.sparse.linalg import cg, splu

import starvoronoi as sv
from starvoronoi.mechanics import solid_fe
from starvoronoi.mechanics.solid_cells import cubic_foam_solid

A, E, NU = 0.01, 1e9, 0.3


def plate(h_over_a):
    f = h_over_a / (1 - NU**2)
    return np.array([2 * E * f, NU * E * f, E * h_over_a / (2 * (1 + NU))])


def timed(function):
    start, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - start, time.process_time() - cpu


def element_size(h_over_a, args):
    if args.size is not None:
        return args.size * h_over_a * A
    return max(solid_fe.DEFAULT_SIZE_FACTOR * h_over_a * A, A / args.cap)


def foam_row(h_over_a, args):
    """One table row: the cell's tensor against the plates, its mesh and times."""
    material = sv.Material(E, NU, 1.0)
    size = element_size(h_over_a, args)
    sim, mesh_wall, mesh_cpu = timed(lambda: sv.SolidHomogenization(cubic_foam_solid(A, h_over_a * A), material, size))
    _, asm_wall, asm_cpu = timed(sim.stiffness)
    C, solve_wall, solve_cpu = timed(sim.elasticity_tensor)
    got = np.array([C[0, 0], C[0, 1], C[3, 3]])
    deviation = got / plate(h_over_a) - 1
    spread = max(np.ptp(np.diag(C)[:3]) / C[0, 0], np.ptp(np.diag(C)[3:]) / C[3, 3])
    total = mesh_wall + asm_wall + solve_wall
    print(f"| {h_over_a:.3f} | {size / (h_over_a * A):.1f} | {sim.tetrahedra:,} | {sim.unknowns:,} | "
          + " | ".join(f"{d:+.2%} ({d / h_over_a:+.2f})" for d in deviation)
          + f" | {spread:.1e} | {mesh_wall:.1f} / {asm_wall:.1f} / {solve_wall:.1f} | {total:.1f} "
          f"({mesh_cpu + asm_cpu + solve_cpu:.1f}) |", flush=True)
    return sim


def table(args):
    print("| h/a | size / h | tetrahedra | unknowns | C11 / plate - 1 (/ (h/a)) | C12 | C44 | cubic spread "
          "| mesh / assembly / solve s | total s (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    return [foam_row(h, args) for h in args.h]


def convergence(sim):
    study, wall, _ = timed(lambda: sim.convergence(steps=2))
    print("\nconvergence (coarse to this mesh): element size, unknowns, C11 C12 C44 / E, change of C")
    for size, n, C, change in zip(study.element_sizes, study.unknowns, study.tensors, study.changes):
        print(f"  {size / A:.4f} a  {n:>9,}  {np.round(np.array([C[0, 0], C[0, 1], C[3, 3]]) / E, 6)}  {change:.2%}")
    print(f"  ({wall:.1f} s)")


def solvers(sim):
    """The periodic cell system of ``sim`` by SciPy's SuperLU (two orderings) and pyamg-preconditioned CG."""
    K, P = sim.stiffness(), sim._reduction
    A_ = (P.T @ K @ P).tocsr()
    macro = np.column_stack([sim._to_dofs(sim.nodes @ solid_fe._unit_strain(j)) for j in range(6)])
    B = -(P.T @ (K @ macro))
    print(f"\nsolvers on {A_.shape[0]:,} unknowns, {A_.nnz:,} nonzeros (six right-hand sides):")
    X, wall, cpu = timed(lambda: solid_fe.solve_spd(A_, B))
    print(f"  SuperLU, MMD(A^T+A), symmetric mode (chosen): {wall:.1f} s ({cpu:.1f} CPU)")
    reference = X
    if A_.shape[0] < 20_000:  # (its fill makes it minutes above)
        Y, wall, cpu = timed(lambda: splu(A_.tocsc()).solve(B))
        difference = np.abs(Y - reference).max() / np.abs(reference).max()
        print(f"  SuperLU, default COLAMD: {wall:.1f} s ({cpu:.1f} CPU), max difference {difference:.1e}")
    try:
        import pyamg
    except ImportError:
        print("  pyamg not installed: AMG-CG skipped")
        return
    modes = rigid_modes(sim.nodes[sim._free_nodes])
    variants = {
        "smoothed aggregation, symmetric strength": lambda M: pyamg.smoothed_aggregation_solver(
            M, B=modes, symmetry="symmetric"),
        "smoothed aggregation, evolution strength, energy-minimizing prolongation": lambda M: (
            pyamg.smoothed_aggregation_solver(M, B=modes, symmetry="symmetric", strength="evolution",
                                              smooth="energy")),
    }
    for name, build in variants.items():
        (Z, iterations, levels, setup), wall, cpu = timed(lambda: amg_cg(A_, B, build))
        print(f"  CG + {name} (pyamg, 6 rigid modes, {levels} levels): {wall:.1f} s ({cpu:.1f} CPU; setup "
              f"{setup:.1f} s), iterations {iterations}, max difference "
              f"{np.abs(Z - reference).max() / np.abs(reference).max():.1e}", flush=True)


def amg_cg(A_, B, build, rtol=1e-10, maxiter=1500):
    """CG preconditioned by one AMG V-cycle per iteration, column by column; (solution, iterations, levels, setup s)."""
    start = time.perf_counter()
    ml = build(A_.tobsr(blocksize=(3, 3)))
    setup = time.perf_counter() - start
    M = ml.aspreconditioner()
    iterations, out = [], np.empty_like(B)
    for j in range(B.shape[1]):
        count = [0]
        out[:, j], _ = cg(A_, B[:, j], rtol=rtol, atol=0.0, M=M, maxiter=maxiter,
                          callback=lambda _x: count.__setitem__(0, count[0] + 1))
        iterations.append(count[0])
    return out, iterations, len(ml.levels), setup


def rigid_modes(points):
    """``(3 n, 6)`` translations and rotations of ``points`` (rows x0, y0, z0, x1, ...): AMG's near-null space."""
    x, y, z = (points[:, i] - points[:, i].mean() for i in range(3))
    modes = np.zeros((len(points), 3, 6))
    modes[:, 0, 0] = modes[:, 1, 1] = modes[:, 2, 2] = 1.0
    modes[:, 1, 3], modes[:, 2, 3] = -z, y
    modes[:, 0, 4], modes[:, 2, 4] = z, -x
    modes[:, 0, 5], modes[:, 1, 5] = -y, x
    return modes.reshape(-1, 6)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.05, 0.02, 0.01, 0.005], help="wall thicknesses h/a")
    parser.add_argument("--cap", type=float, default=12.0, help="element size at least a / CAP (default 12)")
    parser.add_argument("--size", type=float, default=None, help="element size in wall thicknesses (overrides)")
    parser.add_argument("--convergence", action="store_true", help="refinement study of the last row's cell")
    parser.add_argument("--solvers", action="store_true", help="solver comparison on the last row's system")
    args = parser.parse_args()
    sims = table(args)
    if args.convergence:
        convergence(sims[-1])
    if args.solvers:
        solvers(sims[-1])


if __name__ == "__main__":
    main()
