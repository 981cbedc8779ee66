"""The README's design figures are what the current build gives.

Every ``sample_files/design/results/NAME/result.json`` is a stored run of ``sample_files/design/NAME.toml``: its
configuration, the final design's parameters (site coordinates, Euler angles, metric radii) and what the run
measured at that design (``report``: the objective's figures, e.g. RMS and max deviation of a profile fit or the
Poisson's ratios of an auxetic one; ``properties``: moduli, Poisson's ratios, density, stiffness per weight).
Each test rebuilds the final design from its parameters (a given design in the configuration: no optimization)
and measures it again as the run did (:func:`~starvoronoi.design.run.objective_figures`,
:func:`~starvoronoi.design.run.measured_properties`): every stored number must come out again to 1e-6 relative,
so a code change that moves a figure fails here. Then re-run the configuration, store the new result
(``tools/design_results.py store``) and move the README's table with it: its row of each stored result (the one
naming ``results/NAME/``) must give the stored figures before and after as :func:`headline` writes them.
"""

import json
from numbers import Number
from pathlib import Path

import numpy as np
import pytest

from starvoronoi.design import DesignProblem, build, load_config
from starvoronoi.design.plots import hashin_shtrikman_envelope
from starvoronoi.design.run import objective_figures, measured_properties
from starvoronoi.design.settings import with_defaults
from starvoronoi.mechanics.bounds import hashin_shtrikman_upper

ROOT = Path(__file__).parents[1]
RESULTS = ROOT / "sample_files" / "design" / "results"
STORED = sorted(RESULTS.glob("*/result.json"))

REL = 1e-6
"""Relative tolerance of a re-measured figure (a rebuild agrees to about 1e-12; the README gives 2-3 digits)."""
ABS = 1e-12
"""Absolute tolerance for figures that are zero to rounding (an objective of 1e-16, residuals of 1e-8)."""


def mismatches(stored, measured, where=""):
    """Where ``measured`` differs from ``stored`` (every entry of ``stored``; entries only ``measured`` has, such
    as a figure added to reports later, are not compared)."""
    if isinstance(stored, dict):
        if not isinstance(measured, dict):
            return [f"{where}: {measured!r} is not a table"]
        return [m for key, value in stored.items()
                for m in (mismatches(value, measured[key], f"{where}.{key}") if key in measured
                          else [f"{where}.{key}: not measured"])]
    if isinstance(stored, list):
        if not isinstance(measured, list) or len(measured) != len(stored):
            return [f"{where}: {len(stored)} entries stored, measured {measured!r}"]
        return [m for k, (a, b) in enumerate(zip(stored, measured)) for m in mismatches(a, b, f"{where}[{k}]")]
    if isinstance(stored, Number) and not isinstance(stored, bool):
        ok = isinstance(measured, Number) and measured == pytest.approx(stored, rel=REL, abs=ABS)
        return [] if ok else [f"{where}: stored {stored!r}, measured {measured!r}"]
    return [] if measured == stored else [f"{where}: stored {stored!r}, measured {measured!r}"]


def test_the_comparison_finds_a_moved_figure():
    stored = {"rms_deviation": 0.0156, "deviation": [0.01, -0.02], "message": "converged", "objective": 8.7e-16}
    assert mismatches(stored, json.loads(json.dumps(stored))) == []
    assert mismatches(stored, {**stored, "objective": 8.7e-16 + 1e-13, "extra": 1.0}) == []
    assert mismatches(stored, {**stored, "rms_deviation": 0.0156 * (1 + 1e-5)}) == [
        f".rms_deviation: stored 0.0156, measured {0.0156 * (1 + 1e-5)!r}"]
    assert mismatches(stored, {**stored, "deviation": [0.01, -0.0201]})[0].startswith(".deviation[1]")
    assert mismatches(stored, {**stored, "deviation": [0.01]})[0].startswith(".deviation: 2 entries")
    assert mismatches(stored, {k: v for k, v in stored.items() if k != "objective"}) == [".objective: not measured"]


