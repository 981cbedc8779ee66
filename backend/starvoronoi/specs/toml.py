"""The one TOML reader of the configuration files (design runs, sweeps, grading runs)."""

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


def read_toml(path):
    """The tables of a TOML file; bad TOML is a ``ValueError`` naming the file.

    Raises
    ------
    FileNotFoundError
    ValueError
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from error
