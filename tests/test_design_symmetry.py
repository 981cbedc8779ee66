"""Symmetric design spaces (``cell.symmetry``): the images follow their generators exactly, the structure has the
symmetry (brute-force distance field), and so does the shell (nu_xy = nu_xz), and the total gradient through the
images matches finite differences."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.design import DesignProblem, DesignSpace, initial_design, validate_config
from starvoronoi.design.settings import build
from starvoronoi.design.objectives import build_objective
from starvoronoi.design.parameters import SYMMETRIES, SymmetryMap, symmetric_bases, with_images
from starvoronoi.geometry.metric import euler_matrix, euler_matrix_derivative
from starvoronoi.mechanics import NewtonOptions
from test_design_gradients import check_gradient

A = 0.1


def config(symmetry, sites=4, seed=3, **cell):
    return {"cell": {"sites": sites, "metric": "tetrahedron", "seed": seed, "size": A, "symmetry": symmetry,
                     **cell},
            "mesh": {"merge_tolerance": 1e-4},
            "objective": {"type": "auxetic_l2", "target_poisson_ratio": -1.0}}


def moved_design(space, seed):
    """A design of the space away from its start (every free variable moved)."""
    z = space.to_unit(space.initial)
    return space.from_unit(np.clip(z + np.random.default_rng(seed).uniform(-0.1, 0.1, len(z)), 0, 1))


def periodic_match(points, images):
    """Largest distance from each image to the nearest point, periodically in the cell."""
    tree = cKDTree(np.mod(points + 0.5 * A, A), boxsize=A)
    return tree.query(np.mod(images + 0.5 * A, A))[0].max()


def nearest_distance(cell, points):
    """Brute force: the distance to the nearest site (all 27 neighbouring copies of every site, from the points
    wrapped into the cell)."""
    points = np.mod(points + 0.5 * A, A) - 0.5 * A
    shifts = np.array(np.meshgrid(*[[-1, 0, 1]] * 3)).reshape(3, -1).T * A
    return np.min([m.distance(points - s - t) for s, m in zip(cell.sites, cell.metrics) for t in shifts], axis=0)


@pytest.mark.parametrize("name", ["mirror_yz", "quarter_turns_x"])
@pytest.mark.parametrize("seed", [0, 3])
def test_the_cell_has_the_symmetry(name, seed):
    space = build(validate_config(config(name, seed=seed)))["space"]
    assert space.n_free == (20 if name == "mirror_yz" else 10)  # the generators' sites, angles and radii
    for design in (space.initial, moved_design(space, seed)):
        cell = space.cell(design)
        points = np.random.default_rng(seed + 100).uniform(-0.5 * A, 0.5 * A, (3000, 3))
        for g in space.symmetry:
            assert periodic_match(cell.sites, g.apply(cell.sites)) < 1e-15
            # the distance field, and so the diagram, is invariant
            np.testing.assert_allclose(nearest_distance(cell, g.apply(points)), nearest_distance(cell, points),
                                       rtol=0, atol=1e-15)
            d = cell.periodic_diagram
            inside = d.vertices[np.all(np.abs(d.vertices) < 0.5 * A - 1e-9, axis=1)]
            assert periodic_match(inside, g.apply(inside)) < 1e-12


@pytest.mark.parametrize("name", ["mirror_yz", "quarter_turns_x"])
def test_the_shell_and_its_strains_have_the_symmetry(name):
    """The maps take the cell's planes onto each other, so the shell itself (not only the structure) is
    symmetric, and the stretch along x gives eps_y = eps_z to rounding."""
    b = build(validate_config({**config(name), "newton": {"tolerance": 1e-12}}))  # equilibria to rounding
    space = b["space"]
    problem = DesignProblem(space, b["objective"], b["material"], b["mesh"], b["newton"])
    for design in (space.initial, moved_design(space, 1)):
        m = problem.measure(design, gradients=False)
        for g in space.symmetry:
            assert periodic_match(m.shell.rest_vertices, g.apply(m.shell.rest_vertices)) < 1e-12
        stretch = np.linalg.norm(m.F[0], axis=0) - 1
        assert abs(stretch[1]) > 1e-4  # a transverse strain that measures something
        assert stretch[1] == pytest.approx(stretch[2], rel=1e-8)


def test_images_follow_their_generators():
    space = build(validate_config(config("mirror_yz")))["space"]
    design = moved_design(space, 2)
    metrics = space.metrics(design)
    for k, g in enumerate(space.symmetry, start=1):
        for i in range(2):
            j = 2 * k + i
            np.testing.assert_array_equal(metrics[j].vertices, metrics[i].vertices @ g.matrix.T)  # exactly
            # and the image's Euler angles and radii give the same metric (what the Jacobian differentiates)
            rotated = space.base_metrics[j].with_radii(design.radii[j]).rotated(design.euler[j])
            np.testing.assert_allclose(rotated.vertices, metrics[j].vertices, rtol=0, atol=1e-15)
            np.testing.assert_array_equal(design.radii[j], design.radii[i])


@pytest.mark.parametrize("name", ["mirror_yz", "quarter_turns_x"])
def test_image_chain_matches_finite_differences(name):
    """``DesignSpace.image_chain``: derivative of the full vector of ``with_images`` w.r.t. the generators'
    entries, with the images' Euler angles compared through their rotation matrices (the angles themselves may
    jump by 2 pi between branches)."""
    space = build(validate_config(config(name)))["space"]
    design = moved_design(space, 4)
    chain = space.image_chain(design)
    p = design.vector
    n = space.n_sites
    generator = space.mask
    rng = np.random.default_rng(0)
    for _ in range(3):
        direction = np.where(generator, rng.normal(size=len(p)), 0.0)
        h = 1e-6

        def moved(sign):
            return with_images(space.design_of(p + sign * h * direction), space.symmetry)

        plus, minus = moved(1), moved(-1)
        predicted = space.design_of(chain @ direction)
        np.testing.assert_allclose((plus.sites - minus.sites) / (2 * h), predicted.sites, atol=1e-8)
        for i in range(n):
            fd = (euler_matrix(plus.euler[i]) - euler_matrix(minus.euler[i])) / (2 * h)
            dr = np.einsum("kab,k->ab", euler_matrix_derivative(design.euler[i]), predicted.euler[i])
            np.testing.assert_allclose(dr, fd, atol=1e-7)
            np.testing.assert_allclose((plus.radii[i] - minus.radii[i]) / (2 * h), predicted.radii[i], atol=1e-8)
    # the image entries of the input are ignored
    assert not np.any(chain[:, ~generator])


def symmetric_problem(name, sites):
    base = symmetric_bases([sv.Metric.octahedron()] * (sites // (len(SYMMETRIES[name]) + 1)), SYMMETRIES[name])
    space = DesignSpace(base, A, initial_design(base, A, seed=3, symmetry=SYMMETRIES[name]),
                        {"sites": True, "euler": True, "radii": True}, symmetry=SYMMETRIES[name])
    return DesignProblem(space, build_objective({"type": "auxetic_l2", "target_poisson_ratio": -0.5}),
                         options=NewtonOptions(tolerance=1e-12))


@pytest.mark.parametrize("name, sites", [("mirror_yz", 2), ("quarter_turns_x", 4)])
def test_total_gradient_through_the_images(name, sites):
    problem = symmetric_problem(name, sites)
    check_gradient(problem, np.random.default_rng(0).normal(size=problem.space.n_free))


@pytest.mark.parametrize("change, message", [
    ({"symmetry": "mirror"}, r"cell.symmetry must be one of \['mirror_yz', 'none', 'quarter_turns_x'\]"),
    ({"sites": 3}, r"cell.symmetry 'mirror_yz' has 2 elements: cell.sites \(3\) must be a multiple of it"),
    ({"metric": ["tetrahedron"] * 4}, r"cell.metric lists 4 metrics for 2 generator sites"),
    ({"sites": [[0.01, 0.02, 0.03], [0.0, 0.01, 0.02], [0.01, 0.03, 0.02], [0.0, 0.02, 0.015]]},
     r"not symmetric: every image site must be its generator's image"),
])
def test_bad_symmetric_configurations(change, message):
    bad = config("mirror_yz")
    bad["cell"].update(change)
    with pytest.raises(ValueError, match=message):
        validate_config(bad)


def test_given_symmetric_sites_are_kept():
    sites = [[0.01, 0.02, 0.03], [0.0, 0.01, 0.02], [0.01, 0.03, 0.02], [0.0, 0.02, 0.01]]
    space = build(validate_config(config("mirror_yz", sites=sites)))["space"]
    np.testing.assert_array_equal(space.initial.sites, sites)


def test_a_design_space_refuses_what_is_not_symmetric():
    base = symmetric_bases([sv.Metric.tetrahedron()] * 2, SYMMETRIES["mirror_yz"])
    symmetric = initial_design(base, A, seed=1, symmetry=SYMMETRIES["mirror_yz"])
    free = {"sites": True, "euler": True, "radii": True}
    with pytest.raises(ValueError, match="initial design is not symmetric"):
        DesignSpace(base, A, initial_design(base, A, seed=1), free, symmetry=SYMMETRIES["mirror_yz"])
    with pytest.raises(ValueError, match="base_metrics are not symmetric"):
        DesignSpace((sv.Metric.tetrahedron(),) * 4, A, symmetric, free, symmetry=SYMMETRIES["mirror_yz"])
    with pytest.raises(ValueError, match="signed permutation"):
        SymmetryMap(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]]))
    with pytest.raises(ValueError, match="do not split into orbits"):
        initial_design(base[:3], A, symmetry=SYMMETRIES["mirror_yz"])