def rebuilt_problem(stored):
    """The stored run's problem, its space starting at the stored final design."""
    config = json.loads(json.dumps(stored["config"]))
    config["cell"] = {**config["cell"], **stored["parameters"]["final"]}
    parts = build(config)
    return DesignProblem(parts["space"], parts["objective"], parts["material"], parts["mesh"], parts["newton"])


def test_every_stored_result_is_a_finished_run_of_its_sample_configuration():
    names = {path.parent.name for path in STORED}
    assert {"fig4_l2", "table2_isotropic"} <= names
    for path in STORED:
        stored = json.loads(path.read_text())
        assert stored["status"] == "finished", path
        # the stored configuration is the sample's (keys added since take their defaults)
        assert with_defaults(stored["config"]) == load_config(RESULTS.parent / f"{path.parent.name}.toml"), path
        assert {"report", "properties", "parameters", "objective"} <= set(stored), path


@pytest.mark.parametrize("path", STORED, ids=lambda path: path.parent.name)
def test_the_stored_design_measures_as_its_run_reported(path):
    stored = json.loads(path.read_text())
    problem = rebuilt_problem(stored)
    design = problem.space.initial
    report = objective_figures(problem, design)
    assert report["objective"] == pytest.approx(stored["objective"]["final"], rel=REL, abs=ABS)
    assert mismatches(stored["report"]["final"], report, "report.final") == []
    assert mismatches(stored["properties"]["final"], measured_properties(problem, design), "properties.final") == []


def headline(report):
    """The figure a README row gives of an objective's report: a fit's RMS and max deviation, a stiffness-per-weight
    design's ratio to the Hashin-Shtrikman bound and isotropy, an auxetic design's Poisson's ratios."""
    if "stiffness_per_weight" in report:
        figures = report["stiffness_per_weight"]
        return f"E_H/E_HS = {figures['ratio_to_hs']:.3g}, E_min/E_max = {figures['e_min_over_e_max']:.3g}"
    if "rms_deviation" in report:
        return f"RMS {100 * report['rms_deviation']:.3g} %, max {100 * report['max_deviation']:.3g} %"
    return f"ν_xy = {report['poisson_xy']:.3f}, ν_xz = {report['poisson_xz']:.3f}"


def test_the_readme_table_gives_the_stored_figures():
    rows = [line for line in (ROOT / "README.md").read_text().splitlines() if line.startswith("|")]
    for path in STORED:
        stored = json.loads(path.read_text())
        row = [line for line in rows if f"results/{path.parent.name}/" in line]
        assert len(row) == 1, f"the README table has {len(row)} rows naming results/{path.parent.name}/"
        for label in ("initial", "final"):
            assert headline(stored["report"][label]) in row[0], (label, headline(stored["report"][label]), row[0])


@pytest.mark.parametrize("density", [0.013, 0.1, 0.5, 1.0])
def test_the_gamut_envelope_peaks_at_the_hashin_shtrikman_bound(density):
    """The envelope is ``E_HS / rho`` at the bound's own Poisson's ratio and lower at every other one; at
    ``rho = 1`` that is the solid (``E / E_s = 1`` at ``nu_s``)."""
    bound = hashin_shtrikman_upper(density, 1.0, 0.45)
    peak = hashin_shtrikman_envelope(density, 0.45, bound["poisson_ratio"])
    assert peak == pytest.approx(bound["youngs_modulus"] / density, rel=1e-12)
    others = bound["poisson_ratio"] + np.array([-0.5, -0.1, -1e-3, 1e-3, 0.1, 0.19])
    assert np.all(hashin_shtrikman_envelope(density, 0.45, others) < peak)
    if density == 1.0:
        assert bound["poisson_ratio"] == pytest.approx(0.45, abs=1e-12) and peak == pytest.approx(1.0, rel=1e-12)
