"""Density and isotropy as nlopt inequality constraints (objective.constraints = "nlopt"): the constraint values'
closed forms, their hinges against the penalty terms, the constraint Jacobians and the unconstrained part's
gradient against finite differences of rebuilt designs, an MMA step on a problem with a known constrained
minimum, named errors, and a 5-iteration run that lowers the objective and approaches the constraints."""

import numpy as np
import pytest

from starvoronoi.design import run_optimization
from starvoronoi.design.density import (Constraint, Structure, density_constraint, hinge, isotropy_constraint,
                                        isotropy_term)
from starvoronoi.design.objectives import build_objective, hemisphere_directions
from starvoronoi.design.optimize import ConstrainedParts, Evaluation, OptimizerSettings, OptimizerState
from starvoronoi.design.steps.mma import mma_step
from starvoronoi.mechanics import Material
from test_design_gradients import STEP, same_combinatorics, small_problem
from test_mechanics_bounds import isotropic_tensor

CONSTRAINED = {"type": "isotropic_stiffness", "density": 0.1, "density_tolerance": 0.1, "directions": 6,
               "isotropy": 0.99, "constraints": "nlopt"}
"""On the 2-site test design (rho = 0.0996, E_min / E_max = 0.26) the isotropy constraints are violated and the
density band holds."""


def test_density_constraint_values():
    band = density_constraint(0.1, 0.02)
    for rho, expected in ((0.1, [-1.0, -1.0]), (0.102, [0.0, -2.0]), (0.097, [-2.5, 0.5])):
        c = band(Structure(rho, None, Material()))
        np.testing.assert_allclose(c.r, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c.dr_drho, [500.0, -500.0])
    upper = density_constraint(0.1, 0.02, "upper")(Structure(0.103, None, Material()))
    np.testing.assert_allclose(upper.r, [1.5], rtol=1e-12)


def test_isotropy_hinges_are_the_penalty_band():
    """The squared hinges of the isotropy constraints sum to the penalty band's squares, for any tensor."""
    directions = hemisphere_directions(10)
    C = isotropic_tensor(0.02e9, 0.3)
    C[3:, 3:] *= 0.4
    C[0, 1] = C[1, 0] = 1.2 * C[0, 1]
    s = Structure(0.1, C, Material())
    hinged = hinge(Constraint("isotropy", isotropy_constraint(directions, 0.9), 2.0))(s)
    penalty = isotropy_term(directions, 0.9, 2.0)(s)
    assert penalty.r @ penalty.r > 0
    assert hinged.r @ hinged.r == pytest.approx(penalty.r @ penalty.r, rel=1e-12)
    np.testing.assert_allclose(np.einsum("m,mij->ij", hinged.r, hinged.dr_dC),
                               np.einsum("m,mij->ij", penalty.r, penalty.dr_dC), rtol=1e-12)
    # an isotropic tensor satisfies every constraint with margin 1 (c = -1 at s_i = 0)
    c = isotropy_constraint(directions, 0.9)(Structure(0.1, isotropic_tensor(0.02e9, 0.3), Material())).r
    np.testing.assert_allclose(c, -1.0, atol=1e-9)


def test_constraint_jacobians_match_finite_differences_of_rebuilt_designs():
    problem = small_problem(CONSTRAINED)
    space = problem.space
    z = space.to_unit(space.initial)
    direction = np.random.default_rng(7).normal(size=space.n_free)
    centre = problem.evaluate(z)
    plus, minus = (problem.evaluate(z + s * STEP * direction) for s in (1, -1))
    for side in (plus, minus):
        assert same_combinatorics(side.data.shell, centre.data.shell)
    parts = centre.constrained
    assert len(parts.values) == 2 * 6 + 2 and np.max(parts.values) > 0  # violated isotropy, feasible density
    fd_c = (plus.constrained.values - minus.constrained.values) / (2 * STEP)
    np.testing.assert_allclose(parts.jacobian @ direction, fd_c, rtol=0, atol=1e-4 * np.abs(fd_c).max())
    fd = (plus.constrained.objective - minus.constrained.objective) / (2 * STEP)
    assert abs(fd) > 0
    assert parts.gradient @ direction == pytest.approx(fd, rel=1e-4)
    # the full objective is the part plus the squared hinges
    hinges = np.maximum(parts.values, 0.0)
    assert centre.objective == pytest.approx(parts.objective + hinges @ hinges, rel=1e-12)


