"""Objective residuals (paper Eqs. 14-19) on given energies and deformation gradients, the registry, and the
design space's parameter map: closed forms, brute force and finite differences, no mechanics."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.design import DesignSpace, Objective, Residuals, initial_design, register_objective
from starvoronoi.design.objectives import (OBJECTIVES, build_objective, hemisphere_directions, profile_target,
                                           scaled_fit)
from starvoronoi.geometry.metric import euler_matrix

RNG = np.random.default_rng(5)


def test_the_scale_is_eqs_15_and_17_and_minimizes_the_fit():
    U = RNG.uniform(1.0, 2.0, 7)
    target = RNG.uniform(0.5, 1.5, 7)
    weights = RNG.uniform(0.1, 10.0, 7)
    residuals, w = scaled_fit(U, target, weights)
    assert w == pytest.approx(np.sum(weights * U * target) / np.sum(weights * target**2))
    assert scaled_fit(U, target)[1] == pytest.approx(U @ target / (target @ target))  # Eq. 15

    def normalized(w):
        return np.sum(weights * (U - w * target) ** 2) / np.sum(weights * U**2)

    grid = np.linspace(0.5 * w, 1.5 * w, 20001)
    assert residuals.value == pytest.approx(normalized(w))
    assert normalized(w) <= np.min([normalized(x) for x in grid]) + 1e-15


def test_a_perfect_fit_is_zero_and_scales_do_not_matter():
    target = RNG.uniform(0.5, 1.5, 5)
    assert scaled_fit(3.7 * target, target)[0].value == pytest.approx(0.0, abs=1e-28)
    U = RNG.uniform(1.0, 2.0, 5)
    base = scaled_fit(U, target)[0].value
    assert scaled_fit(1e-3 * U, target)[0].value == pytest.approx(base)   # softer structure: same objective
    assert scaled_fit(U, 42.0 * target)[0].value == pytest.approx(base)  # target only up to a factor


def test_scaled_fit_residual_derivatives_by_finite_differences():
    U = RNG.uniform(1.0, 2.0, 6)
    target = RNG.uniform(0.5, 1.5, 6)
    weights = RNG.uniform(0.1, 10.0, 6)
    jac = scaled_fit(U, target, weights)[0].dr_dU
    h = 1e-7
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        fd = (scaled_fit(U + e, target, weights)[0].r - scaled_fit(U - e, target, weights)[0].r) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-6, atol=1e-9)


def deformation(eps_y, eps_z, shear=0.0):
    """An F in the reported gauge for a stretch along x by 1 %: upper triangular."""
    return np.array([[1.01, shear, 0.002], [0.0, 1.0 + eps_y, 0.001], [0.0, 0.0, 1.0 + eps_z]])


@pytest.mark.parametrize("name", ["auxetic_l1", "auxetic_l2"])
def test_auxetic_residuals_vanish_at_the_target_and_have_exact_F_derivatives(name):
    objective = build_objective({"type": name, "target_poisson_ratio": -0.8})
    F = deformation(0.008, 0.008)[None]
    if name == "auxetic_l1":
        assert objective.residuals(np.ones(1), F).value == pytest.approx(0.0, abs=1e-20)
    # L ~ (nu - nu*)^2: nu_xy = -0.3 is 0.5 away from -0.8
    F = deformation(0.003, 0.003)[None]
    value = objective.residuals(np.ones(1), F).value
    expected = 0.25 if name == "auxetic_l1" else 2 * 0.25
    assert value == pytest.approx(expected, rel=2e-2)
    res = objective.residuals(np.ones(1), F)
    assert np.all(res.dr_dU == 0)
    h = 1e-7
    for a in range(3):
        for b in range(3):
            dF = np.zeros((1, 3, 3))
            dF[0, a, b] = h
            fd = (objective.residuals(np.ones(1), F + dF).r - objective.residuals(np.ones(1), F - dF).r) / (2 * h)
            np.testing.assert_allclose(res.dr_dF[:, 0, a, b], fd, rtol=1e-6, atol=1e-8)


def test_l1_reads_y_F_y_and_l2_the_gauge_free_stretches():
    l1 = build_objective({"type": "auxetic_l1"})
    l2 = build_objective({"type": "auxetic_l2"})
    F = deformation(0.01, 0.01, shear=0.05)[None]
    assert l1.residuals(np.ones(1), F).value == pytest.approx(0.0, abs=1e-20)  # y^T F y = 1.01
    assert l2.residuals(np.ones(1), F).value > 0.01  # |F y| > 1.01 because of the shear
    rotation = euler_matrix([0.3, -0.2, 0.5])
    assert l2.residuals(np.ones(1), rotation @ F).value == pytest.approx(l2.residuals(np.ones(1), F).value)


def test_profile_directions_and_targets():
    d = hemisphere_directions(40)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(d[:, 2] > 0)
    # quasi-uniform: every direction of the sphere is within 25 degrees of +-d
    probe = sv.mechanics.sphere_directions(500)
    closest = np.max(np.abs(probe @ d.T), axis=1)
    assert np.degrees(np.arccos(closest.min())) < 25
    np.testing.assert_allclose(profile_target("isotropic", d), 1.0)
    np.testing.assert_allclose(profile_target("axial", [[0, 0, 1], [1, 0, 0]], 1.0, [0, 0, 1]), [2.0, 1.0])
    np.testing.assert_allclose(profile_target("cubic", [[1, 0, 0], np.ones(3) / np.sqrt(3)], 2.0), [3.0, 5 / 3])
    with pytest.raises(ValueError, match="not positive"):
        profile_target("axial", d, -2.0)


def test_stress_strain_objective_points_and_weights():
    objective = build_objective({"type": "stress_strain", "target": "plateau", "strains": 4, "max_strain": 0.2,
                                 "plateau_strain": 0.1})
    (curve,) = objective.curves
    np.testing.assert_allclose(curve.strains, [0.05, 0.1, 0.15, 0.2])
    np.testing.assert_allclose(curve.direction, [1, 0, 0])
    eps = np.array(curve.strains)
    plateau = np.minimum(eps, 0.1) ** 2
    assert objective.residuals(5.0 * plateau, None).value == pytest.approx(0.0, abs=1e-28)
    # Eq. 16's weights: the same absolute error costs 16x more at half the strain
    bump_small, bump_large = np.zeros(4), np.zeros(4)
    bump_small[0], bump_large[1] = 1e-4, 1e-4
    small = objective.residuals(plateau + bump_small, None).value
    large = objective.residuals(plateau + bump_large, None).value
    assert small / large == pytest.approx(16.0, rel=0.05)


def test_a_registered_objective_is_built_from_a_config():
    @register_objective("test_energy_level")
    def energy_level(section):
        level = section.pop("level", 1.0)
        curve = sv.design.Curve(np.array([0.0, 0.0, 1.0]), (0.01,))
        return Objective("test_energy_level", (curve,),
                         residuals=lambda U, F: Residuals(U - level, np.eye(1)),
                         report=lambda U, F: {"energy": float(U[0])})

    try:
        objective = build_objective({"type": "test_energy_level", "level": 2.0})
        assert objective.residuals(np.array([5.0]), None).value == pytest.approx(9.0)
        with pytest.raises(ValueError, match="objective.colour"):
            build_objective({"type": "test_energy_level", "colour": "red"})
    finally:
        del OBJECTIVES["test_energy_level"]


def test_the_unit_box_map():
    base = (sv.Metric.tetrahedron(), sv.Metric.icosahedron())
    start = initial_design(base, 0.01, seed=2)
    space = DesignSpace(base, 0.01, start, {"sites": True, "euler": False, "radii": True})
    assert space.n_free == 6 + 4 + 12
    z = space.to_unit(start)
    np.testing.assert_allclose(z[:6], 0.5)  # sites are centred in their bounds
    np.testing.assert_allclose(space.from_unit(z).vector, start.vector, atol=1e-15)
    moved = space.from_unit(np.ones(space.n_free))
    np.testing.assert_allclose(moved.sites, start.sites + 0.005)
    np.testing.assert_array_equal(moved.euler, start.euler)  # not free
    np.testing.assert_allclose(moved.radii[1], 2.0)
    # a site pushed out of the cell is wrapped back: the same periodic structure
    cell = space.cell(moved)
    assert np.all((cell.sites >= -0.005) & (cell.sites < 0.005))
    np.testing.assert_allclose(np.mod(cell.sites - moved.sites + 0.005, 0.01), 0.005, atol=1e-15)
    # the metrics are the rotated base shapes with the design radii
    np.testing.assert_allclose(cell.metrics[0].vertices,
                               (base[0].directions * moved.radii[0][:, None]) @ euler_matrix(start.euler[0]).T)
    with pytest.raises(ValueError, match="z must be"):
        space.from_unit(np.ones(3))


def test_random_initial_designs_are_seeded_and_uniform_rotations():
    base = (sv.Metric.icosahedron(),) * 3
    a, b = initial_design(base, 0.01, seed=7), initial_design(base, 0.01, seed=7)
    np.testing.assert_array_equal(a.vector, b.vector)
    assert not np.array_equal(a.vector, initial_design(base, 0.01, seed=8).vector)
    # Haar rotations: the rotated z axis is uniform on the sphere, so its mean z is ~0 and mean z^2 ~1/3
    from starvoronoi.design.parameters import random_rotations

    euler = random_rotations(4000, np.random.default_rng(0))
    z_axis = np.array([euler_matrix(e)[:, 2] for e in euler])
    assert abs(z_axis[:, 2].mean()) < 0.03
    assert (z_axis[:, 2] ** 2).mean() == pytest.approx(1 / 3, abs=0.02)
