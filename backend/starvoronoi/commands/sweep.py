"""``starvoronoi sweep CONFIG.toml --out DIR [--scheduler ADDRESS | --workers N] [--resume]``: a design sweep as
Dask tasks into a catalog (starvoronoi.catalog.sweep)."""

from starvoronoi.catalog import run_sweep
from starvoronoi.progress import Bar


def add_parser(subparsers):
    """Register the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep",
        help="run a sweep of designs or cell evaluations on Dask into a catalog",
        description="Each entry of the sweep is one Dask task; each result is written to --out (entries/ID.json "
                    "and a row of catalog.sqlite) as it finishes. Without --scheduler, an embedded local cluster.",
    )
    parser.add_argument("config", help="sweep configuration (TOML), e.g. sample_files/catalog/quick.toml")
    parser.add_argument("--out", required=True, help="output directory")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://HOST:8786")
    where.add_argument("--workers", type=int, help="worker processes of the embedded cluster (default: one per core)")
    parser.add_argument("--catalog", help="catalog file (default: OUT/catalog.sqlite); sweeps may share one")
    parser.add_argument("--resume", action="store_true", help="continue the sweep in --out (skip done entries)")
    return parser


def run(args):
    """Run the sweep with a progress bar; exit code 0, or 1 if an entry failed."""
    summary = run_sweep(args.config, args.out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                        catalog=args.catalog, progress=Bar("entry"))
    failed = len(summary["failed"])
    print(f"{len(summary['ran']) - failed} entries done, {failed} failed, {len(summary['skipped'])} skipped (done "
          f"before); catalog {summary['catalog']}")
    return 1 if failed else 0
