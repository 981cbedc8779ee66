"""Domain and Box: validation, volume, planes, convexity, containment, distance."""

import numpy as np
import pytest

import naive
from starvoronoi import Box, Domain, Metric
from starvoronoi.geometry.shapes import holed_box_domain, l_shape_domain, voxel_surface


def box_distance(points, lo, hi):
    """Analytic unsigned distance from points to the surface of the box [lo, hi]."""
    outside = np.linalg.norm(np.maximum(np.maximum(lo - points, points - hi), 0.0), axis=1)
    inside = np.minimum(points - lo, hi - points).min(axis=1)
    return np.where(outside > 0, outside, np.maximum(inside, 0.0))


def check_planes(domain):
    """Every triangle lies in its plane, normals are unit and point out of its triangle."""
    normals = domain.plane_normals[domain.face_plane]
    offsets = domain.plane_offsets[domain.face_plane]
    corners = domain.vertices[domain.faces]
    np.testing.assert_allclose(np.linalg.norm(domain.plane_normals, axis=1), 1.0, rtol=1e-14)
    size = np.linalg.norm(domain.bounds[1] - domain.bounds[0])
    heights = np.einsum("fj,fkj->fk", normals, corners) + offsets[:, None]
    np.testing.assert_allclose(heights, 0.0, atol=1e-12 * size)
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.all(np.einsum("ij,ij->i", face_normals, normals) > 0)
    # Distinct planes really are distinct.
    features = np.column_stack([domain.plane_normals, domain.plane_offsets / size])
    gaps = np.linalg.norm(features[:, None] - features[None], axis=2) + np.eye(len(features))
    assert gaps.min() > 1e-6


# ---------------------------------------------------------------- Box


def test_box_basic_attributes():
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 3.0, 2.5])
    box = Box(lo, hi)
    assert box.is_box and not Domain(box.vertices, box.faces).is_box
    assert box.faces.shape == (12, 3) and box.vertices.shape == (8, 3)
    np.testing.assert_allclose(box.volume, np.prod(hi - lo), rtol=1e-14)
    np.testing.assert_array_equal(box.bounds[0], lo)
    np.testing.assert_array_equal(box.bounds[1], hi)
    np.testing.assert_array_equal(box.lo, lo)
    np.testing.assert_array_equal(box.hi, hi)
    assert box.is_convex
    assert len(box.plane_normals) == 6 and len(box.plane_offsets) == 6
    assert np.all(np.bincount(box.face_plane) == 2)
    check_planes(box)
    expected_planes = {(tuple(sign * np.eye(3)[k]), -sign * (hi if sign > 0 else lo)[k])
                       for k in range(3) for sign in (-1, 1)}
    found = {(tuple(n), b) for n, b in zip(np.round(box.plane_normals, 12) + 0.0, box.plane_offsets)}
    assert found == expected_planes


def test_box_contains_and_distance(rng):
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.5])
    box = Box(lo, hi)
    points = rng.uniform(-0.5, 2.5, size=(2000, 3))
    inside = np.all((points > lo) & (points < hi), axis=1)
    np.testing.assert_array_equal(box.contains(points), inside)
    np.testing.assert_allclose(box.distance_to_boundary(points), box_distance(points, lo, hi), atol=1e-14)


def test_box_does_not_alias_caller_arrays():
    lo = np.zeros(3)
    box = Box(lo, np.ones(3))
    lo[0] = 5.0
    assert box.lo[0] == 0.0
    with pytest.raises(ValueError):
        box.lo[0] = 1.0


@pytest.mark.parametrize("lo, hi", [([0, 0, 0], [1, 0, 1]), ([0, 0, 0], [1, -1, 1]), ([2, 0, 0], [1, 1, 1])])
def test_box_rejects_lo_not_below_hi(lo, hi):
    with pytest.raises(ValueError, match="lo < hi"):
        Box(lo, hi)


def test_box_rejects_bad_corners():
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        Box([0, 0], [1, 1])
    with pytest.raises(ValueError, match="finite"):
        Box([0, 0, np.nan], [1, 1, 1])
    with pytest.raises(ValueError, match="lo and hi must be 3 numbers"):
        Box("a", [1, 1, 1])


# ---------------------------------------------------------------- non-convex domains


def in_l_shape(points, size):
    """Analytic inside test of the L prism [0, s]^3 minus x, y > s/2."""
    in_cube = np.all((points > 0) & (points < size), axis=1)
    in_notch = (points[:, 0] > size / 2) & (points[:, 1] > size / 2)
    return in_cube & ~in_notch


def test_l_shape_domain(rng):
    size = 2.0
    domain = l_shape_domain(size)
    np.testing.assert_allclose(domain.volume, 0.75 * size**3, rtol=1e-14)
    assert not domain.is_convex and not domain.is_box
    assert len(domain.plane_normals) == 8  # 6 of the cube, 2 of the notch
    check_planes(domain)
    points = rng.uniform(-0.2, size + 0.2, size=(3000, 3))
    # Stay off the boundary, where containment is unspecified.
    points = points[domain.distance_to_boundary(points) > 1e-9]
    np.testing.assert_array_equal(domain.contains(points), in_l_shape(points, size))
    np.testing.assert_allclose(
        domain.distance_to_boundary(points),
        naive.point_mesh_distance(points, domain.vertices, domain.faces)[0],
        rtol=1e-12,
        atol=1e-15,
    )


