"""Frame model against solid FE of the printable strut cell (issue 24): the beam model's node-stiffening error.

Usage::

    .venv/bin/python benchmarks/strut_solid_fe.py                         # SC and Kelvin at r/a = 0.05, 0.03
    .venv/bin/python benchmarks/strut_solid_fe.py --cell kelvin --r 0.04  # one row
    .venv/bin/python benchmarks/strut_solid_fe.py --cell sc --r 0.02 --size 6

Cell a = 1 cm, E = 1 GPa, nu = 0.3. ``sc``: one off-centre site with the octahedron metric (three struts of
length a, stretch-dominated along the axes); ``kelvin``: BCC octahedra, the Kelvin foam's 24 struts of
a / (2 sqrt 2) (bending-dominated). The solid is ``network.cell_solid(r)`` (equal-area 16-gon rods and node
balls), homogenized by ``sv.SolidHomogenization`` (P2 tetrahedra; element size ``--size`` radii, default the
solver's 4 mean wall thicknesses 2V/A, which is about 4 r for rods); the frame is ``sv.FrameHomogenization``
with the same radius (rigid joints, Euler-Bernoulli beams between the node centres). The frame leaves out
the joints' material (the beams overlap there, and the solid has a ball at each node), so the solid is
stiffer: the ratios below are that node-stiffening error (plus the FE's own mesh error, a few % at this
element size: ``SolidHomogenization.convergence``). One run per row, CPU and wall seconds (shared machine).
"""

import argparse
import time

import numpy as np

import starvoronoi as sv

A, E, NU = 0.01, 1e9, 0.3


def network(kind):
    if kind == "sc":
        cell = sv.UnitCell(np.array([[0.1, 0.2, -0.15]]) * A, [sv.Metric.octahedron()], A)
        return cell.strut_network(exclude_self=False)
    return sv.UnitCell.bcc(sv.Metric.octahedron(), size=A).strut_network()


def compliance_measures(C):
    S = np.linalg.inv(C)
    return 1 / S[0, 0], -S[0, 1] / S[0, 0]


def row(kind, r_over_a, size=None):
    net = network(kind)
    r = r_over_a * A
    material = sv.Material(E, NU)
    start, cpu = time.perf_counter(), time.process_time()
    solid = net.cell_solid(r)
    fe = sv.SolidHomogenization(solid, material, element_size=None if size is None else size * r)
    C = fe.elasticity_tensor()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    Cf = sv.FrameHomogenization(net, material, radius=r).elasticity_tensor()
    e, nu = compliance_measures(C)
    ef, nuf = compliance_measures(Cf)
    shortest = float(net.lengths.min())
    return {"cell": kind, "r/a": r_over_a, "r/L": r / shortest, "density": solid.relative_density,
            "slender density": net.relative_density(r), "triangles": len(solid.triangles), "unknowns": fe.unknowns,
            "E100 solid/frame": e / ef, "C11 solid/frame": C[0, 0] / Cf[0, 0], "C44 solid/frame": C[3, 3] / Cf[3, 3],
            "nu solid": nu, "nu frame": nuf, "wall s": wall, "cpu s": cpu}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell", choices=["sc", "kelvin"], action="append")
    parser.add_argument("--r", type=float, action="append", help="r / a (repeatable)")
    parser.add_argument("--size", type=float, default=None, help="element size in strut radii")
    args = parser.parse_args()
    for kind in args.cell or ["sc", "kelvin"]:
        for r in args.r or [0.05, 0.03]:
            result = row(kind, r, args.size)
            print(" | ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in result.items()),
                  flush=True)


if __name__ == "__main__":
    main()
