"""``starvoronoi grade CONFIG.toml --out DIR``: a graded infill, its meshes and its stiffness plot.

The configuration format is described in :mod:`starvoronoi.grading.settings`; the files written in
:mod:`starvoronoi.grading.run`. Progress goes to stderr, the summary (counts and files) to stdout.
"""

import json
import sys


def add_parser(subparsers):
    """Register ``grade``."""
    parser = subparsers.add_parser(
        "grade",
        help="graded infill of a part (paper Fig. 1): meshes, pointwise stiffness, plot",
        description="Fill a part with a graded star-shaped Voronoi infill from a TOML configuration "
                    "(see sample_files/grading/), write its meshes, the pointwise homogenized stiffness "
                    "and its plot into DIR. Rerunning into the same DIR reuses the stiffness computed so far.",
    )
    parser.add_argument("config", help="TOML configuration file")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    parser.add_argument("--no-stiffness", action="store_true", help="skip the stiffness computation and plot")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    return parser


def run(args):
    """Run the grading; exit code 0 when done."""
    from starvoronoi.grading import load_config, run_grading

    config = load_config(args.config)
    if args.no_stiffness:
        config["stiffness"]["enabled"] = False

    def progress(step, total, message):
        if not args.quiet:
            print(f"[{step}/{total}] {message}", file=sys.stderr, flush=True)

    summary = run_grading(config, args.out, progress=progress)
    print(json.dumps({key: summary[key] for key in ("status", "counts", "files")}, indent=1))
    return 0
