"""``starvoronoi solidify INPUT --thickness H [--tiles K] [--chamfer C] --out DIR``: a printable solid.

INPUT is a design's ``result.json`` (its final design), a cell spec JSON (as ``starvoronoi validate``
reads it), a design configuration TOML (its initial design) or a grading configuration TOML (a table
``[domain]``: the graded infill with its skin). Cells give ``shell.solid(H, k=K, chamfer=C)``; an infill
takes neither ``--tiles`` nor ``--chamfer``. Writes ``solid.stl``, ``solid.3mf`` (millimetres) and
``report.json`` into DIR. Sizes on the command line are in millimetres.
"""

import json
import sys
from pathlib import Path

from starvoronoi.progress import PrintedLines
from starvoronoi.specs import read_toml


def add_parser(subparsers):
    """Register ``solidify``."""
    parser = subparsers.add_parser(
        "solidify",
        help="thicken a cell, a design's result or a graded infill into a watertight printable solid",
        description="Thicken the walls of a cell (cell or design configuration, or a design's result.json) "
                    "or of a graded infill (grading configuration) into one closed solid; write STL, 3MF "
                    "(millimetres) and the printer report.",
    )
    parser.add_argument("input", help="result.json of a design run, a cell spec (.json), a design or grading "
                                      "configuration (.toml)")
    parser.add_argument("--thickness", type=float, required=True, metavar="H", help="wall thickness, mm")
    parser.add_argument("--tiles", type=int, default=1, metavar="K", help="K x K x K cells (cells only)")
    parser.add_argument("--chamfer", type=float, default=0.0, metavar="C", help="chamfer at junctions, mm")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    return parser


def _infill(path):
    """The graded infill a grading configuration describes (as ``starvoronoi grade`` builds it)."""
    from starvoronoi.grading.settings import build_metric, load_config
    from starvoronoi.grading.fields import as_site_metrics
    from starvoronoi.grading.infill import graded_infill
    from starvoronoi.grading.run import _prefixed, build_domain, build_field, build_layout

    cfg = load_config(path)
    domain = build_domain(cfg["domain"])
    metrics = {name: _prefixed(f"metrics.{name}", build_metric, spec) for name, spec in cfg["metrics"].items()}
    layout = build_layout(cfg["layout"], domain)
    field = build_field(cfg["field"], metrics)
    return graded_infill(domain, layout, as_site_metrics(field, layout.sites), cfg["infill"]["exclusion"])


def _design_shell(path):
    """The initial design's shell of a design configuration TOML."""
    from starvoronoi import design

    parts = design.build(design.validate_config(read_toml(path)))
    return parts["mesh"].build(parts["space"].cell(parts["space"].initial))


def _solid(path, thickness, tiles, chamfer):
    """The solid of the input file (module notes)."""
    if path.suffix == ".toml":
        if "domain" in read_toml(path):
            if tiles != 1 or chamfer != 0:
                raise ValueError("--tiles and --chamfer are for cells; a graded infill is one part")
            return _infill(path).solid(thickness, progress=PrintedLines())
        shell = _design_shell(path)
    elif path.suffix == ".json":
        from starvoronoi.commands.validate import load_cell

        shell = load_cell(path)[1]
    else:
        raise ValueError(f"{str(path)!r}: INPUT is a result.json or cell spec (.json), or a design or grading "
                         "configuration (.toml)")
    if not hasattr(shell, "solid"):
        raise ValueError(f"{str(path)!r} describes a strut network: strut solids are not available yet")
    return shell.solid(thickness, k=tiles, chamfer=chamfer)


def run(args):
    """Build, save and report; exit code 0."""
    path = Path(args.input)
    if not path.is_file():
        raise FileNotFoundError(f"no such input file: {args.input!r}")
    solid = _solid(path, args.thickness * 1e-3, args.tiles, args.chamfer * 1e-3)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    solid.save(out / "solid.stl")
    solid.save(out / "solid.3mf")
    report = solid.report()
    (out / "report.json").write_text(json.dumps(report, indent=1))
    print(report["message"])
    print(f"wrote {out / 'solid.stl'}, {out / 'solid.3mf'}, {out / 'report.json'}", file=sys.stderr)
    return 0
