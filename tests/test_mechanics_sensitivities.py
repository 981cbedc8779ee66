"""Derivatives of stretch results with respect to the rest positions (implicit function theorem) vs finite differences."""

import numpy as np
import pytest

from starvoronoi.mechanics import Homogenization, NewtonOptions, PeriodicShell
from starvoronoi.mechanics.meshes import cubic_foam
from test_mechanics_shell_cell import perturbed

A = 0.01
TIGHT = NewtonOptions(tolerance=1e-12)
DIRECTION = np.array([1.0, 0.35, -0.2])


@pytest.fixture(scope="module")
def shell():
    return perturbed(cubic_foam(A, 2, 0.05), 0.01, 21)


def _moved(shell, delta, h):
    X = shell.rest_vertices + h * delta
    return PeriodicShell(X, shell.triangles, shell.size, shell.periodic_source, shell.periodic_shift)


def _periodic_direction(shell, seed):
    """A rest perturbation ``(nv, 3)`` that keeps the shell periodic: images move with their sources."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=shell.rest_vertices.shape)[shell.periodic_source]


@pytest.mark.parametrize("constraint", ["exact", "penalty"])
def test_energy_and_F_sensitivities_match_finite_differences(shell, constraint):
    sim = Homogenization(shell, options=TIGHT)
    result = sim.stretch(DIRECTION, 0.05, constraint=constraint)
    assert result.converged
    sens = sim.sensitivities(result)
    assert sens.energy.shape == shell.rest_vertices.shape
    assert sens.F.shape == (3, 3, *shell.rest_vertices.shape)
    h = 1e-6 * A
    for seed in (0, 1):
        delta = _periodic_direction(shell, seed)
        plus = Homogenization(_moved(shell, delta, h), options=TIGHT).stretch(DIRECTION, 0.05, constraint=constraint)
        minus = Homogenization(_moved(shell, delta, -h), options=TIGHT).stretch(DIRECTION, 0.05, constraint=constraint)
        fd_energy = (plus.energy - minus.energy) / (2 * h)
        fd_F = (plus.F - minus.F) / (2 * h)
        assert np.sum(sens.energy * delta) == pytest.approx(fd_energy, rel=1e-5)
        predicted_F = np.einsum("ijvc,vc->ij", sens.F, delta)
        np.testing.assert_allclose(predicted_F, fd_F, rtol=0, atol=1e-5 * np.abs(fd_F).max())
        assert np.abs(fd_F).max() > 0


def test_adjoint_of_a_position_objective(shell):
    """``L = w . x`` (not translation invariant: the gauge vertex follows its rest position)."""
    sim = Homogenization(shell, options=TIGHT)
    result = sim.stretch(DIRECTION, 0.03)
    rng = np.random.default_rng(4)
    weights = rng.normal(size=result.x.shape)
    dL_dF = rng.normal(size=(3, 3))
    gradient = sim.rest_gradient(result, dL_dx=weights, dL_dF=dL_dF)
    delta = _periodic_direction(shell, 7)
    h = 1e-6 * A

    def objective(sign):
        r = Homogenization(_moved(shell, delta, sign * h), options=TIGHT).stretch(DIRECTION, 0.03)
        return np.sum(weights * r.x) + np.sum(dL_dF * r.F)

    fd = (objective(1) - objective(-1)) / (2 * h)
    assert np.sum(gradient * delta) == pytest.approx(fd, rel=1e-5)


def test_forward_sensitivity_of_the_dofs(shell):
    """``dq/dX delta = -H^-1 (d^2U/dq dX) delta`` from the public Hessians."""
    from starvoronoi.mechanics.solvers import Factorization

    sim = Homogenization(shell, options=TIGHT)
    result = sim.stretch(DIRECTION, 0.04)
    delta = _periodic_direction(shell, 9)
    predicted = -Factorization(sim.hessian(result)).solve(sim.mixed_hessian(result) @ delta.ravel())
    h = 1e-6 * A
    plus = Homogenization(_moved(shell, delta, h), options=TIGHT).stretch(DIRECTION, 0.04)
    minus = Homogenization(_moved(shell, delta, -h), options=TIGHT).stretch(DIRECTION, 0.04)
    fd = (plus.dofs - minus.dofs) / (2 * h)
    # The gauge vertex sits at its rest position: its dofs move with X, not through the solve.
    top = sim.shell_energy.topology
    gauge_dofs = (3 * top.gauge[:, None] + np.arange(3)).ravel()
    predicted[gauge_dofs] = delta[top.free[top.gauge]].ravel()
    np.testing.assert_allclose(predicted, fd, rtol=0, atol=1e-5 * np.abs(fd).max())


def test_sensitivities_need_a_converged_result(shell):
    sim = Homogenization(shell, options=NewtonOptions(max_iterations=0))
    result = sim.stretch(DIRECTION, 0.05)
    assert not result.converged
    with pytest.raises(ValueError, match="converged"):
        sim.sensitivities(result)
