"""Bending: the hinge energy converges under refinement, to the value the mesh predicts."""

import numpy as np
from scipy.integrate import quad

from starvoronoi.mechanics import Homogenization, Material
from starvoronoi.mechanics.meshes import corrugated_sheet, cubic_foam

A = 0.01
AMPLITUDE = 0.05


def ruled_limit(material):
    """Limit of the hinge energy of flattening the sheet ``z = A a sin(2 pi x / a)``.

    On a grid ruled along y only the edges along y fold, each by the turning angle
    ``theta ~ kappa (s_left + s_right) / 2`` of the profile, with ``3 L^2 / A_pair =
    6 dy / (s_left + s_right)``; the sum tends to ``3 k_b a int kappa^2 ds``.
    """
    k = 2 * np.pi / A

    def integrand(x):
        slope = AMPLITUDE * A * k * np.cos(k * x)
        curvature = -AMPLITUDE * A * k**2 * np.sin(k * x) / (1 + slope**2) ** 1.5
        return curvature**2 * np.sqrt(1 + slope**2)

    return 3 * material.bending_stiffness * A * quad(integrand, -A / 2, A / 2, epsabs=0, epsrel=1e-13)[0]


def test_flattening_energy_converges_quadratically():
    limit = ruled_limit(Material())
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
