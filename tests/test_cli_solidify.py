"""``starvoronoi solidify``: cell specs, a design's result.json and grading configurations to STL + 3MF +
report.json (read back with trimesh); bad input as one-line errors with exit code 2."""

import json
from pathlib import Path

import pytest

from starvoronoi import cli

A, H = 0.01, 5e-4
SC_CELL = {"lattice": "sc", "size": A, "metric": {"shape": "octahedron"}, "exclude_self": False}
RESULT = Path(__file__).parents[1] / "sample_files" / "design" / "results" / "fig4_l2" / "result.json"


def _spec(tmp_path):
    path = tmp_path / "cell.json"
    path.write_text(json.dumps({"cell": SC_CELL}))
    return path


def test_cell_spec_block_with_tiles_and_chamfer(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    out = tmp_path / "out"
    assert cli.main(["solidify", str(_spec(tmp_path)), "--thickness", "0.5", "--tiles", "2", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    exact = 8 * (3 * A**2 * H - 3 * A * H**2 + H**3)  # SC foam: a^3 - (a - h)^3 per cell
    assert report["volume"] == pytest.approx(exact, rel=1e-9)
    # the SC site sits at (a/2, a/2, a/2): walls on the planes 0 and a, the block [-a/2, 3a/2]^3 encloses
    # one whole cell, [0, a]^3
    assert report["bodies"] == 1 and report["trapped_voids"] == 1
    for name in ("solid.stl", "solid.3mf"):
        mesh = trimesh.load(out / name, force="mesh")
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(exact * 1e9, rel=1e-5)  # mm^3
    chamfered = tmp_path / "chamfered"
    assert cli.main(["solidify", str(_spec(tmp_path)), "--thickness", "0.5", "--chamfer", "0.2",
                     "--out", str(chamfered)]) == 0
    report = json.loads((chamfered / "report.json").read_text())
    assert report["chamfer"] == pytest.approx(2e-4)
    assert report["volume"] > exact / 8  # the chamfers add material in the corners between walls


def test_design_result_gives_its_final_design(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["solidify", str(RESULT), "--thickness", "0.3", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["bodies"] >= 1 and report["thickness"] == pytest.approx(3e-4)
    assert 0 < report["relative_density"] < 1
    assert report["relative_density_estimate"] == pytest.approx(report["relative_density"], rel=0.2)


@pytest.mark.parametrize("extra, message", [
    (["--thickness", "-1"], "thickness must be positive"),
    (["--thickness", "0.5", "--tiles", "0"], "k must be"),
    (["--thickness", "0.5", "--chamfer", "0.6"], "larger than the wall"),
    (["--thickness", "20"], "cell size"),
])
def test_bad_cell_input_is_one_line(tmp_path, capsys, extra, message):
    assert cli.main(["solidify", str(_spec(tmp_path)), *extra, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("starvoronoi solidify: error:")


def test_unknown_input_and_infill_tiles_are_one_line(tmp_path, capsys):
    mesh = tmp_path / "part.obj"
    mesh.write_text("v 0 0 0\n")
    assert cli.main(["solidify", str(mesh), "--thickness", "0.5", "--out", str(tmp_path / "out")]) == 2
    assert "INPUT is a result.json" in capsys.readouterr().err
    grading = Path(__file__).parents[1] / "sample_files" / "grading" / "l_shape_small.toml"
    assert cli.main(["solidify", str(grading), "--thickness", "0.5", "--tiles", "2", "--out", str(tmp_path / "o")]) == 2
    assert "--tiles and --chamfer are for cells" in capsys.readouterr().err
