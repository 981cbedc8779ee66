"""Closed-cell cubic foam (three orthogonal walls per cell) against the closed-form StVK answers."""

import numpy as np
import pytest

from starvoronoi.mechanics import Homogenization, Material
from starvoronoi.mechanics.meshes import cubic_foam

A = 0.01
# Walls 1 mm thick (a / 10) stay flat up to 10 % stretch; at the paper's 0.3 mm they buckle (see below).
THICK = Material(thickness=1e-3)


def flat_foam_energy(material, strain, size=A):
    """Energy and transverse stretches of the flat-walled foam stretched along x, in closed form.

    Each wall (area ``a^2``) is uniformly strained: with the Green strain ``e1`` along x
    prescribed and ``e2, e3`` transverse, the walls normal to x, y and z carry ``(e2, e3)``,
    ``(e1, e3)`` and ``(e1, e2)``. The energy ``k_s a^2 sum ((1 - nu) tr E^2 + nu tr(E)^2)`` is a
    quadratic form ``v^T Q v`` in ``v = (e2, e3, 1)``, minimized by one 2x2 solve.
    """
    ks, nu = material.stretch_stiffness, material.poisson_ratio
    e1 = 0.5 * ((1 + strain) ** 2 - 1)
    coefficients = {"e1": np.array([0.0, 0.0, e1]), "e2": np.array([1.0, 0, 0]), "e3": np.array([0.0, 1, 0])}
    Q = np.zeros((3, 3))
    for first, second in (("e2", "e3"), ("e1", "e3"), ("e1", "e2")):
        p, q = coefficients[first], coefficients[second]
        Q += (1 - nu) * (np.outer(p, p) + np.outer(q, q)) + nu * np.outer(p + q, p + q)
    transverse = np.linalg.solve(Q[:2, :2], -Q[:2, 2])
    v = np.append(transverse, 1.0)
    return ks * size**2 * (v @ Q @ v), np.sqrt(1 + 2 * transverse)


@pytest.fixture(scope="module")
def thick_foam():
    return Homogenization(cubic_foam(A, 4), THICK)


@pytest.mark.parametrize("strain", [0.01, 0.1])
def test_uniaxial_energy_equals_closed_form(thick_foam, strain):
    result = thick_foam.stretch([1, 0, 0], strain)
    expected, stretches = flat_foam_energy(THICK, strain)
    assert result.converged, result.message
    assert result.energy == pytest.approx(expected, rel=1e-4)
    assert result.bending_energy < 1e-12 * result.energy  # the walls stay flat
    assert result.constraint_error < 1e-6
    np.testing.assert_allclose(np.diag(result.F), [1 + strain, *stretches], rtol=1e-6)
    np.testing.assert_allclose(result.F - np.diag(np.diag(result.F)), 0.0, atol=1e-9)


def test_paper_defaults_match_the_closed_form_at_small_strain():
    result = Homogenization(cubic_foam(A, 4)).stretch([0, 1, 0], 0.01)
    expected, _ = flat_foam_energy(Material(), 0.01)
    assert result.converged
    assert result.energy == pytest.approx(expected, rel=1e-4)


def test_thin_walls_buckle_at_ten_percent():
    """At h = 0.3 mm the flat state is a saddle at 10 %: the solver leaves it and finds a lower, bent minimum."""
    sim = Homogenization(cubic_foam(A, 4))
    result = sim.stretch([1, 0, 0], 0.1)
    flat, _ = flat_foam_energy(Material(), 0.1)
    assert result.converged, result.message
    assert result.energy < (1 - 1e-3) * flat
    assert result.bending_energy > 1e-3 * result.energy
    assert np.all(np.linalg.eigvalsh(sim.hessian(result).toarray()) > 0)


