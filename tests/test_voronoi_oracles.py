"""The construction ``sv.voronoi`` against the independent oracles of tests/naive.py.

One test per oracle (a)–(h) of the construction issue, each over the same few
fixed cases (generic random sites, non-convex metrics, mixed shapes, a
non-convex domain), then ``check_diagram`` (all oracles) on each case.
"""

import functools
import os
import sys

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.geometry.shapes import l_shape_domain

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402


def l_shape():
    return l_shape_domain(1.0)


def _rotated(m, rng):
    return m.rotated(rng.uniform(0.0, 2.0 * np.pi, 3))


def _case(name):
    rng = np.random.default_rng(sum(map(ord, name)))  # fixed per case
    box = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    if name == "icosahedra":  # one metric, generic sites
        sites = naive.random_sites(20, box, rng)
        metrics = sv.Metric.icosahedron()
        domain = box
    elif name == "rotated":  # per-site random rotations
        sites = naive.random_sites(15, box, rng)
        metrics = [_rotated(sv.Metric.icosahedron(), rng) for _ in sites]
        domain = box
    elif name == "nonconvex":  # per-site radii in [0.4, 1.6]: non-convex metrics
        sites = naive.random_sites(12, box, rng)
        ico = sv.Metric.icosahedron()
        metrics = [
            _rotated(ico.with_radii(rng.uniform(0.4, 1.6, len(ico.vertices))), rng) for _ in sites
        ]
        domain = box
    elif name == "mixed":  # every library shape, rotated, various sizes
        sites = naive.random_sites(15, box, rng)
        shapes = [
            sv.Metric.tetrahedron,
            sv.Metric.octahedron,
            sv.Metric.cube,
            sv.Metric.icosahedron,
            sv.Metric.subdivided_octahedron,
        ]
        metrics = []
        for k in range(len(sites)):
            m = shapes[k % len(shapes)]()
            m = m.with_radii(rng.uniform(0.7, 1.3) * np.ones(len(m.vertices)))
            metrics.append(_rotated(m, rng))
        domain = box
    elif name == "lshape":  # non-convex domain
        domain = l_shape()
        sites = naive.random_sites(12, domain, rng)
        metrics = [_rotated(sv.Metric.icosahedron(), rng) for _ in sites]
    elif name == "flat_box":  # elongated box, not unit
        domain = sv.Box([-1.0, 0.0, 2.0], [3.0, 0.5, 2.7])
        sites = naive.random_sites(15, domain, rng)
        metrics = sv.Metric.icosahedron().rotated([0.3, 0.2, 0.1])
    else:
        raise KeyError(name)
    return sites, metrics, domain


CASES = ["icosahedra", "rotated", "nonconvex", "mixed", "lshape", "flat_box"]


@functools.lru_cache(maxsize=None)
def built(name):
    sites, metrics, domain = _case(name)
    d = sv.voronoi(sites, metrics, domain)
    return d, sites, metrics, domain


def ctx(name):
    c = naive.Case(*built(name))
    naive.check_structure(c)
    return c


@pytest.mark.parametrize("name", CASES)
def test_a_interfaces_equidistant_no_nearer_site(name):
    c = ctx(name)
    assert len(c.IT) > 0
    naive.check_equidistant(c, samples_per_triangle=3)


@pytest.mark.parametrize("name", CASES)
def test_b_interface_normals_point_from_i_into_j(name):
    naive.check_orientation(ctx(name))


@pytest.mark.parametrize("name", CASES)
def test_c_cell_surfaces_closed_oriented_positive(name):
    c = ctx(name)
    vols = naive.check_closed_cells(c)
    assert (vols > 0).all()


@pytest.mark.parametrize("name", CASES)
def test_d_volumes_sum_to_domain_volume(name):
    c = ctx(name)
    dom = naive.check_volume_sum(c)
    assert dom > 0


@pytest.mark.parametrize("name", CASES)
def test_e_winding_labels_match_nearest_site(name):
    naive.check_winding_labels(ctx(name), n_points=600)


@pytest.mark.parametrize("name", CASES)
def test_f_no_t_junctions(name):
    naive.check_no_tjunctions(ctx(name))


@pytest.mark.parametrize("name", CASES)
def test_g_boundary_on_domain_surface_and_labelled(name):
    naive.check_boundary(ctx(name))


@pytest.mark.parametrize("name", CASES)
def test_h_vertices_stored_once(name):
    naive.check_unique_vertices(ctx(name))


@pytest.mark.parametrize("name", CASES)
def test_check_diagram(name):
    naive.check_diagram(*built(name))


def test_every_cell_is_present_and_contains_its_site():
    d, sites, metrics, domain = built("nonconvex")
    W = naive.cell_winding_numbers(d, len(sites), sites)
    np.testing.assert_allclose(W, np.eye(len(sites)), atol=1e-6)


def test_output_dtypes_follow_api():
    d, sites, _, _ = built("icosahedra")
    assert d.vertices.dtype == np.float64 and d.vertices.ndim == 2 and d.vertices.shape[1] == 3
    for arr in (d.interfaces, d.interface_sites, d.boundary, d.boundary_sites):
        assert arr.dtype == np.int64, arr.dtype
    assert set(np.unique(d.boundary_sites)) <= set(range(len(sites)))


def test_single_site_cell_is_the_domain():
    domain = l_shape()
    d = sv.voronoi(np.array([[0.25, 0.25, 0.5]]), sv.Metric.icosahedron(), domain)
    assert len(d.interfaces) == 0
    naive.check_diagram(d, [[0.25, 0.25, 0.5]], sv.Metric.icosahedron(), domain)


def test_two_sites_octahedron_bisector_is_the_mid_plane():
    # exact answer known: L1 sites differing along x -> the plane x = 0.5
    sites = np.array([[0.25, 0.4, 0.6], [0.75, 0.4, 0.6]])
    d = sv.voronoi(sites, sv.Metric.octahedron(), sv.Box([0, 0, 0], [1, 1, 1]))
    naive.check_diagram(d, sites, sv.Metric.octahedron(), sv.Box([0, 0, 0], [1, 1, 1]))
    used = np.unique(d.interfaces)
    np.testing.assert_allclose(d.vertices[used, 0], 0.5, atol=1e-12)
    np.testing.assert_allclose(naive.triangle_areas(d.vertices, d.interfaces).sum(), 1.0, rtol=1e-12)
    np.testing.assert_allclose(naive.cell_volumes(d, 2), [0.5, 0.5], rtol=1e-12)
    assert (d.interface_sites[:, 0] != d.interface_sites[:, 1]).all()


def test_input_order_does_not_matter():
    # permuting the sites permutes the cells; volumes follow their sites
    d, sites, metrics, domain = built("rotated")
    perm = np.random.default_rng(3).permutation(len(sites))
    d2 = sv.voronoi(sites[perm], [metrics[k] for k in perm], domain)
    v1 = naive.cell_volumes(d, len(sites))
    v2 = naive.cell_volumes(d2, len(sites))
    np.testing.assert_allclose(v2, v1[perm], rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("name", ["icosahedra", "lshape"])
def test_every_vertex_is_used(name):
    # d.vertices are the mesh's vertices: none left over (they would be dead rows of d.jacobian())
    d = built(name)[0]
    used = np.unique(np.vstack([d.interfaces, d.boundary]))
    assert len(used) == len(d.vertices), f"{len(d.vertices) - len(used)} unreferenced vertices"
