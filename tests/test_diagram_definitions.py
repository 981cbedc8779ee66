"""The diagram's own records: vertex definitions (planes), export with per-cell labels."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.io import read_mesh

import naive


@pytest.fixture(scope="module")
def diagram():
    rng = np.random.default_rng(5)
    sites = rng.uniform(0.05, 0.95, (12, 3))
    metrics = [sv.Metric.icosahedron().with_radii(rng.uniform(0.5, 1.5, 12)).rotated(rng.uniform(0, 6, 3))
               for _ in sites]
    return sv.voronoi(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1])), sites, metrics


def test_every_vertex_lies_on_its_three_independent_planes(diagram):
    d, _, _ = diagram
    assert np.all(d.vertex_planes >= 0)
    n, b = d.planes.coefficients(d.vertex_planes.ravel())
    n = n.reshape(-1, 3, 3)
    b = b.reshape(-1, 3)
    length = np.linalg.norm(n, axis=2)
    residual = np.abs(np.einsum("vkj,vj->vk", n, d.vertices) + b) / length
    assert residual.max() < 1e-12
    unit = n / length[..., None]
    assert np.abs(np.linalg.det(unit)).min() > 1e-6


def test_vertices_recomputed_from_their_planes(diagram):
    # the planes are closed-form functions of the inputs: solving them reproduces the vertex
    d, _, _ = diagram
    n, b = d.planes.coefficients(d.vertex_planes.ravel())
    x = np.linalg.solve(n.reshape(-1, 3, 3), -b.reshape(-1, 3, 1))[..., 0]
    assert np.abs(x - d.vertices).max() < 1e-9


def test_vertex_types_match_their_planes(diagram):
    # a vertex's boundary planes: 3B has three, 2B* two, 1B* one, the rest none
    d, _, _ = diagram
    kinds = d.planes.ids.kind(d.vertex_planes)
    n_boundary = (kinds == 0).sum(axis=1)
    expected = {"3B": 3, "2B1M": 2, "2B1V": 2, "1B1M1V": 1, "1B2V": 1, "2M1V": 0, "MM1V": 0, "1M2V": 0, "3V": 0}
    for code, name in enumerate(sv.VERTEX_TYPES):
        mine = d.vertex_types == code
        assert np.all(n_boundary[mine] == expected[name]), name


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_save_round_trip(diagram, tmp_path, suffix):
    d, sites, metrics = diagram
    path = tmp_path / f"cells{suffix}"
    d.save(path)
    if suffix == ".stl":
        vertices, triangles = read_mesh(path)
        labels = None
    else:
        vertices, triangles, labels = read_mesh(path, return_labels=True)
    surfaces = [d.cell_surface(i) for i in range(len(sites))]
    assert len(triangles) == sum(len(s) for s in surfaces)
    if labels is not None:
        for i, surface in enumerate(surfaces):
            mine = triangles[labels == i]
            assert len(mine) == len(surface)
            assert naive.is_closed_oriented(mine) or not naive.closed_oriented_problems(mine, allow_pinch=True)
            volume = naive.signed_volume(vertices, mine)
            assert volume == pytest.approx(naive.signed_volume(d.vertices, surface), rel=1e-9)
