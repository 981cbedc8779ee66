"""Nearly flat domain faces are made flat (geometry.coplanar): float32 mesh files give closed cells."""

import os
import sys
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import starvoronoi as sv
from starvoronoi.geometry.shapes import voxel_surface

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402


def subdivided_cube(n):
    """The unit cube, each face split into n x n quads of two triangles (outward)."""
    index, vertices, faces = {}, [], []

    def vertex(p):
        key = tuple(np.round(p * n).astype(int))
        if key not in index:
            index[key] = len(vertices)
            vertices.append(p)
        return index[key]

    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        for side in (0.0, 1.0):
            for i in range(n):
                for j in range(n):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis], p[u], p[w] = side, (i + di) / n, (j + dj) / n
                        quad.append(vertex(p))
                    for tri in ((quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])):
                        corners = np.array([vertices[k] for k in tri])
                        normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
                        faces.append(tri if normal[axis] * (2 * side - 1) > 0 else tri[::-1])
    return np.array(vertices), np.array(faces)


def as_float32_part(vertices, seed, size=0.05, offset=(0.3, -0.2, 0.1)):
    """The mesh rotated, scaled to a part ``size`` across, moved, and stored in float32 like an STL file."""
    rotation = Rotation.random(random_state=seed).as_matrix()
    return ((vertices - 0.5) @ rotation.T * size + offset).astype(np.float32).astype(float), rotation


def largest_plane_residual(domain):
    """How far (x the domain's size) any triangle's vertices lie from its plane."""
    corners = domain.vertices[domain.faces]
    normals, offsets = domain.plane_normals[domain.face_plane], domain.plane_offsets[domain.face_plane]
    residual = np.abs(np.einsum("fd,fkd->fk", normals, corners) + offsets[:, None])
    return residual.max() / np.linalg.norm(domain.bounds[1] - domain.bounds[0])


@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_float32_rotated_cube_has_six_exact_planes_and_a_valid_diagram(n, seed):
    vertices, faces = subdivided_cube(n)
    stored, rotation = as_float32_part(vertices, seed)
    assert len(sv.Domain(stored, faces, coplanar_tolerance=0).plane_offsets) > 6  # split by the rounding
    domain = sv.Domain(stored, faces)
    assert len(domain.plane_offsets) == 6 and domain.flattened > 0
    assert largest_plane_residual(domain) < 1e-14
    size = np.linalg.norm(domain.bounds[1] - domain.bounds[0])
    assert np.abs(domain.vertices - stored).max() <= 1e-6 * size
    rng = np.random.default_rng(seed)
    sites = (rng.uniform(0.1, 0.9, (25, 3)) - 0.5) @ rotation.T * 0.05 + [0.3, -0.2, 0.1]
    metrics = [sv.Metric.icosahedron().with_radii(np.full(12, 0.01)).rotated(rng.uniform(0, 6, 3)) for _ in sites]
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        d = sv.voronoi(sites, metrics, domain)
    naive.check_diagram(d, sites, metrics, domain)


def test_noise_below_the_tolerance_on_disjoint_faces_of_one_plane_is_flattened():
    # a staircase: several disjoint faces lie on one plane, and after the noise they must share it again
    occupied = np.zeros((3, 3, 3), dtype=bool)
    for i in range(3):
        occupied[i, :3 - i, :i + 1] = True
    occupied[0, 0, :] = True
    vertices, faces = voxel_surface(occupied)
    exact = sv.Domain(vertices, faces)
    noisy = vertices + 2e-7 * np.random.default_rng(3).uniform(-1, 1, vertices.shape)
    domain = sv.Domain(noisy, faces)
    assert len(domain.plane_offsets) == len(exact.plane_offsets)
    assert largest_plane_residual(domain) < 1e-14
    np.testing.assert_allclose(domain.vertices, vertices, atol=1e-6)
    assert domain.volume == pytest.approx(exact.volume, rel=1e-5)
    sites = [[0.8, 2.1, 0.6], [1.45, 1.62, 1.38], [2.4, 0.55, 2.3], [0.6, 0.45, 2.7], [0.5, 0.5, 0.5]]
    metric = sv.Metric.octahedron().rotated([0.1, 0.2, 0.3])
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        d = sv.voronoi(sites, metric, domain)
    naive.check_diagram(d, sites, metric, domain)


def test_exact_and_curved_meshes_keep_their_vertices():
    vertices, faces = subdivided_cube(3)
    for v, f in ((vertices * 7.0 + 1e4, faces), voxel_surface(np.ones((2, 3, 2), dtype=bool))):
        domain = sv.Domain(v, f)
        assert domain.flattened == 0 and np.array_equal(domain.vertices, v)
    # a sphere: no two neighbouring triangles are within the tolerance of one plane
    sphere = sv.Metric.icosahedron()
    hull_vertices = []
    for tri in sphere.faces:  # one subdivision, projected back onto the sphere
        a, b, c = sphere.vertices[tri]
        hull_vertices += [a, b, c, (a + b) / 2, (b + c) / 2, (c + a) / 2]
    points = np.unique(np.round(np.array(hull_vertices), 12), axis=0)
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    v, f = naive.convex_hull_mesh(points)
    domain = sv.Domain(v, f)
    assert domain.flattened == 0 and np.array_equal(domain.vertices, v)
    assert len(domain.plane_offsets) == len(f)


def test_a_curved_mesh_with_tiny_triangles_moves_by_at_most_the_tolerance():
    # random points on a sphere: clusters of tiny triangles are flat within the tolerance, their neighbours
    # are not; where two flat patches meet at a small angle their planes would cross far away
    rng = np.random.default_rng(0)
    points = rng.standard_normal((5000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    v, f = naive.convex_hull_mesh(points)
    domain = sv.Domain(v, f)
    size = np.linalg.norm(domain.bounds[1] - domain.bounds[0])
    assert domain.flattened > 0
    assert np.linalg.norm(domain.vertices - v, axis=1).max() <= 2e-6 * size
    assert domain.volume == pytest.approx(sv.Domain(v, f, coplanar_tolerance=0).volume, rel=1e-6)


def test_coplanar_tolerance_is_checked():
    vertices, faces = subdivided_cube(1)
    for bad in (-1e-9, 0.01, "1e-6", True):
        with pytest.raises(ValueError, match="coplanar_tolerance must be a number from 0 to 1e-3"):
            sv.Domain(vertices, faces, coplanar_tolerance=bad)


def test_points_near_the_mirror_planes_of_the_origin_go_onto_them():
    from starvoronoi.geometry.coplanar import snap_to_mirror_planes
    tol = 1e-7
    points = np.array([[0.3, -0.3 + 3e-8, 0.5],           # near y = -x: magnitudes equal, signs kept
                       [4e-8, 0.2, 0.7],                  # near x = 0
                       [0.4, 0.4 + 5e-8, 0.4 - 5e-8],     # near the body diagonal: all three equal
                       [0.1, 0.2, 0.3],                   # far from every mirror plane: kept bit for bit
                       [-0.5, 0.5 + 2e-7, 0.6]])          # beyond the tolerance: kept
    snapped = snap_to_mirror_planes(points, tol)
    assert snapped[0, 0] == -snapped[0, 1] and snapped[0, 2] == 0.5
    assert snapped[1, 0] == 0.0 and np.array_equal(snapped[1, 1:], points[1, 1:])
    assert snapped[2, 0] == snapped[2, 1] == snapped[2, 2]
    assert np.array_equal(snapped[3:], points[3:])
    assert np.abs(snapped - points).max() <= tol
