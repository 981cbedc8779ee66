"""A bad ``--out`` path is a one-line error with exit code 2, like every other bad CLI input."""

import pytest

from starvoronoi import cli
from test_grading_run import small_config

DESIGN = """
[cell]
sites = 3
seed = 1
[objective]
type = "profile"
directions = 6
model = "linear"
[optimizer]
max_iterations = 1
[output]
plots = false
"""


def _design_config(tmp_path):
    path = tmp_path / "design.toml"
    path.write_text(DESIGN)
    return path


@pytest.mark.parametrize("command", ["optimize", "grade"])
def test_out_naming_an_existing_file(tmp_path, capsys, command):
    config = _design_config(tmp_path) if command == "optimize" else small_config(tmp_path)
    assert cli.main([command, str(config), "--out", str(config)]) == 2
    error = capsys.readouterr().err
    assert error == f"starvoronoi {command}: error: --out must be a directory, got the file {str(config)!r}\n"


def test_out_below_a_file(tmp_path, capsys):
    config = small_config(tmp_path)
    assert cli.main(["grade", str(config), "--out", str(config / "out")]) == 2
    error = capsys.readouterr().err
    assert error.startswith("starvoronoi grade: error: ") and "Not a directory" in error
    assert len(error.splitlines()) == 1
