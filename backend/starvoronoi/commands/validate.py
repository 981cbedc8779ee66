"""``starvoronoi validate INPUT --thickness H --out DIR``: the shell model's tensor beside the solid's (volumetric FE).

INPUT is a cell spec (JSON, as the jobs take it: ``starvoronoi.specs``; optionally
``{"cell": {...}, "material": {...}}``) or a design run's ``result.json`` (its final design). Written to
DIR: ``validation.json`` (the shell tensor at the cell's mesh and refined to ``a / --refined``, with
each bending model, ``hinge`` (the paper's) and ``kirchhoff``, the solid's, directional Young's moduli along the axes and Poisson's ratios of each) and
``youngs_modulus.png`` (the directional-E surfaces side by side).

The solid is ``shell.cell_solid(thickness)`` of the printable-solids layer, meshed by
:class:`starvoronoi.SolidHomogenization`.
"""

import json
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from starvoronoi.design.plots import sphere_directions_grid  # noqa: E402
from starvoronoi.mechanics import Homogenization, Material, SolidHomogenization  # noqa: E402
from starvoronoi.mechanics.material import BENDING_MODELS  # noqa: E402
from starvoronoi.mechanics.tensors import directional_youngs_modulus, poisson_ratio  # noqa: E402
from starvoronoi.progress import PrintedLines, as_progress  # noqa: E402

AXES = np.eye(3)
POISSON_PAIRS = {"xy": (0, 1), "xz": (0, 2), "yx": (1, 0), "yz": (1, 2), "zx": (2, 0), "zy": (2, 1)}


def add_parser(subparsers):
    """Register the ``validate`` subcommand."""
    parser = subparsers.add_parser(
        "validate",
        help="compare the shell model with volumetric FE of the thickened cell",
        description="Shell tensor (the cell's mesh and refined) beside the periodic solid-FE tensor of the cell "
                    "thickened to --thickness; writes validation.json and youngs_modulus.png to --out.",
    )
    parser.add_argument("input", help="a cell spec (JSON) or a design run's result.json")
    parser.add_argument("--thickness", type=float, required=True, help="wall thickness h (m)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--element-size", type=float, default=None, help="solid FE element size (m); default: "
                        "SolidHomogenization's")
    parser.add_argument("--refined", type=int, default=8, help="refined shell mesh: edges of a / REFINED (default 8)")
    return parser


