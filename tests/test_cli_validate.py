"""``starvoronoi validate``: the shell's tensors beside the solid FE tensor, as JSON and a plot.

``shell.cell_solid`` belongs to the printable-solids layer (built on another branch); here it is
replaced by the SC foam solid that it must return for this cell (walls of thickness h on the
cell's faces), so the command's own work is what is tested.
"""

import json

import numpy as np
import pytest

from starvoronoi import cli
from starvoronoi.mechanics.solid_cells import cubic_foam_solid
from starvoronoi.periodic.shell import ShellMesh

A, H = 0.01, 5e-4
SC_CELL = {"lattice": "sc", "size": A, "metric": {"shape": "octahedron"}, "exclude_self": False}


@pytest.fixture
def sc_solid(monkeypatch):
    monkeypatch.setattr(ShellMesh, "cell_solid",
                        lambda shell, thickness: cubic_foam_solid(shell.size, thickness, centre=(A / 2,) * 3),
                        raising=False)


def test_validate_writes_the_three_tensors_and_their_constants(tmp_path, sc_solid, capsys):
    spec = tmp_path / "cell.json"
    spec.write_text(json.dumps({"cell": SC_CELL, "material": {"youngs_modulus": 1e9, "poisson_ratio": 0.3}}))
    assert cli.main(["validate", str(spec), "--thickness", str(H), "--out", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "validation.json").read_text())
    assert (tmp_path / "out" / "youngs_modulus.png").stat().st_size > 0
    assert set(report["tensors"]) == {"shell hinge", "shell hinge a/8", "shell kirchhoff", "shell kirchhoff a/8",
                                      "solid"}
    plate_c11 = 2 * 1e9 * (H / A) / (1 - 0.3**2)  # membrane walls: the shell and (to O(h/a)) the solid
    for name, C in report["tensors"].items():
        assert np.array(C)[0, 0] == pytest.approx(plate_c11, rel=0.02), name
    solid = report["constants"]["solid"]
    assert solid["poisson_ratios"]["xy"] == pytest.approx(solid["poisson_ratios"]["yz"], rel=1e-2)
    assert report["solid_mesh"]["unknowns"] > 0
    assert "solid: E_x,y,z" in capsys.readouterr().out


def test_validate_refuses_a_bad_thickness(tmp_path, capsys):
    spec = tmp_path / "cell.json"
    spec.write_text(json.dumps(SC_CELL))
    assert cli.main(["validate", str(spec), "--thickness", "-1", "--out", str(tmp_path / "out")]) == 2
    assert "--thickness must be a positive number" in capsys.readouterr().err


def test_a_design_result_gives_its_final_design_and_material():
    from pathlib import Path

    from starvoronoi.commands.validate import load_cell

    path = Path(__file__).parents[1] / "sample_files" / "design" / "results" / "fig4_l2" / "result.json"
    result = json.loads(path.read_text())
    cell, shell, material, options = load_cell(path)
    assert len(cell.sites) == len(result["parameters"]["final"]["sites"])
    assert material.youngs_modulus == result["config"]["material"]["youngs_modulus"]
    assert material.poisson_ratio == result["config"]["material"]["poisson_ratio"]
    assert options == {"exclude_self": result["config"]["mesh"]["exclude_self"]}
    stored_faces = sum(line.startswith("f ") for line in (path.parent / "final.obj").read_text().splitlines())
    assert len(shell.triangles) == stored_faces  # the run's own final shell
