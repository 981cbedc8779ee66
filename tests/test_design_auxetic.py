"""Auxetic design (paper Fig. 4): what the Poisson's ratios depend on, and that a short run makes a cell auxetic.

The shell energy is ``k_s A (...) + k_b 3 L^2 / A (...)`` with ``k_s ~ h`` and ``k_b ~ h^3`` (paper Eqs. 4-7):
scaling the cell and the wall thickness by the same factor ``s`` scales every term by ``s^3``, so the
deformation gradient of a stretch test depends on the ratio ``h / a`` only. Thinner walls relative to the cell
make bending cheaper than stretching, which is what lets a cell contract or expand by folding; the auxetic
sample configurations (``sample_files/design/fig4_*.toml``) are set at ``h / a = 3e-3`` for that reason. The
stored Fig. 4 designs are rebuilt and measured again in ``test_design_figures.py``.
"""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.design import DesignProblem, DesignSpace, initial_design
from starvoronoi.design.objectives import build_objective, transverse_report
from starvoronoi.design.optimize import Evaluator, OptimizerSettings, optimize
from starvoronoi.mechanics import Homogenization, Material

X = np.array([1.0, 0.0, 0.0])


def small_space(size):
    base = (sv.Metric.octahedron(),) * 2
    return DesignSpace(base, size, initial_design(base, size, seed=3), {"sites": True, "euler": True, "radii": True})


def stretch_x(size, thickness):
    """``(F, energy)`` of the 1 % stretch along x of the seed-3 two-octahedra cell of side ``size``."""
    space = small_space(size)
    shell = space.cell(space.initial).shell_mesh()
    result = Homogenization(shell, Material(thickness=thickness)).stretch(X, 0.01)
    assert result.converged
    return result.F, result.energy


def test_the_stretch_depends_on_thickness_over_cell_size_only():
    F, energy = stretch_x(0.01, 3e-4)
    for scale in (10.0, 0.5):
        F_scaled, energy_scaled = stretch_x(0.01 * scale, 3e-4 * scale)
        np.testing.assert_allclose(F_scaled, F, rtol=0, atol=1e-9)
        assert energy_scaled == pytest.approx(energy * scale**3, rel=1e-7)
    # and it does depend on that ratio: ten times thinner walls change the transverse strains
    F_thin, _ = stretch_x(0.01, 3e-5)
    assert abs(transverse_report(F_thin, 0.01)["poisson_xy"] - transverse_report(F, 0.01)["poisson_xy"]) > 1e-3


def test_a_short_l1_run_lowers_the_poisson_ratio():
    """Eight iterations on the two-octahedra cell at h / a = 3e-3 take nu_xy from 0.18 to about 0."""
    space = small_space(0.1)
    problem = DesignProblem(space, build_objective({"type": "auxetic_l1"}))

    def poisson_xy(z):
        measured = problem.measure(space.from_unit(z), gradients=False)
        return transverse_report(measured.F[0], 0.01)["poisson_xy"]

    z0 = space.to_unit(space.initial)
    state = optimize(Evaluator(problem.evaluate), z0, OptimizerSettings(max_iterations=8))
    assert state.objective < 0.8 * state.history[0]["objective"]
    assert poisson_xy(state.z) < poisson_xy(z0) - 0.1

