"""Command-line entry point ``starvoronoi``."""

import argparse

from starvoronoi import __version__


def main(argv=None):
    """Parse the command line; for now it only reports the version and usage.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        Process exit code.
    """
    parser = argparse.ArgumentParser(
        prog="starvoronoi",
        description="Exact 3D Voronoi diagrams with star-shaped polyhedral metrics.",
    )
    parser.add_argument("--version", action="version", version=f"starvoronoi {__version__}")
    parser.parse_args(argv)
    parser.print_help()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
