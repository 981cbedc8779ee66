"""Stretch tests on the paper's Voronoi cell and on meshes with needle triangles: every direction converges.

The nonlinear profile must reach the linear one as the strain vanishes: with the relative gap
``g(eps) = U / (V E(d) eps^2 / 2) - 1 = alpha eps + beta eps^2 + O(eps^3)`` (the energy's cubic term over its
quadratic one), Richardson extrapolation ``r(eps) = 2 g(eps / 2) - g(eps)`` removes the first-order term,
and ``|r(eps / 2)|`` must lie within the extrapolation's own error estimate ``|r(eps) - r(eps / 2)|``
(both ``O(eps^2)``; an error ``delta`` in ``E(d)`` would leave ``r = delta`` in both and fail).
"""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.mechanics import Homogenization, PeriodicShell, sphere_directions
from starvoronoi.mechanics.meshes import cubic_foam

STRAIN = 0.01
MAX_ITERATIONS = 12
"""A handful of Newton steps: from the linear guess, quadratic convergence needs 2-6 at this strain."""


@pytest.fixture(scope="module")
def paper_cell():
    """The paper's Table 2 start: 3 random sites with randomly rotated icosahedra, default refinement."""
    rng = np.random.default_rng(1)
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(3)]
    return Homogenization(sv.UnitCell.random(3, metrics, size=0.01, seed=1).shell_mesh())


def test_profile_converges_in_every_direction(paper_cell):
    directions = sphere_directions(30)
    profile = paper_cell.stiffness_profile(directions, STRAIN)
    assert profile.converged.all()
    assert profile.iterations.max() <= MAX_ITERATIONS
    linear = paper_cell.stiffness_profile(directions, STRAIN, linear=True)
    gap = profile.energy / linear.energy - 1
    # First order in eps with a coefficient of order one (a uniaxially stressed StVK bar has exactly eps + eps^2/4).
    assert np.all(np.abs(gap) < 3 * STRAIN)


def test_nonlinear_energy_tends_to_the_linear_one(paper_cell):
    directions = sphere_directions(30)[::5]
    linear = paper_cell.stiffness_profile(directions, 1.0, linear=True).energy  # V E(d) / 2
    gaps = {}
    for eps in (STRAIN, STRAIN / 2, STRAIN / 4):
        profile = paper_cell.stiffness_profile(directions, eps)
        assert profile.converged.all()
        gaps[eps] = profile.energy / (linear * eps**2) - 1
    coarse = 2 * gaps[STRAIN / 2] - gaps[STRAIN]
    fine = 2 * gaps[STRAIN / 4] - gaps[STRAIN / 2]
    assert np.all(np.abs(fine) <= np.abs(coarse - fine))
    # The first-order term is real: the gap halves with the strain.
    np.testing.assert_allclose(gaps[STRAIN / 2] / gaps[STRAIN], 0.5, rtol=0.1)


def _with_needles(shell, flatness):
    """``shell`` with every triangle that touches an image vertex split at a point ``flatness`` of its height off its first edge.

    Each split leaves a needle of aspect ``~flatness`` across the cell boundary: its membrane is
    ``1 / flatness`` times stiffer than its neighbours, the hardest case for the rounding of the
    energy and its gradient and for a stretch imposed on the lattice vectors.
    """
    X = list(shell.rest_vertices)
    source = list(shell.periodic_source)
    shift = list(shell.periodic_shift)
    triangles = []
    for a, b, c in shell.triangles:
        if np.all(shell.periodic_shift[[a, b, c]] == 0):
            triangles.append((a, b, c))
            continue
        middle = 0.5 * (shell.rest_vertices[a] + shell.rest_vertices[b])
        X.append(middle + flatness * (shell.rest_vertices[c] - middle))
        p = len(X) - 1
        source.append(p)
        shift.append([0, 0, 0])
        triangles += [(a, b, p), (b, c, p), (c, a, p)]
    return PeriodicShell(np.array(X), np.array(triangles), shell.size, np.array(source), np.array(shift))


def test_needle_triangles_across_the_boundary_converge():
    base = Homogenization(cubic_foam(0.01, 4, amplitude=0.05))
    needles = Homogenization(_with_needles(base.shell, 1e-3))
    for d in ([1, 0, 0], [0.3, 1, -0.4], [1, 1, 1]):
        result = needles.stretch(d, STRAIN)
        assert result.converged, result.message
        assert result.iterations <= MAX_ITERATIONS
        # The same equilibrium by continuation from half the strain.
        continued = needles.stress_strain(d, [STRAIN / 2, STRAIN]).results[-1]
        assert continued.converged and continued.energy == pytest.approx(result.energy, rel=1e-9)
        # The split changes only the hinge weights of the split triangles' edges (3 L^2 / A).
        assert result.energy == pytest.approx(base.stretch(d, STRAIN).energy, rel=0.05)
