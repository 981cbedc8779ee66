"""The shell model against periodic solid FE of the cell that would be printed (issue 22's study).

Usage (each run appends JSON lines to --out; ``report`` turns them into the README's tables and a plot)::

    .venv/bin/python benchmarks/shell_vs_solid.py solid --cell bcc --h 0.02 --out study.jsonl
    .venv/bin/python benchmarks/shell_vs_solid.py shell --cell bcc --h 0.02 --out study.jsonl
    .venv/bin/python benchmarks/shell_vs_solid.py stretch --cell fig4_l2 --h 0.003 --out study.jsonl
    .venv/bin/python benchmarks/shell_vs_solid.py convergence --cell bcc --out study.jsonl
    .venv/bin/python benchmarks/shell_vs_solid.py report study.jsonl --plot docs/shell_vs_solid.png

``solid``: ``SolidHomogenization(shell.cell_solid(h))`` (default element size, or ``--size`` mean wall
thicknesses), with unknowns and wall/CPU seconds. ``shell``: ``Homogenization`` at the cell's default mesh
and refined to a/8 and a/16, for both bending models (``hinge``, the paper's, and ``kirchhoff``).
``stretch``: nu_xy, nu_xz of the 1 % stretch along x of the default shell (as the design runs
measure them), both bending models. ``convergence``: the shell (paper's hinge) at the default mesh, a/8, a/16, a/32 and Richardson-extrapolated
from the last three. Cells (a = 1 cm, E = 1 GPa, nu = 0.45 as in the paper): SC of octahedra, BCC and FCC of
regular icosahedra, a random 3-site cell of icosahedra (seed 0), the paper's 3-site cell, and the stored
Fig. 4 L2 design (``sample_files/design/results/fig4_l2``, rebuilt as ``tests/test_design_auxetic.py`` does;
its cell is 10 cm, so h is given as h/a throughout).
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

import starvoronoi as sv
from starvoronoi import specs
from starvoronoi.mechanics import Homogenization, Material, SolidHomogenization
from starvoronoi.mechanics.material import BENDING_MODELS
from starvoronoi.mechanics.tensors import directional_youngs_modulus, poisson_ratio

E, NU = 1e9, 0.45
A = 0.01
ROOT = Path(__file__).parents[1]
CELLS = {
    "sc": {"lattice": "sc", "size": A, "metric": {"shape": "octahedron"}, "exclude_self": False},
    "bcc": {"lattice": "bcc", "size": A, "metric": {"shape": "icosahedron"}},
    "fcc": {"lattice": "fcc", "size": A, "metric": {"shape": "icosahedron"}},
    "random3": {"lattice": "random", "n_sites": 3, "seed": 0, "size": A, "metric": {"shape": "icosahedron"}},
}
REFINEMENTS = (8, 16)
CONVERGENCE = (8, 16, 32)


def paper_cell():
    sites = np.array([[0.1, 0.2, -0.3], [-0.25, 0.05, 0.2], [0.3, -0.35, 0.0]]) * A
    metrics = [sv.Metric.icosahedron(), sv.Metric.cube().rotated([0.2, 0.4, 0.1]), sv.Metric.subdivided_octahedron()]
    cell = sv.UnitCell(sites, metrics, size=A)
    return cell, cell.shell_mesh(), {}


def fig4_l2_cell():
    """The stored nu = -1 design, rebuilt from its final parameters (as tests/test_design_auxetic.py)."""
    from starvoronoi.design import build

    stored = json.loads((ROOT / "sample_files/design/results/fig4_l2/result.json").read_text())
    config = stored["config"]
    config["cell"] = {**config["cell"], **stored["parameters"]["final"]}
    parts = build(config)
    space = parts["space"]
    cell = space.cell(space.initial)
    options = {"exclude_self": config["mesh"]["exclude_self"]}
    return cell, parts["mesh"].build(cell), options


def load(name):
    """``(cell, coarse shell, shell options)`` of a named cell."""
    if name == "paper3":
        return paper_cell()
    if name == "fig4_l2":
        return fig4_l2_cell()
    cell, shell = specs.shell_from_spec(CELLS[name])
    return cell, shell, {"exclude_self": CELLS[name].get("exclude_self", True)}


def measures(C):
    """Cubic averages and axis constants of a tensor (Pa)."""
    axes = np.eye(3)
    return {"C11": float(np.mean(np.diag(C)[:3])), "C12": float(np.mean([C[0, 1], C[0, 2], C[1, 2]])),
            "C44": float(np.mean(np.diag(C)[3:])),
            "E_xyz": directional_youngs_modulus(C, axes).tolist(),
            "nu_xy": poisson_ratio(C, axes[0], axes[1]), "nu_xz": poisson_ratio(C, axes[0], axes[2]),
            "nu_yz": poisson_ratio(C, axes[1], axes[2])}


def timed(function):
    start, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - start, time.process_time() - cpu


def record(out, **row):
    with open(out, "a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps({k: v for k, v in row.items() if k != "C"}), flush=True)


def run_solid(args):
    cell, shell, _ = load(args.cell)
    h = args.h * cell.size
    size = None if args.size is None else args.size * h
    solid, t_solid, c_solid = timed(lambda: shell.cell_solid(h))
    sim, t_mesh, c_mesh = timed(lambda: SolidHomogenization(solid, Material(E, NU, h), size))
    C, t_fe, c_fe = timed(sim.elasticity_tensor)
    record(args.out, kind="solid", cell=args.cell, h=args.h, size_factor=sim.element_size / h,
           tetrahedra=sim.tetrahedra, unknowns=sim.unknowns, wall={"cell_solid": t_solid, "mesh": t_mesh, "fe": t_fe},
           cpu={"cell_solid": c_solid, "mesh": c_mesh, "fe": c_fe}, C=C.tolist(), **measures(C))


def shell_meshes(cell, shell, options, refinements):
    yield "default", shell
    for n in refinements:
        yield f"a/{n}", cell.shell_mesh(target_edge_length=cell.size / n, **options)


def run_shell(args):
    cell, shell, options = load(args.cell)
    h = args.h * cell.size
    for mesh_name, mesh in shell_meshes(cell, shell, options, REFINEMENTS):
        for bending in BENDING_MODELS:
            C, wall, cpu = timed(lambda: Homogenization(mesh, Material(E, NU, h, bending)).elasticity_tensor())
            record(args.out, kind="shell", cell=args.cell, h=args.h, mesh=mesh_name, bending=bending,
                   triangles=len(mesh.triangles), wall=wall, cpu=cpu, C=C.tolist(), **measures(C))


def run_stretch(args):
    """The 1 % stretch along x of the default shell (the design runs' measure of nu), both bending models."""
    from starvoronoi.design.objectives import transverse_report

    cell, shell, _ = load(args.cell)
    h = args.h * cell.size
    for bending in BENDING_MODELS:
        result = Homogenization(shell, Material(E, NU, h, bending)).stretch(np.array([1.0, 0.0, 0.0]), 0.01)
        report = transverse_report(result.F, 0.01)
        record(args.out, kind="stretch", cell=args.cell, h=args.h, mesh="default", bending=bending,
               converged=bool(result.converged), nu_xy=report["poisson_xy"], nu_xz=report["poisson_xz"])


def run_convergence(args):
    cell, shell, options = load(args.cell)
    h = args.h * cell.size
    for mesh_name, mesh in shell_meshes(cell, shell, options, CONVERGENCE):
        C, wall, cpu = timed(lambda: Homogenization(mesh, Material(E, NU, h)).elasticity_tensor())
        record(args.out, kind="convergence", cell=args.cell, h=args.h, mesh=mesh_name, bending="hinge",
               triangles=len(mesh.triangles), wall=wall, cpu=cpu, C=C.tolist(), **measures(C))


# ----------------------------------------------------------------------------- report


def richardson(values, ratio=2.0):
    """Extrapolation of a sequence at mesh sizes ``s, s/2, s/4``: the observed order, then the limit."""
    v0, v1, v2 = values
    if (v1 - v0) * (v2 - v1) <= 0 or v2 == v1:
        return v2, float("nan")
    order = np.log(abs(v1 - v0) / abs(v2 - v1)) / np.log(ratio)
    return v2 + (v2 - v1) / (ratio**order - 1.0), order


def load_rows(path):
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    latest = {}
    for r in rows:  # a rerun replaces an earlier row of the same case
        latest[(r["kind"], r["cell"], r["h"], r.get("mesh"), r.get("bending"))] = r
    return list(latest.values())


def report(args):
    rows = load_rows(args.results)
    solids = sorted((r for r in rows if r["kind"] == "solid"), key=lambda r: (r["cell"], r["h"]))
    shells = {(r["cell"], r["h"], r["mesh"], r["bending"]): r for r in rows if r["kind"] == "shell"}
    print("| cell | h/a | solid C11 / C12 / C44 (MPa) | unknowns | model | default | a/8 | a/16 |")
    print("|---|---|---|---|---|---|---|---|")
    for s in solids:
        ref = np.array([s["C11"], s["C12"], s["C44"]])
        for bending in BENDING_MODELS:
            cells = []
            for mesh in ("default", "a/8", "a/16"):
                r = shells.get((s["cell"], s["h"], mesh, bending))
                cells.append("—" if r is None else " / ".join(
                    f"{v:+.0%}" for v in np.array([r["C11"], r["C12"], r["C44"]]) / ref - 1))
            head = (f"| {s['cell']} | {s['h']:.3f} | {ref[0] / 1e6:.3g} / {ref[1] / 1e6:.3g} / {ref[2] / 1e6:.3g} | "
                    f"{s['unknowns']:,} |" if bending == BENDING_MODELS[0] else "| | | | |")
            print(f"{head} {bending} | " + " | ".join(cells) + " |")
    print("\nPoisson's ratios nu_xy, nu_xz, nu_yz (solid; shell a/16 hinge; shell a/16 kirchhoff):")
    for s in solids:
        parts = [f"solid {s['nu_xy']:+.3f} {s['nu_xz']:+.3f} {s['nu_yz']:+.3f}"]
        for bending in BENDING_MODELS:
            for mesh in ("default", "a/16"):
                r = shells.get((s["cell"], s["h"], mesh, bending))
                if r is not None:
                    parts.append(f"{bending} {mesh} {r['nu_xy']:+.3f} {r['nu_xz']:+.3f} {r['nu_yz']:+.3f}")
        print(f"  {s['cell']} h/a {s['h']}: " + "; ".join(parts))
    convergence_table(rows)
    if args.plot:
        plot(solids, shells, args.plot)


def convergence_table(rows):
    conv = [r for r in rows if r["kind"] == "convergence"]
    if not conv:
        return
    print("\n| cell | triangles default / a/8 / a/16 / a/32 | C11 default / a/8 / a/16 / a/32 / extrapolated (MPa) "
          "| order | default's error C11 / C12 / C44 |")
    print("|---|---|---|---|---|")
    for cell in sorted({r["cell"] for r in conv}):
        by_mesh = {r["mesh"]: r for r in conv if r["cell"] == cell}
        if len(by_mesh) < 4:
            continue
        meshes = ["default", "a/8", "a/16", "a/32"]
        errors, order = [], None
        for key in ("C11", "C12", "C44"):
            values = [by_mesh[m][key] for m in meshes]
            limit, p = richardson(values[1:])
            errors.append(values[0] / limit - 1)
            if key == "C11":
                c11, c11_limit, order = values, limit, p
        print(f"| {cell} | " + " / ".join(str(by_mesh[m]["triangles"]) for m in meshes) + " | "
              + " / ".join(f"{v / 1e6:.4g}" for v in c11) + f" / {c11_limit / 1e6:.4g} | {order:.2f} | "
              + " / ".join(f"{e:+.1%}" for e in errors) + " |")


def plot(solids, shells, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({s["cell"] for s in solids})
    fig, axes = plt.subplots(1, len(cells), figsize=(3.6 * len(cells), 3.4), squeeze=False)
    for ax, cell in zip(axes[0], cells):
        rows = sorted((s for s in solids if s["cell"] == cell), key=lambda s: s["h"])
        h = np.array([s["h"] for s in rows])
        for key, marker in (("C11", "o"), ("C44", "s")):
            ax.axhline(1.0, color="k", lw=0.8)
            for bending, style in (("hinge", "--"), ("kirchhoff", ":")):
                ratio = [shells[(cell, s["h"], "a/16", bending)][key] / s[key]
                         if (cell, s["h"], "a/16", bending) in shells else np.nan for s in rows]
                ax.plot(h, ratio, style, marker=marker, label=f"{key} {bending} a/16")
        ax.set_xscale("log"), ax.set_title(cell), ax.set_xlabel("h / a")
    axes[0][0].set_ylabel("shell / solid")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    for name in ("solid", "shell", "stretch", "convergence"):
        p = sub.add_parser(name)
        p.add_argument("--cell", required=True, choices=[*CELLS, "paper3", "fig4_l2"])
        p.add_argument("--h", type=float, default=0.02, help="wall thickness over cell size")
        p.add_argument("--out", required=True)
        if name == "solid":
            p.add_argument("--size", type=float, default=None, help="element size in wall thicknesses")
    p = sub.add_parser("report")
    p.add_argument("results")
    p.add_argument("--plot", default=None)
    args = parser.parse_args()
    {"solid": run_solid, "shell": run_shell, "stretch": run_stretch, "convergence": run_convergence,
     "report": report}[args.what](args)


if __name__ == "__main__":
    main()
