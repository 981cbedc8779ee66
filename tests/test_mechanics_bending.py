"""Bending: the hinge energy against closed-form continuum values, and its convergence under refinement.

The paper's hinge energy ``k_b 3 L^2 / A (theta - theta_rest)^2`` with ``k_b = D / 2`` (``D = E h^3 /
(12 (1 - nu^2))``) is not the Kirchhoff plate's ``D/2 ((2H)^2 - 2 (1 - nu) K)`` per area: on an inscribed
mesh its limit is ``k_b (12 H^2 - 8 K)``, so a sphere gets ``D (2H)^2 / 2`` but a cylinder three times the
plate's ``D kappa^2 / 2``. These tests pin those closed forms (see ``Material.bending_stiffness``).
"""

import numpy as np
import pytest
from scipy.integrate import quad

from starvoronoi.mechanics import Homogenization, Material
from starvoronoi.mechanics import _shell_kernels as kernels
from starvoronoi.mechanics.meshes import corrugated_sheet, cubic_foam

A = 0.01
AMPLITUDE = 0.05
CYLINDER_FACTOR = 3.0
"""The hinge energy of a cylinder over the plate's ``D kappa^2 / 2 * area``."""


def test_bending_stiffness_is_the_papers():
    m = Material()
    assert m.bending_stiffness == pytest.approx(1e9 * (3e-4) ** 3 / (24 * (1 - 0.45**2)), rel=1e-15)
    assert m.flexural_rigidity == pytest.approx(2 * m.bending_stiffness, rel=1e-15)


# Equilateral lattice: the three edges from the origin (0, 60, 120 degrees), each with its two opposite vertices.
_A1 = np.array([1.0, 0.0])
_A2 = np.array([0.5, np.sqrt(3.0) / 2.0])
_LATTICE_HINGES = [(_A1, _A2, _A1 - _A2), (_A2, _A2 - _A1, _A1), (_A2 - _A1, -_A1, _A2)]


def _hinge_energy_density(edge, angle, surface, material):
    """Hinge energy per area of a flat equilateral mesh (side ``edge``, turned by ``angle``) mapped by ``surface``.

    Every vertex of the lattice owns one edge of each direction and an area ``sqrt(3)/2 edge^2``; the
    three hinges at the origin, with their vertices mapped onto the surface, give the density there.
    """
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s], [s, c]])
    total = 0.0
    for e, u, v in _LATTICE_HINGES:
        flat = np.column_stack([edge * np.array([[0.0, 0.0], e, u, v]) @ turn.T, np.zeros(4)])
        constants = kernels.element_constants(flat, kernels.HINGE, np.array([material.bending_stiffness, 0.0]))
        total += kernels.element_energy(surface(flat), kernels.HINGE, constants, 0)[0]
    return total / (np.sqrt(3.0) / 2.0 * edge**2)


def _cylinder(radius):
    """Isometric wrap of the plane ``z = 0`` onto the cylinder of axis ``y`` through ``(0, 0, radius)``."""
    return lambda X: np.column_stack(
        [radius * np.sin(X[:, 0] / radius), X[:, 1], radius * (1.0 - np.cos(X[:, 0] / radius))]
    )


def _sphere(radius):
    """Central projection of the plane ``z = radius`` (the plane ``z = 0`` lifted) onto the sphere of centre 0."""
    def project(X):
        P = X + [0.0, 0.0, radius]
        return radius * P / np.linalg.norm(P, axis=1, keepdims=True)

    return project


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.0])
def test_cylinder_and_sphere_hinge_energies_against_the_continuum(angle):
    m = Material()
    radius = A
    D = m.flexural_rigidity
    plate_cylinder = 0.5 * D / radius**2  # D kappa^2 / 2
    willmore_sphere = 0.5 * D * (2.0 / radius) ** 2  # D (2H)^2 / 2
    for surface, reference in ((_cylinder(radius), CYLINDER_FACTOR * plate_cylinder), (_sphere(radius), willmore_sphere)):
        errors = [
            abs(_hinge_energy_density(edge, angle, surface, m) / reference - 1)
            for edge in radius * np.array([0.2, 0.1, 0.05])
        ]
        assert errors[-1] < 3e-3
        np.testing.assert_allclose(np.array(errors[:-1]) / errors[1:], 4.0, rtol=0.05)  # O(edge^2)


def continuum_flattening_energy(material):
    """Kirchhoff energy ``D/2 int kappa^2 dA`` of flattening one period of ``z = A a sin(2 pi x / a)``."""
    k = 2 * np.pi / A

    def integrand(x):
        slope = AMPLITUDE * A * k * np.cos(k * x)
        curvature = -AMPLITUDE * A * k**2 * np.sin(k * x) / (1 + slope**2) ** 1.5
        return curvature**2 * np.sqrt(1 + slope**2)

    return 0.5 * material.flexural_rigidity * A * quad(integrand, -A / 2, A / 2, epsabs=0, epsrel=1e-13)[0]


def test_flattening_energy_converges_quadratically_to_the_cylinder_limit():
    """A ruled sheet bends cylindrically: its hinge energy tends to ``CYLINDER_FACTOR`` times the plate's.

    On the grid ruled along y only the edges along y fold, each by ``theta ~ kappa (s_left + s_right) / 2``
    with ``3 L^2 / A_pair = 6 dy / (s_left + s_right)``, which sums to ``3 k_b a int kappa^2 ds``.
    """
    limit = CYLINDER_FACTOR * continuum_flattening_energy(Material())
    errors = []
    for n in (8, 16, 32):
        shell = corrugated_sheet(A, n, AMPLITUDE)
        flat = shell.rest_vertices.copy()
        flat[:, 2] = 0.0
        _, bend = Homogenization(shell).elastic_energy(flat)
        errors.append(bend / limit - 1)
    errors = np.abs(errors)
    assert errors[-1] < 1e-2
    np.testing.assert_allclose(errors[:-1] / errors[1:], 4.0, rtol=0.1)


def test_bending_at_equilibrium_converges_under_refinement():
    """Stretching a corrugated foam unbends its walls; the equilibrium energies settle as the mesh refines."""
    energies, bending = [], []
    for n in (4, 8, 16):
        result = Homogenization(cubic_foam(A, n, AMPLITUDE)).stretch([1, 0, 0], 0.05)
        assert result.converged
        energies.append(result.energy)
        bending.append(result.bending_energy)
    steps = np.abs(np.diff(energies))
    assert steps[1] < 0.6 * steps[0]
    assert steps[1] < 1e-2 * energies[-1]
    bend_steps = np.abs(np.diff(bending))
    assert bend_steps[1] < 0.6 * bend_steps[0]
    assert bending[-1] > 0.05 * energies[-1]  # bending is a real part of the answer
