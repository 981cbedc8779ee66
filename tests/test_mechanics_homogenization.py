"""Stretch tests over directions and strains: symmetry, linear limit, stress, continuation."""

import itertools

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from starvoronoi.mechanics import Homogenization, sphere_directions, spherical_direction
from starvoronoi.mechanics.gauge import gauge_basis, strain_parametrization
from starvoronoi.mechanics.meshes import cubic_foam
from test_mechanics_shell_cell import perturbed

A = 0.01


@pytest.fixture(scope="module")
def symmetric_foam():
    return Homogenization(cubic_foam(A, 4))


@pytest.fixture(scope="module")
def generic_cell():
    """Corrugated, randomly perturbed foam: no symmetry, bending and stretching both at work."""
    return Homogenization(perturbed(cubic_foam(A, 4, 0.05), 0.005, 11))


def _cube_group():
    """The 48 orthogonal matrices of the cube's symmetry group (signed permutations)."""
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            yield np.eye(3)[list(perm)] * np.array(signs)[:, None]


def test_gauge_basis_and_parametrization():
    rng = np.random.default_rng(0)
    for d in [*np.eye(3), *rng.normal(size=(5, 3))]:
        Q = gauge_basis(d)
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-14)
        assert np.linalg.det(Q) == pytest.approx(1.0)
        np.testing.assert_allclose(Q[:, 0], d / np.linalg.norm(d))
        t = rng.normal(size=6)
        F = (strain_parametrization(Q) @ t).reshape(3, 3)
        # F d = T11 d: the stretched fibre keeps its direction.
        np.testing.assert_allclose(F @ Q[:, 0], t[0] * Q[:, 0], atol=1e-14)
    np.testing.assert_allclose(gauge_basis([0, 1, 0]), np.eye(3)[:, [1, 2, 0]])
    np.testing.assert_allclose(spherical_direction(np.pi / 2, np.pi / 2), [0, 1, 0], atol=1e-15)
    d = sphere_directions(50)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.abs(d.mean(axis=0)).max() < 0.02


def test_cubic_structure_has_cubic_profiles(symmetric_foam):
    rng = np.random.default_rng(1)
    directions = rng.normal(size=(2, 3))
    group = list(_cube_group())
    picks = [group[i] for i in (5, 17, 30, 47)]
    for d in directions:
        base = symmetric_foam.stretch(d, 0.01)
        assert base.converged
        for g in picks:
            other = symmetric_foam.stretch(g @ d, 0.01)
            assert other.converged
            assert other.energy == pytest.approx(base.energy, rel=1e-7)
    C = symmetric_foam.elasticity_tensor()
    linear = symmetric_foam.youngs_modulus(np.array([g @ directions[0] for g in group]))
    np.testing.assert_allclose(linear, linear[0], rtol=1e-9)
    assert C[3, 3] < C[0, 0]  # the junctions resist shear only by bending


def test_small_strain_energy_is_the_linear_one(generic_cell):
    """``U(d) = V E(d) eps^2 / 2 + O(eps^3)``: the relative gap shrinks linearly with the strain."""
    directions = np.array([[1, 0, 0], [0.3, 1, -0.4], [1, 1, 1]], dtype=float)
    linear = generic_cell.stiffness_profile(directions, 1.0, linear=True).energy  # V E / 2 per unit strain^2
    gaps = []
    for eps in (1e-3, 1e-4):
        profile = generic_cell.stiffness_profile(directions, eps)
        assert profile.converged.all()
        gaps.append(profile.energy / (linear * eps**2) - 1)
    gaps = np.array(gaps)
    assert np.abs(gaps[1]).max() < 1e-3
    np.testing.assert_allclose(gaps[0] / gaps[1], 10.0, rtol=0.1)


def test_directional_youngs_modulus(generic_cell):
    C = generic_cell.elasticity_tensor()
    np.testing.assert_allclose(C, C.T)
    assert np.all(np.linalg.eigvalsh(C) > 0)
    S = np.linalg.inv(C)
    assert generic_cell.youngs_modulus([0, 0, 2]) == pytest.approx(1 / S[2, 2], rel=1e-12)
    d = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    s = np.array([0.5, 0.5, 0, 0, 0, 0.5])
    assert generic_cell.youngs_modulus(d) == pytest.approx(1 / (s @ S @ s), rel=1e-12)


def test_stress_is_the_energy_derivative(generic_cell):
    d = [0.2, -0.5, 1.0]
    h = 1e-5
    result = generic_cell.stretch(d, 0.05)
    plus = generic_cell.stretch(d, 0.05 + h, initial=result.dofs)
    minus = generic_cell.stretch(d, 0.05 - h, initial=result.dofs)
    fd = (plus.energy - minus.energy) / (2 * h) / generic_cell.volume
    assert result.stress == pytest.approx(fd, rel=1e-6)


def test_stress_strain_curve_by_continuation(generic_cell):
    curve = generic_cell.stress_strain([1, 0.2, 0], np.linspace(0, 0.2, 11))
    assert curve.converged.all()
    assert curve.energy[0] == pytest.approx(0.0, abs=1e-20) and np.all(np.diff(curve.energy) > 0)
    np.testing.assert_allclose(curve.sqrt_energy, np.sqrt(curve.energy))
    np.testing.assert_allclose(curve.F[0], np.eye(3), atol=1e-12)
    # Continuation reaches the same equilibria as solving each strain from scratch.
    for k in (4, 10):
        alone = generic_cell.stretch([1, 0.2, 0], curve.strain[k])
        assert alone.energy == pytest.approx(curve.energy[k], rel=1e-8)
    # dU/deps integrates back to U (Simpson's rule).
    integral = cumulative_simpson(curve.stress, x=curve.strain, initial=0.0) * generic_cell.volume
    np.testing.assert_allclose(integral[2::2], curve.energy[2::2], rtol=1e-3)
    with pytest.raises(ValueError):
        generic_cell.stress_strain([1, 0, 0], [0.0, 0.1, 0.05])


def test_profile_reports_per_direction(generic_cell):
    directions = sphere_directions(4)
    profile = generic_cell.stiffness_profile(directions, 0.01)
    linear = generic_cell.stiffness_profile(directions, 0.01, linear=True)
    assert profile.energy.shape == (4,) and profile.converged.all()
    assert np.all(profile.iterations >= 1)
    np.testing.assert_allclose(profile.energy, linear.energy, rtol=0.05)


def test_bad_arguments(generic_cell):
    with pytest.raises(ValueError):
        generic_cell.stretch([0, 0, 0], 0.01)
    with pytest.raises(ValueError):
        generic_cell.stretch([1, 0, 0], -1.5)
    with pytest.raises(ValueError):
        generic_cell.stretch([1, 0, 0], 0.01, constraint="lagrange")
    with pytest.raises(ValueError):
        generic_cell.stretch([1, 0, 0], 0.01, initial=np.zeros(3))
    with pytest.raises(ValueError):
        Homogenization(cubic_foam(A, 2), material="steel")


@pytest.mark.slow
def test_refined_cubic_profile_over_the_sphere():
    """A 40-direction nonlinear profile of a finer cubic foam is invariant under the cube group."""
    sim = Homogenization(cubic_foam(A, 8))
    directions = sphere_directions(40)
    profile = sim.stiffness_profile(directions, 0.01)
    assert profile.converged.all()
    rng = np.random.default_rng(2)
    group = list(_cube_group())
    for k in range(0, 40, 8):
        g = group[rng.integers(48)]
        assert sim.stretch(g @ directions[k], 0.01).energy == pytest.approx(profile.energy[k], rel=1e-7)
