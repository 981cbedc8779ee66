"""The exact solid density next to the thin-shell estimate and the junction-corrected formula
(design/density.py, run.solid_density): closed forms on the simple-cubic cell (three orthogonal walls), the
corrected formula's gradient against finite differences of rebuilt designs, and on a random cell the
correction's error against the exact solid below the thin-shell estimate's."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.design.density import corrected_density, junction_edges
from starvoronoi.design.run import solid_density
from starvoronoi.periodic import lattices
from test_design_gradients import STEP, same_combinatorics, small_problem

A = 0.01


def test_simple_cubic_closed_forms():
    """Walls on the three cell planes: junctions along the three cube edges, four walls each (c_4 = 1); the
    solid is 3 a^2 h - 3 a h^2 + h^3 (inclusion-exclusion), the correction keeps all but the h^3 corner."""
    shell = sv.UnitCell(lattices.sc_sites(A), [sv.Metric.cube()], A).shell_mesh(exclude_self=False)
    edges, walls = junction_edges(shell)
    assert np.all(walls == 4)
    assert np.linalg.norm(shell.vertices[edges[:, 1]] - shell.vertices[edges[:, 0]], axis=1).sum() == pytest.approx(
        3 * A, rel=1e-12)
    h = 0.024 * A
    t = h / A
    report = solid_density(shell, h)
    assert report["thin_shell"] == pytest.approx(3 * t, rel=1e-12)
    assert report["corrected"] == pytest.approx(3 * t - 3 * t**2, rel=1e-12)
    assert report["exact"] == pytest.approx(3 * t - 3 * t**2 + t**3, rel=1e-9)
    assert report["corrected_minus_exact"] == pytest.approx(-t**3, rel=1e-6)


def test_corrected_density_gradient_matches_finite_differences_of_rebuilt_designs():
    problem = small_problem({"type": "auxetic_l1"})
    space = problem.space
    z = space.to_unit(space.initial)
    direction = np.random.default_rng(4).normal(size=space.n_free)
    h = 3e-4
    centre = problem.measure(space.from_unit(z), gradients=False).shell
    design = space.from_unit(z)
    jacobian = centre.parameter_jacobian(list(space.base_metrics), design.euler, list(design.radii)).tocsc()
    rho, gradient = corrected_density(centre, h, jacobian)
    sides = [problem.measure(space.from_unit(z + s * STEP * direction), gradients=False).shell for s in (1, -1)]
    for side in sides:
        assert same_combinatorics(side, centre)
    fd = (corrected_density(sides[0], h)[0] - corrected_density(sides[1], h)[0]) / (2 * STEP)
    assert abs(fd) > 1e-3 * rho
    assert space.unit_gradient(gradient, design) @ direction == pytest.approx(fd, rel=1e-5)


@pytest.mark.slow
def test_correction_beats_the_thin_shell_estimate_on_a_random_cell():
    """Three random octahedral sites: 47 triple junctions (with two sites, exclude_self drops the walls between
    copies of one site and junctions become two-wall folds, which the formula does not correct)."""
    cell = sv.UnitCell(lattices.random_sites(3, A, np.random.default_rng(0), 0.05), [sv.Metric.octahedron()] * 3, A)
    report = solid_density(cell.shell_mesh(), 0.024 * A)
    assert report["thin_shell_minus_exact"] > 0.01 * report["exact"]  # the overlaps are counted twice
    assert abs(report["corrected_minus_exact"]) < 0.2 * report["thin_shell_minus_exact"]