def load_cell(path):
    """``(cell, shell, material, refined_options)`` of a cell spec JSON or a design ``result.json``."""
    from starvoronoi import specs

    data = json.loads(Path(path).read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a JSON object (a cell spec or a design result.json)")
    if "config" in data and "parameters" in data:
        return _design_cell(data)
    cell_spec = data["cell"] if "cell" in data else data
    cell, shell = specs.shell_from_spec(cell_spec)
    material = specs.material_from_spec(data.get("material")) if "material" in data else Material()
    return cell, shell, material, {"exclude_self": cell_spec.get("exclude_self", True)}


def _design_cell(result):
    """The final design of a design run's result (as ``starvoronoi.jobs`` builds it)."""
    from starvoronoi import design

    config = design.validate_config(result["config"])
    final = result["parameters"]["final"]
    parts = design.build(config)
    cell = parts["space"].cell(design.Design(np.array(final["sites"]), np.array(final["euler"]),
                                             tuple(np.array(r) for r in final["radii"])))
    shell = parts["mesh"].build(cell)
    material = parts["material"]
    if "thickness" in final:  # (a design variable of the run)
        material = replace(material, thickness=final["thickness"])
    return cell, shell, material, {"exclude_self": config["mesh"]["exclude_self"]}


def engineering_constants(C):
    """Young's moduli along x, y, z (Pa) and the six Poisson's ratios ``nu_ij`` (load i, transverse j) of ``C``."""
    return {"youngs_modulus_xyz": directional_youngs_modulus(C, AXES).tolist(),
            "poisson_ratios": {name: poisson_ratio(C, AXES[i], AXES[j]) for name, (i, j) in POISSON_PAIRS.items()}}


def plot_youngs_moduli(path, tensors, n_theta=24):
    """Directional Young's modulus surfaces ``|E(d)| d``, one panel per named tensor, on a common scale."""
    d = sphere_directions_grid(n_theta)
    surfaces = {name: directional_youngs_modulus(C, d.reshape(-1, 3)).reshape(d.shape[:2]) for name, C in tensors.items()}
    r = max(float(s.max()) for s in surfaces.values())
    fig = plt.figure(figsize=(4.6 * len(surfaces), 4.6))
    for k, (name, surface) in enumerate(surfaces.items()):
        ax = fig.add_subplot(1, len(surfaces), k + 1, projection="3d")
        xyz = surface[..., None] * d
        ax.plot_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2], color="tab:blue", linewidth=0, alpha=0.8)
        ax.set_xlim(-r, r), ax.set_ylim(-r, r), ax.set_zlim(-r, r)
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(f"{name}\nE max {surface.max():.3g} Pa")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def validate(cell, shell, material, thickness, refined=8, element_size=None, shell_options=None, progress=None):
    """The report dict: shell tensors (mesh, refined; each bending model) and the solid's, with their constants.

    Shell tensors are named ``shell <bending>`` and ``shell <bending> a/<refined>`` for each of
    :data:`~starvoronoi.mechanics.material.BENDING_MODELS` (the membrane part is the same; which bending
    agrees with the solid is the question). ``progress`` (:class:`~starvoronoi.progress.Progress`) is told of
    each tensor; a stop request raises :class:`~starvoronoi.progress.Stopped` before the next one (nothing is
    written: a rerun starts over).
    """
    progress = as_progress(progress)
    total = 2 * len(BENDING_MODELS) + 1
    count = iter(range(total))

    def step(what):
        progress.check()
        k = next(count)
        progress.report(k / total, what, step=k, total=total)

    fine = cell.shell_mesh(target_edge_length=cell.size / refined, **(shell_options or {}))
    tensors = {}
    for bending in BENDING_MODELS:
        shell_material = replace(material, thickness=thickness, bending=bending)
        for name, mesh in ((f"shell {bending}", shell), (f"shell {bending} a/{refined}", fine)):
            step(f"the tensor of {name}")
            tensors[name] = Homogenization(mesh, shell_material).elasticity_tensor()
    step("the solid's tensor (volumetric FE)")
    solid = SolidHomogenization(shell.cell_solid(thickness), replace(material, thickness=thickness), element_size)
    tensors["solid"] = solid.elasticity_tensor()
    progress.report(1.0, "tensors done", step=total, total=total)
    return {
        "thickness": thickness, "cell_size": cell.size,
        "material": {"youngs_modulus": material.youngs_modulus, "poisson_ratio": material.poisson_ratio},
        "solid_mesh": {"element_size": solid.element_size, "tetrahedra": solid.tetrahedra, "unknowns": solid.unknowns},
        "shell_triangles": {"shell": len(shell.triangles), f"shell a/{refined}": len(fine.triangles)},
        "tensors": {name: C.tolist() for name, C in tensors.items()},
        "constants": {name: engineering_constants(C) for name, C in tensors.items()},
    }, tensors


def run(args):
    """Write ``validation.json`` and ``youngs_modulus.png`` to ``--out``; exit code 0."""
    if not (np.isfinite(args.thickness) and args.thickness > 0):
        raise ValueError(f"--thickness must be a positive number, got {args.thickness}")
    if args.refined < 1:
        raise ValueError(f"--refined must be a positive integer, got {args.refined}")
    cell, shell, material, options = load_cell(args.input)
    report, tensors = validate(cell, shell, material, args.thickness, args.refined, args.element_size, options,
                               PrintedLines())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.json").write_text(json.dumps(report, indent=1))
    plot_youngs_moduli(out / "youngs_modulus.png", tensors)
    for name, constants in report["constants"].items():
        E = ", ".join(f"{e:.4g}" for e in constants["youngs_modulus_xyz"])
        nu = constants["poisson_ratios"]
        print(f"{name:>20}: E_x,y,z = {E} Pa; nu_xy {nu['xy']:+.3f}, nu_xz {nu['xz']:+.3f}, nu_yz {nu['yz']:+.3f}")
    print(f"{out}/validation.json")
    return 0
