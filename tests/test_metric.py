"""Metric: validation, library shapes, distance, rotation and radii."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import naive
from conftest import LIBRARY_SHAPES
from starvoronoi import Metric
from starvoronoi.geometry.metric import euler_matrix, euler_matrix_derivative
from starvoronoi.geometry.shapes import voxel_surface

angles = arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi))


def random_directions(rng, n):
    x = rng.normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


# ---------------------------------------------------------------- library shapes


def test_library_shape_counts_and_unit_vertices(library_shape):
    metric = getattr(Metric, library_shape)()
    n_vertices, n_faces = LIBRARY_SHAPES[library_shape]
    assert metric.vertices.shape == (n_vertices, 3)
    assert metric.faces.shape == (n_faces, 3)
    assert metric.vertices.dtype == np.float64 and metric.faces.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(metric.vertices, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(metric.r_max, 1.0, rtol=1e-14)
    # Revalidating the arrays must succeed (the constructor is the validator).
    Metric(metric.vertices, metric.faces)


def test_library_shape_topology(library_shape):
    metric = getattr(Metric, library_shape)()
    n_vertices, n_faces = LIBRARY_SHAPES[library_shape]
    assert len(metric.edges) == 3 * n_faces // 2
    assert n_vertices - len(metric.edges) + n_faces == 2  # a sphere
    for k in range(3):
        expected = np.sort(np.stack([metric.faces[:, k], metric.faces[:, (k + 1) % 3]], axis=1), axis=1)
        np.testing.assert_array_equal(metric.edges[metric.face_edges[:, k]], expected)


def test_face_inverse_gives_cone_coordinates(library_shape):
    metric = getattr(Metric, library_shape)()
    for f, face in enumerate(metric.faces):
        w = metric.face_inverse[f] @ metric.vertices[face].T
        np.testing.assert_allclose(w, np.eye(3), atol=1e-12)


def test_arrays_are_read_only():
    metric = Metric.octahedron()
    with pytest.raises(ValueError):
        metric.vertices[0, 0] = 2.0
    with pytest.raises(ValueError):
        metric.face_inverse[0, 0, 0] = 2.0


def test_subdivided_octahedron_contains_octahedron_vertices_and_edge_midpoints():
    metric = Metric.subdivided_octahedron()
    octa = Metric.octahedron()
    midpoints = octa.vertices[octa.edges].sum(axis=1)
    expected = np.vstack([octa.vertices, midpoints / np.linalg.norm(midpoints, axis=1, keepdims=True)])
    distances = np.linalg.norm(metric.vertices[:, None] - expected[None], axis=2)
    np.testing.assert_allclose(distances.min(axis=1), 0.0, atol=1e-14)
    np.testing.assert_allclose(distances.min(axis=0), 0.0, atol=1e-14)


# ---------------------------------------------------------------- distance


def test_distance_is_one_on_vertices_and_surface(library_shape, rng):
    metric = getattr(Metric, library_shape)()
    np.testing.assert_allclose(metric.distance(metric.vertices), 1.0, rtol=1e-13)
    points, _ = naive.sample_triangles(metric.vertices, metric.faces, 20, rng)
    np.testing.assert_allclose(metric.distance(points), 1.0, rtol=1e-13)


def test_distance_matches_ray_casting_oracle(library_shape, rng):
    metric = getattr(Metric, library_shape)()
    points = rng.normal(size=(200, 3)) * rng.uniform(0.1, 10.0, size=(200, 1))
    expected = naive.star_distance_by_ray(points, np.zeros(3), metric.vertices, metric.faces)
    np.testing.assert_allclose(metric.distance(points), expected, rtol=1e-10)


def test_distance_at_origin_is_zero():
    assert Metric.icosahedron().distance(np.zeros((1, 3)))[0] == 0.0


def test_distance_bounds_from_r_min_and_r_max(library_shape, rng):
    metric = getattr(Metric, library_shape)()
    points = rng.normal(size=(500, 3))
    norms = np.linalg.norm(points, axis=1)
    d = metric.distance(points)
    assert np.all(norms / metric.r_max <= d * (1 + 1e-12))
    assert np.all(d <= norms / metric.r_min * (1 + 1e-12))
    # r_min is attained: no sampled surface point is nearer, some are close.
    surface, _ = naive.sample_triangles(metric.vertices, metric.faces, 200, rng)
    surface_norms = np.linalg.norm(surface, axis=1)
    assert surface_norms.min() >= metric.r_min * (1 - 1e-12)
    assert surface_norms.min() <= metric.r_min * 1.05


@given(direction=arrays(np.float64, 3, elements=st.floats(-1, 1)), scale=st.floats(1e-3, 1e3))
def test_distance_is_positively_homogeneous(direction, scale):
    metric = Metric.subdivided_octahedron().with_radii(np.linspace(0.6, 1.4, 18))
    d = metric.distance(np.stack([direction, scale * direction]))
    np.testing.assert_allclose(d[1], scale * d[0], rtol=1e-12, atol=1e-300)


def test_octahedron_distance_is_l1_norm(rng):
    points = rng.normal(size=(300, 3))
    np.testing.assert_allclose(Metric.octahedron().distance(points), np.abs(points).sum(axis=1), rtol=1e-13)


def test_cube_distance_is_scaled_linf_norm(rng):
    points = rng.normal(size=(300, 3))
    np.testing.assert_allclose(
        Metric.cube().distance(points), np.sqrt(3) * np.abs(points).max(axis=1), rtol=1e-13
    )


def test_distance_exact_on_cone_boundaries():
    """Points on cone edges and vertex rays: every adjacent cone gives the same value."""
    metric = Metric.icosahedron()
    a, b = metric.vertices[metric.edges[:, 0]], metric.vertices[metric.edges[:, 1]]
    on_edges = 0.3 * a + 0.7 * b
    expected = naive.star_distance_by_ray(on_edges, np.zeros(3), metric.vertices, metric.faces)
    np.testing.assert_allclose(metric.distance(on_edges), expected, rtol=1e-13)
    np.testing.assert_allclose(metric.distance(2.5 * metric.vertices), 2.5, rtol=1e-13)


def test_distance_handles_many_points_in_chunks(rng):
    metric = Metric.subdivided_octahedron()
    points = rng.normal(size=(70_000, 3))
    d = metric.distance(points)
    sample = rng.choice(len(points), 50, replace=False)
    expected = naive.star_distance_by_ray(points[sample], np.zeros(3), metric.vertices, metric.faces)
    np.testing.assert_allclose(d[sample], expected, rtol=1e-12)


def test_distance_rejects_bad_shape():
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        Metric.cube().distance(np.zeros(3))


# ---------------------------------------------------------------- rotation


@given(euler=angles)
def test_euler_matrix_is_a_rotation(euler):
    rotation = euler_matrix(euler)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0, rtol=1e-14)


def test_euler_matrix_convention():
    """R = Rz(gamma) Ry(beta) Rx(alpha): x about x first, then y, then z."""
    quarter = np.pi / 2
    np.testing.assert_allclose(euler_matrix([quarter, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(euler_matrix([0, quarter, 0]) @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(euler_matrix([0, 0, quarter]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # y then z applied to e_z: e_z -> e_x -> e_y.
    np.testing.assert_allclose(euler_matrix([0, quarter, quarter]) @ [0, 0, 1], [0, 1, 0], atol=1e-15)


@given(euler=angles)
def test_euler_matrix_derivative_matches_finite_differences(euler):
    step = 1e-6
    derivative = euler_matrix_derivative(euler)
    for k in range(3):
        offset = np.zeros(3)
        offset[k] = step
        central = (euler_matrix(euler + offset) - euler_matrix(euler - offset)) / (2 * step)
        np.testing.assert_allclose(derivative[k], central, atol=1e-9)


@given(euler=angles)
def test_rotated_metric_rotates_distance(euler):
    metric = Metric.icosahedron().with_radii(np.linspace(0.5, 1.5, 12))
    rotated = metric.rotated(euler)
    rotation = euler_matrix(euler)
    np.testing.assert_allclose(rotated.vertices, metric.vertices @ rotation.T, atol=1e-15)
    points = np.random.default_rng(1).normal(size=(100, 3))
    np.testing.assert_allclose(rotated.distance(points @ rotation.T), metric.distance(points), rtol=1e-12)


def test_euler_must_be_three_finite_angles():
    with pytest.raises(ValueError, match="3 finite angles"):
        Metric.cube().rotated([0.1, 0.2])
    with pytest.raises(ValueError, match="3 finite angles"):
        euler_matrix([0.0, np.nan, 0.0])


# ---------------------------------------------------------------- radii


def test_with_radii_moves_vertices_along_their_rays():
    metric = Metric.octahedron()
    radii = np.array([0.5, 1.0, 1.5, 2.0, 0.7, 1.2])
    moved = metric.with_radii(radii)
    np.testing.assert_allclose(moved.radii, radii, rtol=1e-15)
    np.testing.assert_allclose(moved.directions, metric.directions, atol=1e-15)
    np.testing.assert_array_equal(moved.faces, metric.faces)
    np.testing.assert_allclose(moved.distance(moved.vertices), 1.0, rtol=1e-13)
    np.testing.assert_allclose(moved.r_max, 2.0)


@given(radii=arrays(np.float64, 12, elements=st.floats(0.4, 1.6)))
def test_random_radii_icosahedron_is_valid_star_shaped(radii):
    metric = Metric.icosahedron().with_radii(radii)
    points = np.random.default_rng(2).normal(size=(60, 3))
    expected = naive.star_distance_by_ray(points, np.zeros(3), metric.vertices, metric.faces)
    np.testing.assert_allclose(metric.distance(points), expected, rtol=1e-10)
    surface, _ = naive.sample_triangles(metric.vertices, metric.faces, 3, np.random.default_rng(3))
    np.testing.assert_allclose(metric.distance(surface), 1.0, rtol=1e-12)


def test_with_radii_rejects_bad_radii():
    metric = Metric.tetrahedron()
    with pytest.raises(ValueError, match="shape"):
        metric.with_radii(np.ones(5))
    with pytest.raises(ValueError, match="positive"):
        metric.with_radii([1.0, 1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="positive"):
        metric.with_radii([1.0, -1.0, 1.0, 1.0])


# ---------------------------------------------------------------- invalid input


def octahedron_arrays():
    metric = Metric.octahedron()
    return metric.vertices.copy(), metric.faces.copy()


def test_rejects_nan():
    vertices, faces = octahedron_arrays()
    vertices[3, 1] = np.nan
    with pytest.raises(ValueError, match="vertex 3 has a NaN or infinite"):
        Metric(vertices, faces)


def test_rejects_wrong_shapes_and_dtypes():
    vertices, faces = octahedron_arrays()
    with pytest.raises(ValueError, match=r"vertices must be a \(V, 3\)"):
        Metric(vertices[:, :2], faces)
    with pytest.raises(ValueError, match=r"faces must be a \(F, 3\) array of integers"):
        Metric(vertices, faces.astype(float))
    with pytest.raises(ValueError, match=r"faces must be a \(F, 3\)"):
        Metric(vertices, faces.ravel())


def test_rejects_index_out_of_range():
    vertices, faces = octahedron_arrays()
    faces[2, 1] = 6
    with pytest.raises(ValueError, match="face 2 refers to vertex 6, out of range"):
        Metric(vertices, faces)
    faces[2, 1] = -1
    with pytest.raises(ValueError, match="out of range"):
        Metric(vertices, faces)


def test_rejects_degenerate_face():
    vertices, faces = octahedron_arrays()
    faces[0, 2] = faces[0, 1]
    with pytest.raises(ValueError, match="face 0 is degenerate"):
        Metric(vertices, faces)


def test_rejects_open_mesh():
    vertices, faces = octahedron_arrays()
    with pytest.raises(ValueError, match="not closed"):
        Metric(vertices, faces[1:])


def test_rejects_unused_vertex():
    vertices, faces = octahedron_arrays()
    with pytest.raises(ValueError, match="vertex 6 is not used"):
        Metric(np.vstack([vertices, [[0.1, 0.2, 0.3]]]), faces)


def test_rejects_one_flipped_face():
    vertices, faces = octahedron_arrays()
    faces[4] = faces[4, ::-1]
    with pytest.raises(ValueError, match="inconsistent orientation"):
        Metric(vertices, faces)


def test_rejects_inward_faces():
    vertices, faces = octahedron_arrays()
    with pytest.raises(ValueError, match="oriented inward"):
        Metric(vertices, faces[:, ::-1])


def test_rejects_origin_outside():
    vertices, faces = octahedron_arrays()
    with pytest.raises(ValueError, match="origin is not inside"):
        Metric(vertices + [2.0, 0.0, 0.0], faces)


def test_rejects_origin_on_a_face():
    vertices, faces = octahedron_arrays()
    # Put the centroid of one face at the origin.
    with pytest.raises(ValueError, match="origin is not strictly inside: it lies on face"):
        Metric(vertices - vertices[faces[0]].mean(axis=0), faces)


def u_prism_arrays(origin):
    """A U-shaped prism of unit voxels: (0..3) x (0..2) x (0..1) without voxel (1, 1, 0)."""
    occupied = np.ones((3, 2, 1), dtype=bool)
    occupied[1, 1, 0] = False
    return voxel_surface(occupied, origin=origin)


def test_rejects_non_star_shaped_mesh_around_origin():
    # Origin at the centre of the voxel (0, 0, 0): the far arm of the U hides
    # behind the gap, so rays from the origin cross the surface three times.
    vertices, faces = u_prism_arrays(origin=(-0.5, -0.5, -0.5))
    with pytest.raises(ValueError, match="not star-shaped.*origin on its outer side"):
        Metric(vertices, faces)


def test_rejects_face_in_a_plane_through_the_origin():
    # The cube [-1, 1]^3 with a bar [1, 3] x [-1, 0] x [-1, 1] attached: the bar's
    # top lies in the plane y = 0 through the origin, so rays along it graze it.
    occupied = np.ones((4, 2, 2), dtype=bool)
    occupied[2:, 1, :] = False
    vertices, faces = voxel_surface(occupied, origin=(-1.0, -1.0, -1.0))
    with pytest.raises(ValueError, match="not star-shaped.*origin in its plane"):
        Metric(vertices, faces)


def test_accepts_star_shaped_non_convex_voxel_mesh():
    """An L prism seen from the centre of its corner voxel is star-shaped: it must pass."""
    occupied = np.ones((2, 2, 1), dtype=bool)
    occupied[1, 1, 0] = False
    metric = Metric(*voxel_surface(occupied, origin=(-0.5, -0.5, -0.5)))
    points = np.random.default_rng(4).normal(size=(100, 3))
    expected = naive.star_distance_by_ray(points, np.zeros(3), metric.vertices, metric.faces)
    np.testing.assert_allclose(metric.distance(points), expected, rtol=1e-10)
    assert np.all(metric.distance(points) >= np.abs(points).max(axis=1) / 1.5 * (1 - 1e-12))


def two_tetrahedra_sharing(shared):
    """Two regular tetrahedra glued at ``shared`` = "vertex" or "edge", as one mesh."""
    tetra = Metric.tetrahedron()
    if shared == "vertex":
        # Point reflection through vertex 0 keeps it and flips orientation.
        mirror = 2 * tetra.vertices[0] - tetra.vertices
        vertices = np.vstack([tetra.vertices, mirror[1:]])
        remap = np.array([0, 4, 5, 6])
    else:
        # Reflection through the midpoint of edge (0, 1): swaps 0 and 1, keeps that edge.
        mirror = tetra.vertices[0] + tetra.vertices[1] - tetra.vertices
        vertices = np.vstack([tetra.vertices, mirror[2:]])
        remap = np.array([1, 0, 4, 5])
    return vertices, np.vstack([tetra.faces, remap[tetra.faces][:, ::-1]])


def test_rejects_non_manifold_vertex():
    vertices, faces = two_tetrahedra_sharing("vertex")
    with pytest.raises(ValueError, match="not manifold at vertex 0: its faces form 2 separate fans"):
        Metric(vertices, faces)


def test_rejects_non_manifold_edge():
    vertices, faces = two_tetrahedra_sharing("edge")
    with pytest.raises(ValueError, match=r"not manifold: edge \(0, 1\) is shared by 4 faces"):
        Metric(vertices, faces)


def test_accepts_coplanar_neighbouring_faces():
    """A cube whose squares are split into 2 triangles is a valid metric."""
    metric = Metric.cube()
    normals = np.cross(
        metric.vertices[metric.faces[:, 1]] - metric.vertices[metric.faces[:, 0]],
        metric.vertices[metric.faces[:, 2]] - metric.vertices[metric.faces[:, 0]],
    )
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    assert len(np.unique(np.round(normals, 9), axis=0)) == 6
