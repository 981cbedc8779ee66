"""Grading configurations, run_grading and the ``starvoronoi grade`` command, end to end."""

import json
from pathlib import Path

import numpy as np
import pytest

from starvoronoi import cli, grading
from starvoronoi.grading import stiffness as stiffness_module
from starvoronoi.io import read_mesh
from starvoronoi.progress import Callbacks

SAMPLES = Path(__file__).resolve().parents[1] / "sample_files" / "grading"

SMALL = """
name = "small"
[domain]
box = { lo = [0.0, 0.0, 0.0], hi = [2.0, 1.0, 1.0] }
[layout]
lattice = "bcc"
cell_size = 0.5
origin = [0.25, 0.25, 0.25]
[metrics.M1]
shape = "icosahedron"
[metrics.M2]
shape = "icosahedron"
radius_factors = [0.4, 1.6]
seed = 2
[field]
kind = "ranges"
axis = "x"
ranges = [{ metric = "M1", hi = 0.5 }, { metric = "M2", lo = 1.5 }]
[infill]
skin = true
formats = ["obj", "stl"]
[stiffness]
refinement = false
"""


def small_config(tmp_path, text=SMALL):
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", sorted(p.name for p in SAMPLES.glob("*.toml")))
def test_sample_configs_load_and_their_normal_form_reloads_to_itself(name):
    config = grading.load_config(SAMPLES / name)
    assert grading.load_config(config) == config
    json.dumps(config)  # result.json stores it


def test_fig1_sample_is_the_papers_setup():
    config = grading.load_config(SAMPLES / "fig1_beam.toml")
    assert config["layout"]["lattice"] == "bcc"
    assert [config["metrics"][k].get("radius_factors") for k in ("M1", "M2", "M3")] == [None, [0.4, 1.6], [0.4, 1.6]]
    ranges = config["field"]["ranges"]
    assert [(r.get("lo"), r.get("hi")) for r in ranges] == [(None, -4.0), (-0.5, 0.5), (4.0, None)]
    assert grading.build_metric(config["metrics"]["M1"]).radii == pytest.approx(np.ones(12))
    m2 = grading.build_metric(config["metrics"]["M2"])
    factors = m2.radii
    assert np.all((factors >= 0.4) & (factors <= 1.6)) and np.ptp(factors) > 0.3
    np.testing.assert_array_equal(grading.build_metric(config["metrics"]["M2"]).vertices, m2.vertices)  # seeded


def edit(text, old, new):
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("cell_size = 0.5", "cell_size = -0.5", r"layout\.cell_size: must be positive"),
        ("cell_size = 0.5", "cellsize = 0.5", r"layout\.cellsize: unknown key"),
        ('metric = "M2", lo', 'metric = "M7", lo', r"field\.ranges\[1\]\.metric: names no metric"),
        (", lo = 1.5 }", " }", r"field\.ranges\[1\]\.lo: is required"),
        ('axis = "x"', 'axis = "w"', r"field\.axis: must be one of"),
        ('kind = "ranges"', 'kind = "spline"', r"field\.kind: must be one of"),
        ('formats = ["obj", "stl"]', 'formats = ["obj", "vrml"]', r"infill\.formats\[1\]"),
        ("skin = true", 'skin = "yes"', r"infill\.skin: must be true or false"),
        ("radius_factors = [0.4, 1.6]", "radius_factors = [1.6, 0.4]", r"metrics\.M2\.radius_factors"),
        ('shape = "icosahedron"\n[metrics.M2]', 'shape = "dodecahedron"\n[metrics.M2]', r"metrics\.M1\.shape"),
        ("box = {", 'mesh = "nowhere.obj"\nbox = {', r"domain: give exactly one of"),
        ("refinement = false", "refinement = 3", r"stiffness\.refinement: must be at most 1"),
        ("refinement = false", "material = { thickness = 0 }", r"stiffness\.material\.thickness"),
        ('lattice = "bcc"', 'lattice = "bcc"\ncount = 3', r"layout\.count: does not apply"),
        ("[infill]", "[infil]", r"infil: unknown key"),
        ("hi = 0.5 }", "hi = 0.5 ", "not valid TOML"),
    ],
)
def test_bad_configs_name_the_key(tmp_path, old, new, message):
    with pytest.raises(ValueError, match=message):
        grading.load_config(small_config(tmp_path, edit(SMALL, old, new)))


