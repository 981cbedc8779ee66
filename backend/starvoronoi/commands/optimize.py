"""``starvoronoi optimize CONFIG.toml --out DIR [--resume]``: run an inverse-design job (starvoronoi.design)."""

from starvoronoi.design import DesignSettings, EvaluationError, run_optimization


def add_parser(subparsers):
    """Register the ``optimize`` subcommand."""
    parser = subparsers.add_parser(
        "optimize",
        help="optimize a metamaterial cell for target mechanics",
        description="Inverse design of a periodic Voronoi metamaterial cell (paper §3.5). Writes a checkpoint "
                    "every iteration, result.json, meshes and plots to --out.",
    )
    parser.add_argument("config", help="design configuration (TOML), e.g. sample_files/design/*.toml")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    return parser


def run(args):
    """Run the job, printing one progress line per iteration; exit code 0."""
    config = DesignSettings.read(args.config)  # read once: the run takes the settings as they are

    def progress(iteration, objective, message):
        print(message, flush=True)

    try:
        result = run_optimization(config, args.out, resume=args.resume, progress=progress)
    except EvaluationError as error:  # the configuration's starting design: the user's to change
        raise ValueError(f"{error} (change cell.seed or the [cell] table)") from None
    summary = f"{result['status']} ({result['stop_reason']})"
    if "objective" in result:
        summary += f": objective {result['objective']['initial']:.6g} -> {result['objective']['final']:.6g}"
    print(f"{summary}; {args.out}/result.json")
    return 0
