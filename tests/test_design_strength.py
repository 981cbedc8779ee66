"""The strength proxy (design/strength.py): the constant-strain-triangle stresses against the shell's own
membrane energy and a closed form, the equilibrium of the unit-stress response, the p-norm's bounds, its rest
gradient against central differences of moved rest positions, the objective's total gradient (sites, angles,
radii, thickness) against finite differences of rebuilt designs, and named errors."""

from types import SimpleNamespace

import numpy as np
import pytest

from starvoronoi.design.measure import build_shell
from starvoronoi.design.objectives import build_objective
from starvoronoi.design.strength import (membrane_energy, strength, triangle_stresses, unit_stress_response,
                                         vertex_displacements)
from starvoronoi.mechanics import Homogenization
from starvoronoi.mechanics.gauge import strain_parametrization
from test_design_gradients import check_gradient, small_problem
from test_design_thickness import THICKNESS_STEP, thickness_problem

DIRECTION = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
SECTION = {"type": "strength", "direction": [1.0, 2.0, 3.0]}


@pytest.fixture(scope="module")
def cell():
    problem = small_problem(SECTION)
    shell = build_shell(problem.space, problem.space.initial, problem.mesh)
    return problem, shell, Homogenization(shell, problem.material, problem.options)


def test_triangle_stress_of_a_uniaxial_stretch():
    """A triangle in the xy plane under u = (eps x, -nu eps y, 0): uniaxial stress E eps, von Mises E eps."""
    rest = np.array([[[0.0, 0.0, 0.0], [1.0, 0.2, 0.0], [0.3, 0.8, 0.0]]])
    eps, nu, E = 1e-3, 0.3, 2e9
    displacement = rest * np.array([eps, -nu * eps, 0.0])
    s2, area = triangle_stresses(rest, displacement, E, nu)
    assert np.sqrt(s2[0]) == pytest.approx(E * eps, rel=1e-12)
    assert area[0] == pytest.approx(0.5 * (1.0 * 0.8 - 0.2 * 0.3), rel=1e-12)
    # a rigid rotation carries no stress
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) * 1e-4
    assert triangle_stresses(rest, rest @ rotation.T, E, nu)[0][0] < 1e-20 * (E * eps) ** 2


def test_unit_stress_response_is_the_equilibrium_and_its_membrane_energy_the_shells(cell):
    problem, shell, sim = cell
    dq = unit_stress_response(sim, DIRECTION)
    pmat = strain_parametrization(np.eye(3))
    nf = sim.shell_energy.n_free
    hessian, _ = sim._mask(sim.shell_energy.evaluate(sim._rest_free, np.eye(3), pmat, order=2).hessian.tocsr(),
                           sim._gauge_dofs)
    force = hessian @ dq
    dyad = np.array([DIRECTION[0] ** 2, DIRECTION[1] ** 2, DIRECTION[2] ** 2, DIRECTION[1] * DIRECTION[2],
                     DIRECTION[0] * DIRECTION[2], DIRECTION[0] * DIRECTION[1]])
    np.testing.assert_allclose(force[3 * nf:], sim.volume * dyad, rtol=1e-9)
    assert np.abs(force[:3 * nf]).max() < 1e-9 * np.abs(force[3 * nf:]).max()
    # the CST membrane energy of the response is the shell's membrane energy of it (second-order part)
    u = vertex_displacements(sim, dq)
    s = 1e-2 / np.abs(dq[3 * nf:]).max()  # strain 1e-2 at most
    y = sim._rest_free + s * dq[:3 * nf].reshape(nf, 3)
    F = (pmat @ (np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) + s * dq[3 * nf:])).reshape(3, 3)
    y2 = sim._rest_free + 0.5 * s * dq[:3 * nf].reshape(nf, 3)
    F2 = (pmat @ (np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) + 0.5 * s * dq[3 * nf:])).reshape(3, 3)
    # the membrane energy is quartic in s: 2 U(s/2) / (s/2)^2 - U(s) / s^2 cancels its cubic term
    u_full = sim.shell_energy.evaluate(y, F, pmat, order=0).stretch / s**2
    u_half = sim.shell_energy.evaluate(y2, F2, pmat, order=0).stretch / (0.5 * s) ** 2
    quadratic = 2.0 * u_half - u_full
    triangles = sim.shell.triangles
    assert membrane_energy(sim.shell.rest_vertices[triangles], u[triangles], sim.material) == pytest.approx(
        quadratic, rel=1e-4)


def test_p_norm_is_below_the_maximum_and_grows_towards_it(cell):
    _, _, sim = cell
    values = [strength(sim, DIRECTION, p, gradients=False) for p in (2.0, 8.0, 32.0)]
    assert all(v.value < v.maximum for v in values)
    assert values[0].value < values[1].value < values[2].value
    assert values[2].value > 0.7 * values[2].maximum


def test_rest_gradient_matches_central_differences_of_moved_rest_positions(cell):
    problem, shell, sim = cell
    base = strength(sim, DIRECTION)
    source, shift = shell.periodic_source, shell.periodic_shift
    move = np.random.default_rng(0).normal(size=shell.vertices.shape)[source]  # images move with their source

    def at(step):
        x = shell.vertices + step * move
        moved = SimpleNamespace(rest_vertices=x[source] + shell.size * shift, triangles=shell.triangles,
                                size=shell.size, periodic_source=source, periodic_shift=shift)
        return strength(Homogenization(moved, problem.material, problem.options), DIRECTION, gradients=False).value

    h = 1e-8
    fd = (at(h) - at(-h)) / (2 * h)
    assert np.sum(base.rest_gradient * move) == pytest.approx(fd, rel=1e-6)


def test_objective_gradient_matches_finite_differences_of_rebuilt_designs():
    problem = small_problem(SECTION)
    check_gradient(problem, np.random.default_rng(3).normal(size=problem.space.n_free))


def test_thickness_derivative_of_the_strength_objective():
    problem = thickness_problem({**SECTION, "density": 0.1, "density_tolerance": 0.5})
    z = problem.space.to_unit(problem.space.initial)
    along = np.zeros(problem.space.n_free)
    along[-1] = 1.0
    centre = problem.evaluate(z)
    plus, minus = (problem.evaluate(z + s * THICKNESS_STEP * along) for s in (1, -1))
    fd = (plus.objective - minus.objective) / (2 * THICKNESS_STEP)
    assert abs(fd) > 0
    assert centre.gradient[-1] == pytest.approx(fd, rel=1e-6)


def test_strength_of_struts_is_named():
    from test_design_run import SMALL, with_changes

    from starvoronoi.design import validate_config

    with pytest.raises(ValueError, match='objective "strength" needs cell.kind = "shell"'):
        validate_config(with_changes(SMALL, objective={"type": "strength"}, cell={"kind": "struts"}))


@pytest.mark.parametrize("section, message", [
    ({"type": "strength", "p_norm": 1.0}, "objective.p_norm must be from 2 to"),
    ({"type": "strength", "direction": [0, 0, 0]}, "objective.direction must be a nonzero 3-vector"),
])
def test_bad_strength_settings_are_named(section, message):
    with pytest.raises(ValueError, match=message):
        build_objective(section)