def test_holed_box_domain(rng):
    size = 3.0
    domain = holed_box_domain(size)
    np.testing.assert_allclose(domain.volume, 8 / 9 * size**3, rtol=1e-14)
    assert not domain.is_convex
    n_edges = 3 * len(domain.faces) // 2
    assert len(domain.vertices) - n_edges + len(domain.faces) == 0  # genus 1
    assert len(domain.plane_normals) == 10
    check_planes(domain)
    points = rng.uniform(0.0, size, size=(3000, 3))
    points = points[domain.distance_to_boundary(points) > 1e-9]
    in_hole = np.all((points[:, :2] > size / 3) & (points[:, :2] < 2 * size / 3), axis=1)
    np.testing.assert_array_equal(domain.contains(points), ~in_hole)


def test_finely_triangulated_box_has_six_planes():
    occupied = np.ones((4, 3, 5), dtype=bool)
    vertices, faces = voxel_surface(occupied, voxel_size=0.1, origin=(1.0, -2.0, 0.5))
    domain = Domain(vertices, faces)
    assert len(domain.plane_normals) == 6
    assert domain.is_convex
    np.testing.assert_allclose(domain.volume, 60 * 0.1**3, rtol=1e-12)
    check_planes(domain)


def test_convex_polyhedron_domain_is_convex(rng):
    metric = Metric.icosahedron()
    domain = Domain(3.0 * metric.vertices + [10.0, 0.0, 0.0], metric.faces)
    assert domain.is_convex
    assert len(domain.plane_normals) == 20
    check_planes(domain)
    points = 10.0 * rng.normal(size=(500, 3)) * 0.3 + [10.0, 0.0, 0.0]
    inside = metric.distance((points - [10.0, 0.0, 0.0]) / 3.0) < 1.0
    np.testing.assert_array_equal(domain.contains(points), inside)


def test_two_disjoint_boxes_are_a_valid_non_convex_domain():
    first, second = Box([0, 0, 0], [1, 1, 1]), Box([2, 0, 0], [3, 1, 1])
    domain = Domain(np.vstack([first.vertices, second.vertices]), np.vstack([first.faces, second.faces + 8]))
    np.testing.assert_allclose(domain.volume, 2.0)
    assert not domain.is_convex


def test_contains_and_distance_reject_bad_shapes():
    box = Box([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        box.contains([0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        box.distance_to_boundary(np.zeros((4, 2)))


# ---------------------------------------------------------------- invalid input


def l_shape_arrays():
    domain = l_shape_domain()
    return domain.vertices.copy(), domain.faces.copy()


def test_rejects_open_mesh():
    vertices, faces = l_shape_arrays()
    with pytest.raises(ValueError, match="domain mesh is not closed"):
        Domain(vertices, faces[:-1])


def test_rejects_inward_mesh():
    vertices, faces = l_shape_arrays()
    with pytest.raises(ValueError, match="domain faces are oriented inward"):
        Domain(vertices, faces[:, ::-1])


def test_rejects_inconsistent_orientation():
    vertices, faces = l_shape_arrays()
    faces[7] = faces[7, ::-1]
    with pytest.raises(ValueError, match="inconsistent orientation"):
        Domain(vertices, faces)


def test_rejects_non_manifold_vertex():
    # Two boxes touching at one corner.
    first, second = Box([0, 0, 0], [1, 1, 1]), Box([1, 1, 1], [2, 2, 2])
    vertices = np.vstack([first.vertices, second.vertices[1:]])
    # Corner 0 of the second box is corner 7 of the first.
    remap = np.r_[7, np.arange(8, 15)]
    faces = np.vstack([first.faces, remap[second.faces]])
    with pytest.raises(ValueError, match="domain mesh is not manifold at vertex 7"):
        Domain(vertices, faces)


def test_rejects_voxels_touching_along_an_edge():
    occupied = np.zeros((2, 2, 1), dtype=bool)
    occupied[0, 0, 0] = occupied[1, 1, 0] = True
    with pytest.raises(ValueError, match="not manifold: edge .* is shared by 4 faces"):
        Domain(*voxel_surface(occupied))


def test_rejects_nan():
    vertices, faces = l_shape_arrays()
    vertices[5, 2] = np.inf
    with pytest.raises(ValueError, match="domain vertex 5 has a NaN or infinite coordinate"):
        Domain(vertices, faces)


def test_rejects_index_out_of_range_and_bad_shapes():
    vertices, faces = l_shape_arrays()
    bad = faces.copy()
    bad[0, 0] = len(vertices)
    with pytest.raises(ValueError, match="out of range"):
        Domain(vertices, bad)
    with pytest.raises(ValueError, match=r"\(F, 3\) array of integers"):
        Domain(vertices, faces[:, :2])
    with pytest.raises(ValueError, match="has no faces"):
        Domain(vertices, np.zeros((0, 3), dtype=np.int64))


@pytest.mark.parametrize("offset", [0.5, 0.37])
def test_rejects_self_intersecting_mesh(offset):
    # Two overlapping boxes as one mesh: closed and manifold, but their faces cross.
    # With offset 0.5 every crossing point lies on a square's diagonal edge.
    first, second = Box([0, 0, 0], [1, 1, 1]), Box([offset] * 3, [offset + 1] * 3)
    vertices = np.vstack([first.vertices, second.vertices])
    faces = np.vstack([first.faces, second.faces + 8])
    with pytest.raises(ValueError, match="domain mesh self-intersects"):
        Domain(vertices, faces)