def test_elasticity_tensor_closed_form(thick_foam):
    C = thick_foam.elasticity_tensor()
    E, nu, h = THICK.youngs_modulus, THICK.poisson_ratio, THICK.thickness
    c11 = 2 * E * h / ((1 - nu**2) * A)
    c12 = nu * E * h / ((1 - nu**2) * A)
    for i in range(3):
        assert C[i, i] == pytest.approx(c11, rel=1e-4)
        for j in range(3):
            if i != j:
                assert C[i, j] == pytest.approx(c12, rel=1e-4)
    shear = np.diag(C)[3:]
    assert np.all(shear > 0)
    np.testing.assert_allclose(shear, shear[0], rtol=1e-8)
    off = C.copy()
    off[:3, :3] = 0
    off[3:, 3:] -= np.diag(shear)
    assert np.abs(off).max() < 1e-8 * c11


def test_poisson_ratio_from_F(thick_foam):
    """Linear limit of the transverse strain: ``nu_xy = C12 / (C11 + C12) = nu / (2 + nu)`` for this foam."""
    result = thick_foam.stretch([1, 0, 0], 1e-5)
    nu = THICK.poisson_ratio
    assert result.poisson_ratio([0, 1, 0]) == pytest.approx(nu / (2 + nu), rel=1e-4)
    np.testing.assert_allclose(result.transverse_strains, result.strain_along([0, 0, 1]), rtol=1e-10)
    S = np.linalg.inv(thick_foam.elasticity_tensor())
    assert result.poisson_ratio([0, 0, 1]) == pytest.approx(-S[2, 0] / S[0, 0], rel=1e-4)


def test_linear_poisson_ratio_is_the_closed_form(thick_foam):
    """The tensor's ``poisson_ratio`` (shared with the frame and the solid): ``nu / (2 + nu)`` on this foam, for
    any load along an axis and any transverse direction perpendicular to it (normalized, sign-free)."""
    nu = THICK.poisson_ratio
    assert thick_foam.poisson_ratio([1, 0, 0], [0, 1, 0]) == pytest.approx(nu / (2 + nu), rel=1e-6)
    assert thick_foam.poisson_ratio([0, 0, -3], [2, -2, 0]) == pytest.approx(nu / (2 + nu), rel=1e-6)
    with pytest.raises(ValueError, match="transverse must be a nonzero finite 3-vector"):
        thick_foam.poisson_ratio([1, 0, 0], [0, 0, 0])


def test_penalty_constraint_relaxes_towards_the_exact_one(thick_foam):
    exact = thick_foam.stretch([1, 0, 0], 0.01)
    paper = thick_foam.stretch([1, 0, 0], 0.01, constraint="penalty")
    stiff = thick_foam.stretch([1, 0, 0], 0.01, constraint="penalty", penalty=1e6)
    assert paper.converged and stiff.converged
    assert paper.constraint == "penalty" and paper.penalty == 1e3
    # The penalty lets the stretch fall short of the target, lowering the energy.
    assert 1e-6 < paper.constraint_error < 1e-1
    assert 0 < exact.energy - paper.energy < 0.1 * exact.energy
    # Error ~ 1/k: a thousand times stiffer, a thousand times closer.
    ratio = (exact.energy - stiff.energy) / (exact.energy - paper.energy)
    assert ratio == pytest.approx(1e-3, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("n", [8, 16])
def test_refined_foam_keeps_the_closed_form(n):
    """Refinement changes nothing for the flat foam: energies and tensor stay on the closed form."""
    sim = Homogenization(cubic_foam(A, n), THICK)
    for strain in (0.01, 0.1):
        result = sim.stretch([0, 0, 1], strain)
        assert result.converged
        assert result.energy == pytest.approx(flat_foam_energy(THICK, strain)[0], rel=1e-4)
    E, nu, h = THICK.youngs_modulus, THICK.poisson_ratio, THICK.thickness
    assert sim.elasticity_tensor()[0, 0] == pytest.approx(2 * E * h / ((1 - nu**2) * A), rel=1e-4)