def test_errors_found_while_building_name_their_key(tmp_path):
    bad_radii = edit(SMALL, "radius_factors = [0.4, 1.6]", "radii = [1.0, 2.0]")
    with pytest.raises(ValueError, match=r"metrics\.M2: radii must have shape \(12,\)"):
        grading.run_grading(small_config(tmp_path, bad_radii), tmp_path / "out")
    huge_cells = edit(SMALL, "cell_size = 0.5", "cell_size = 50.0")
    with pytest.raises(ValueError, match=r"layout: no bcc lattice site"):
        grading.run_grading(small_config(tmp_path, huge_cells), tmp_path / "out")
    random = edit(edit(SMALL, 'lattice = "bcc"\ncell_size = 0.5\norigin = [0.25, 0.25, 0.25]',
                       'kind = "random"\ncount = 10'), "[stiffness]", "[stiffness]\nenabled = true")
    with pytest.raises(ValueError, match=r"stiffness\.lattice: is required for a random layout"):
        grading.load_config(small_config(tmp_path, random))
    with pytest.raises(FileNotFoundError):
        grading.load_config(tmp_path / "missing.toml")


def test_cli_grade_runs_end_to_end_and_resumes_from_its_cache(tmp_path, capsys, monkeypatch):
    config = small_config(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["grade", str(config), "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["status"] == "done"
    result = json.loads((out / "result.json").read_text())
    counts, files = result["counts"], result["files"]
    assert counts["sites"] == 19 and counts["distinct_metrics"] == 5 and counts["stiffness_failures"] == 0
    for key in ("cells_obj", "shell_obj", "cells_stl", "shell_stl", "sites", "plot", "stiffness_cache", "result"):
        assert Path(files[key]).is_file(), key
    vertices, triangles = read_mesh(files["shell_obj"])
    assert len(triangles) == counts["shell_triangles"] == counts["interface_triangles"] - counts[
        "excluded_triangles"] + counts["boundary_triangles"]
    arrays = np.load(files["sites"])
    assert arrays["sites"].shape == (19, 3) and np.all(np.isfinite(arrays["energy"]))
    np.testing.assert_array_equal(arrays["energy"], np.array([s["energy"] for s in result["stiffness"]])[
        arrays["metric_index"]])
    # Constant regions share the two end metrics' stiffness; each distinct metric was computed once.
    assert [s["sites"] for s in result["stiffness"]] and sum(s["sites"] for s in result["stiffness"]) == 19

    def must_not_run(metric, settings):
        raise AssertionError("the stiffness should come from the cache")

    monkeypatch.setattr(stiffness_module, "cell_stiffness", must_not_run)
    assert cli.main(["grade", str(config), "--out", str(out), "--quiet"]) == 0
    again = json.loads((out / "result.json").read_text())
    assert [s["energy"] for s in again["stiffness"]] == [s["energy"] for s in result["stiffness"]]


def test_progress_and_stop(tmp_path):
    config = small_config(tmp_path)
    steps = []

    def stop_after_diagram():
        return len(steps) >= 2

    summary = grading.run_grading(config, tmp_path / "out", progress=Callbacks(
        lambda fraction, message, step, total: steps.append((step, total, message)), stop_after_diagram))
    assert summary["status"] == "stopped"
    assert [s[0] for s in steps] == [0, 1] and steps[0][1] == 2 + 5 + 1
    assert "19 sites, 5 distinct metrics" in steps[0][2]
    assert json.loads((tmp_path / "out" / "result.json").read_text())["status"] == "stopped"
    assert not (tmp_path / "out" / "stiffness.png").exists()
    assert summary["counts"]["diagram_vertices"] > 0

    steps.clear()
    text = edit(SMALL, "refinement = false", "enabled = false")
    summary = grading.run_grading(small_config(tmp_path, text), tmp_path / "out2", progress=Callbacks(
        lambda fraction, message, step, total: steps.append((step, total, message))))
    assert summary["status"] == "done" and summary["stiffness"] == []
    assert [s[0] for s in steps] == [0, 1, 2] and all(s[1] == 2 for s in steps)


def test_cli_reports_bad_configs_on_one_line(tmp_path, capsys):
    config = small_config(tmp_path, edit(SMALL, "cell_size = 0.5", "cell_size = 0"))
    assert cli.main(["grade", str(config), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "layout.cell_size" in error and "Traceback" not in error
