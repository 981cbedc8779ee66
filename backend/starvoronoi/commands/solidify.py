"""``starvoronoi solidify INPUT --thickness H [--tiles K] [--chamfer C] --out DIR``: a printable solid.

INPUT is a grading configuration (so far; a design's ``result.json`` and cell configurations are not read
yet: use ``shell.solid`` from Python). Writes ``solid.stl``, ``solid.3mf``
(millimetres) and ``report.json`` into DIR. Sizes on the command line are in millimetres.
"""

import json
import sys
from pathlib import Path


def add_parser(subparsers):
    """Register ``solidify``."""
    parser = subparsers.add_parser(
        "solidify",
        help="thicken a cell, a design's result or a graded infill into a watertight printable solid",
        description="Thicken the walls of a cell (cell or design configuration, or a design's result.json) "
                    "or of a graded infill (grading configuration) into one closed solid; write STL, 3MF "
                    "(millimetres) and the printer report.",
    )
    parser.add_argument("input", help="result.json of a design run, a design/cell or a grading configuration")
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


def _solid(path, thickness, tiles, chamfer):
    """The solid of the input file (module notes)."""
    if path.suffix == ".toml":
        import tomllib

        if "domain" in tomllib.loads(path.read_text()):
            return _infill(path).solid(thickness)
    raise ValueError(f"{str(path)!r}: only grading configurations (TOML with a [domain] table) are read so far; "
                     "for a cell, call shell.solid(...) from Python")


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
