"""The shell thickness h as a design variable: its exact derivative (membrane ~ h, bending ~ h^3, from the
energy) against central differences of rebuilt designs for the energy, F and elasticity-tensor paths, the total
gradient in a random direction of all variables, named errors for bad bounds, and a stopped-and-resumed run
that continues like one run and reports the final h."""

import json
from dataclasses import replace

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.design import DesignProblem, DesignSpace, initial_design, run_optimization, validate_config
from starvoronoi.design.objectives import build_objective
from starvoronoi.mechanics import NewtonOptions
from test_design_gradients import A, OBJECTIVES, check_gradient
from test_design_run import SMALL, Callbacks, with_changes, without_seconds

H = 3e-4
THICKNESS_STEP = 1e-5
"""Unit-box step of h (4.5e-9 m): the geometry does not move, so the quotient's error is its h^2 term only."""


def thickness_problem(section):
    base = (sv.Metric.octahedron(),) * 2
    initial = replace(initial_design(base, A, seed=3), thickness=H)
    space = DesignSpace(base, A, initial, {"sites": True, "euler": True, "radii": True},
                        thickness_bounds=(0.5 * H, 2.0 * H))
    return DesignProblem(space, build_objective(dict(section)), options=NewtonOptions(tolerance=1e-12))


@pytest.mark.parametrize("name", ["profile", "auxetic_l2", "isotropic_stiffness"])
def test_thickness_derivative_matches_finite_differences(name):
    """profile: energies (envelope theorem); auxetic_l2: F (the solve dq/dh); isotropic_stiffness: the tensor
    and the density."""
    problem = thickness_problem(OBJECTIVES[name])
    z = problem.space.to_unit(problem.space.initial)
    along = np.zeros(problem.space.n_free)
    along[-1] = 1.0
    centre = problem.evaluate(z)
    plus, minus = (problem.evaluate(z + s * THICKNESS_STEP * along) for s in (1, -1))
    for side in (plus, minus):  # the same shell: only h moved
        np.testing.assert_array_equal(side.data.shell.vertices, centre.data.shell.vertices)
    assert plus.data.homogenization.material.thickness > H > minus.data.homogenization.material.thickness
    fd = (plus.objective - minus.objective) / (2 * THICKNESS_STEP)
    assert abs(fd) > 1e-3 * np.linalg.norm(centre.gradient)
    assert centre.gradient[-1] == pytest.approx(fd, rel=1e-6)
    fd_r = (plus.residuals - minus.residuals) / (2 * THICKNESS_STEP)
    np.testing.assert_allclose(centre.jacobian[:, -1], fd_r, rtol=0, atol=1e-6 * np.abs(fd_r).max())


def test_density_is_proportional_to_the_thickness():
    problem = thickness_problem(OBJECTIVES["auxetic_l1_density"])
    space = problem.space
    m = problem.measure(space.initial)
    assert m.density == pytest.approx(m.shell.area * H / A**3, rel=1e-12)
    assert space.unit_gradient(m.density_dp, space.initial)[-1] == pytest.approx(
        m.shell.area / A**3 * (1.5 * H), rel=1e-12)  # drho/dh times dh/dz (bounds 0.5 H .. 2 H)


def test_total_gradient_with_the_thickness_free():
    problem = thickness_problem(OBJECTIVES["auxetic_l1_density"])
    check_gradient(problem, np.random.default_rng(5).normal(size=problem.space.n_free))


@pytest.mark.parametrize("parameters, message", [
    ({"thickness": True, "thickness_bounds": [2.0, 0.5]}, r"thickness_bounds must be \[low, high\] with 0 < low"),
    ({"thickness": True, "thickness_bounds": [0.0, 2.0]}, r"thickness_bounds must be \[low, high\] with 0 < low"),
    ({"thickness": True, "thickness_bounds": [0.5, 40.0]}, "not below half the cell size"),
])
def test_bad_thickness_bounds_are_named(parameters, message):
    with pytest.raises(ValueError, match=message):
        validate_config(with_changes(SMALL, parameters=parameters))


def test_thickness_needs_a_shell():
    with pytest.raises(ValueError, match='parameters.thickness = true needs cell.kind = "shell"'):
        validate_config(with_changes(SMALL, parameters={"thickness": True}, cell={"kind": "struts"}))


def test_a_space_whose_bounds_miss_the_thickness_is_named():
    base = (sv.Metric.octahedron(),) * 2
    initial = replace(initial_design(base, A, seed=3), thickness=H)
    with pytest.raises(ValueError, match="thickness bounds must satisfy 0 < low <= thickness <= high"):
        DesignSpace(base, A, initial, {"sites": True, "euler": True, "radii": True}, thickness_bounds=(2 * H, 3 * H))


def test_stopped_and_resumed_thickness_run_reports_the_final_thickness(tmp_path):
    config = with_changes(SMALL, parameters={"thickness": True},
                          objective={"type": "auxetic_l1", "density": 0.12, "density_tolerance": 0.01},
                          optimizer={"max_iterations": 1})
    straight = run_optimization(config, tmp_path / "straight")
    seen = []
    stopped = run_optimization(config, tmp_path / "split", progress=Callbacks(
        lambda x, m, iteration, objective: seen.append(iteration), lambda: len(seen) > 0))
    assert stopped["status"] == "stopped"
    resumed = run_optimization(config, tmp_path / "split", resume=True)
    assert without_seconds(resumed["history"]) == without_seconds(straight["history"])
    assert resumed["z"] == straight["z"] and resumed["parameters"] == straight["parameters"]
    final = straight["parameters"]["final"]["thickness"]
    assert straight["parameters"]["initial"]["thickness"] == pytest.approx(3e-4)
    properties = straight["properties"]["final"]
    # the start (rho = 0.0996) is 17 tolerances below the target: the step thickens the walls towards it
    assert final > 1.01 * 3e-4
    assert straight["properties"]["initial"]["relative_density"] < properties["relative_density"] <= 0.12 * 1.01
    assert properties["thickness"] == final
    assert properties["relative_density"] == pytest.approx(properties["area"] * final / 0.01**3, rel=1e-12)
    assert json.loads((tmp_path / "straight" / "result.json").read_text())["parameters"]["final"]["thickness"] == final