def test_mma_step_takes_the_constraint():
    """min (z0 - 0.9)^2 + (z1 - 0.9)^2 subject to z0 + z1 <= 1 from (0.2, 0.2): one MMA run goes towards the
    constrained minimum (0.5, 0.5) and stays feasible (the unconstrained one, (0.9, 0.9), is not)."""

    def evaluate(z):
        d = z - 0.9
        c = np.array([(z.sum() - 1.0) / 0.1])
        parts = ConstrainedParts(float(d @ d), 2 * d, c, np.full((1, 2), 10.0))
        hinges = np.maximum(c, 0.0)
        return Evaluation(float(d @ d + hinges @ hinges), 2 * d + 20.0 * hinges, constrained=parts)

    z0 = np.array([0.2, 0.2])
    state = OptimizerState(z=z0, objective=evaluate(z0).objective)
    z, objective = mma_step(evaluate, state, OptimizerSettings(mma_evaluations=30), (np.zeros(2), np.ones(2)))
    assert z.sum() <= 1.0 + 1e-5
    np.testing.assert_allclose(z, [0.5, 0.5], atol=2e-2)
    assert objective < state.objective


@pytest.mark.parametrize("section, message", [
    ({"type": "profile", "constraints": "nlopt"}, 'constraints = "nlopt" needs a constraint'),
    ({"type": "profile", "constraints": "hard"}, "objective.constraints must be one of"),
    ({"type": "profile", "density_bound": "upper"}, "density_bound needs objective.density"),
    ({"type": "profile", "density": 0.1, "density_bound": "lower"}, "objective.density_bound must be one of"),
    ({"type": "isotropic_stiffness", "density": 1.5, "constraints": "nlopt"}, r"must be in \(0, 1\)"),
])
def test_bad_constraint_settings_are_named(section, message):
    with pytest.raises(ValueError, match=message):
        build_objective(section)


def test_penalty_and_nlopt_objectives_agree_on_feasible_designs():
    """Where every constraint holds the two modes give the same objective (the hinges vanish)."""
    loose = {**CONSTRAINED, "isotropy": 0.05}
    nlopt = small_problem(loose)
    penalty = small_problem({**loose, "constraints": "penalty"})
    m = nlopt.measure(nlopt.space.initial, gradients=False)
    c, _ = nlopt.constraint_values(m)
    assert np.all(c < 0)
    r_nlopt = nlopt.residuals(m)[0]
    r_penalty = penalty.residuals(penalty.measure(penalty.space.initial, gradients=False))[0]
    # the penalty's density term is quadratic inside the band too: compare the stiffness residual
    assert r_nlopt @ r_nlopt == pytest.approx(r_nlopt[0] ** 2, rel=1e-12)
    assert r_nlopt[0] == pytest.approx(r_penalty[0], rel=1e-12)


def test_five_iterations_with_constraints_lower_the_objective(tmp_path):
    config = {"name": "iso", "cell": {"sites": 2, "metric": "octahedron", "seed": 3},
              "objective": {**CONSTRAINED, "isotropy": 0.9}, "optimizer": {"max_iterations": 5},
              "output": {"plots": False}}
    result = run_optimization(config, tmp_path)
    assert result["iterations"] == 5
    assert any(h["step"].endswith("mma") and h["accepted"] for h in result["history"][1:])
    assert result["objective"]["final"] < 0.5 * result["objective"]["initial"]
    spw = {label: result["properties"][label]["stiffness_per_weight"] for label in ("initial", "final")}
    assert spw["final"]["e_min_over_e_max"] > spw["initial"]["e_min_over_e_max"] + 0.1  # towards the constraint
    assert abs(spw["final"]["relative_density"] / 0.1 - 1) <= 0.1 * 1.05  # the density band still (nearly) holds
    assert result["objective"]["constraints"] == "nlopt"
    report = result["report"]["final"]
    assert set(report["constraints"]) == {"isotropy", "density"}
    assert report["constraints"]["isotropy"] < result["report"]["initial"]["constraints"]["isotropy"]
