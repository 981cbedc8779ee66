"""Starting a design run at a given design (``cell.sites``, ``cell.euler`` and ``cell.radii``), and resuming
checkpoints written before a configuration key existed."""

import json

import numpy as np
import pytest

from starvoronoi.design import run_optimization, validate_config
from starvoronoi.design.settings import build

RANDOM = {
    "name": "given",
    "cell": {"sites": 2, "metric": "octahedron", "seed": 3},
    "objective": {"type": "auxetic_l1"},
    "optimizer": {"max_iterations": 1},
    "output": {"plots": False},
}
"""Two sites with octahedra (a fraction of a second per evaluation)."""


def given(design, **cell):
    """RANDOM's configuration starting at ``design`` (a :class:`Design`), with ``cell`` keys changed."""
    config = json.loads(json.dumps(RANDOM))
    config["cell"].update(sites=design.sites.tolist(), euler=design.euler.tolist(),
                          radii=[r.tolist() for r in design.radii], **cell)
    return config


@pytest.fixture(scope="module")
def moved():
    """A design away from RANDOM's start: its first optimizer variables moved inside the box."""
    space = build(validate_config(RANDOM))["space"]
    z = space.to_unit(space.initial)
    z = np.clip(z + np.random.default_rng(5).uniform(-0.05, 0.05, len(z)), 0.0, 1.0)
    return space.from_unit(z)


def test_a_run_starts_at_the_given_design(moved):
    space = build(validate_config(given(moved)))["space"]
    np.testing.assert_array_equal(space.initial.vector, moved.vector)
    # the optimizer's variables of the start map back to it (no clipping at the bounds)
    np.testing.assert_allclose(space.from_unit(space.to_unit(space.initial)).vector, moved.vector, rtol=1e-12)
    random_start = build(validate_config(RANDOM))["space"].initial
    assert not np.allclose(random_start.vector, moved.vector)  # the radii matter: the base ones differ
    assert not np.allclose(np.concatenate(random_start.radii), np.concatenate(moved.radii))


def test_given_radii_are_the_measured_design(tmp_path, moved):
    result = run_optimization(given(moved, seed=11), tmp_path / "run")
    initial = result["parameters"]["initial"]
    np.testing.assert_allclose(np.concatenate(initial["radii"]), np.concatenate(moved.radii), rtol=1e-12)
    np.testing.assert_allclose(initial["sites"], moved.sites, rtol=1e-12)


@pytest.mark.parametrize("radii, message", [
    ([[1.0] * 6], r"cell.radii lists 1 radius lists for 2 sites"),
    ([[1.0] * 6, [1.0] * 5], r"cell.radii\[1\] must list 6 positive radii"),
    ([[1.0] * 6, [1.0] * 5 + [-1.0]], r"cell.radii\[1\] must list 6 positive radii"),
    ([[1.0] * 6, [1.0] * 5 + [True]], r"cell.radii\[1\] must list 6 positive radii"),
    ([[1.0] * 6, 1.0], r"cell.radii\[1\] must list 6"),
    ([[1.0] * 6, [1.0] * 5 + [2.5]], r"cell.radii lie outside parameters.radius_bounds"),
    ([[0.4] + [1.0] * 5, [1.0] * 6], r"cell.radii lie outside parameters.radius_bounds"),
])
def test_bad_radii_are_named(radii, message):
    config = json.loads(json.dumps(RANDOM))
    config["cell"]["radii"] = radii
    with pytest.raises(ValueError, match=message):
        validate_config(config)


def test_radii_within_wider_bounds_are_accepted():
    config = json.loads(json.dumps(RANDOM))
    config["cell"]["radii"] = [[1.0] * 6, [1.0] * 5 + [2.5]]
    config["parameters"] = {"radius_bounds": [0.5, 3.0]}
    assert validate_config(config)["cell"]["radii"][1][5] == 2.5


def test_a_checkpoint_without_a_newer_key_resumes(tmp_path):
    straight = run_optimization(dict(RANDOM, optimizer={"max_iterations": 2}), tmp_path / "straight")
    out = tmp_path / "old"
    run_optimization(RANDOM, out)
    checkpoint = out / "checkpoint.json"
    saved = json.loads(checkpoint.read_text())
    del saved["config"]["cell"]["radii"]  # as written before cell.radii existed
    checkpoint.write_text(json.dumps(saved))
    resumed = run_optimization(dict(RANDOM, optimizer={"max_iterations": 2}), out, resume=True)
    assert resumed["iterations"] == 2
    assert [h["objective"] for h in resumed["history"]] == [h["objective"] for h in straight["history"]]
    # a key that changes what is optimized still refuses
    saved["config"]["cell"]["seed"] = 4
    checkpoint.write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"differs from the checkpoint's in \[cell\]"):
        run_optimization(dict(RANDOM, optimizer={"max_iterations": 3}), out, resume=True)
