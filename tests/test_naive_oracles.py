"""Tests of the oracles themselves (tests/naive.py), without the construction.

The oracles must pass on exact hand-made diagrams and must FAIL on broken
copies of them: otherwise the construction tests that use them prove nothing.
"""

import copy
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

RNG = np.random.default_rng(12345)
UNIT = ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])


# ---------------------------------------------------------------- meshes


def test_box_mesh_closed_volume_winding():
    v, t = naive.box_mesh([0, 0, 0], [1, 2, 3])
    assert naive.is_closed_oriented(t)
    assert naive.signed_volume(v, t) == pytest.approx(6.0, rel=1e-14)
    w = naive.winding_number([[0.5, 1, 1.5], [0.01, 1.99, 2.99], [2, 2, 2], [-5, 0, 0]], v, t)
    np.testing.assert_allclose(w, [1, 1, 0, 0], atol=1e-12)
    # flipped mesh: winding -1 inside, negative volume
    assert naive.winding_number([[0.5, 1, 1.5]], v, t[:, ::-1])[0] == pytest.approx(-1, abs=1e-12)
    assert naive.signed_volume(v, t[:, ::-1]) == pytest.approx(-6.0)


def test_solid_angles_closed_forms():
    # the octant triangle covers 1/8 of the sphere; a face of a cube seen from its centre 1/6 (two halves)
    octant = naive.solid_angles([[0, 0, 0]], np.eye(3), [[0, 1, 2]])[0, 0]
    assert octant == pytest.approx(np.pi / 2, rel=1e-14)
    assert naive.solid_angles([[0, 0, 0]], np.eye(3), [[0, 2, 1]])[0, 0] == pytest.approx(-np.pi / 2, rel=1e-14)
    square = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float)
    halves = naive.solid_angles([[0, 0, 0]], square, [[0, 1, 2], [0, 2, 3]])[0]
    assert halves.sum() == pytest.approx(4 * np.pi / 6, rel=1e-13)


def test_solid_angles_agree_with_the_package_formula():
    # two different formulas (L'Huilier here, Van Oosterom-Strackee in the package) check each other
    from starvoronoi.geometry.triangles import signed_solid_angles

    corners = RNG.normal(size=(500, 3, 3))
    points = RNG.normal(size=(7, 3))
    vertices = corners.reshape(-1, 3)
    ours = naive.solid_angles(points, vertices, np.arange(len(vertices)).reshape(-1, 3))
    rel = corners[None] - points[:, None, None, :]
    theirs = signed_solid_angles(rel[:, :, 0], rel[:, :, 1], rel[:, :, 2])
    np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_winding_number_of_open_mesh_is_fractional():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    w = naive.winding_number([[0.5, 0.5, 0.5]], v, t[2:])[0]  # one face missing
    assert w == pytest.approx(5 / 6, abs=1e-12)


def test_l_shape_mesh():
    v, t = naive.l_shape_mesh(2.0)
    assert naive.is_closed_oriented(t)
    assert naive.signed_volume(v, t) == pytest.approx(6.0, rel=1e-14)
    w = naive.winding_number([[0.5, 0.5, 1], [1.5, 0.5, 1], [0.5, 1.5, 1], [1.5, 1.5, 1]], v, t)
    np.testing.assert_allclose(w, [1, 1, 1, 0], atol=1e-12)


def test_metric_meshes_are_star_shaped_and_unit():
    for v, t in (
        naive.octahedron_mesh(),
        naive.icosahedron_mesh(),
        naive.tetrahedron_mesh(),
    ):
        assert naive.is_closed_oriented(t)
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, rtol=1e-14)
        assert (np.linalg.det(v[t]) > 0).all()  # each face seen positively from the origin
        assert naive.winding_number([[0, 0, 0]], v, t)[0] == pytest.approx(1, abs=1e-12)
    v, t = naive.cube_metric_mesh()
    assert naive.is_closed_oriented(t) and (np.linalg.det(v[t]) > 0).all()


def test_is_closed_oriented_detects_defects():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    assert naive.is_closed_oriented(t)
    flipped = t.copy()
    flipped[3] = flipped[3, ::-1]
    assert "more than once" in naive.closed_oriented_problems(flipped)
    assert "reverse" in naive.closed_oriented_problems(t[1:])
    assert not naive.is_closed_oriented(np.vstack([t, t[:1]]))
    assert "repeat a vertex" in naive.closed_oriented_problems(np.vstack([t, [[0, 0, 1]]]))
    assert not naive.is_closed_oriented(np.zeros((0, 3), int))
    # pinched: two boxes sharing an edge are closed only with allow_pinch
    v2, t2 = naive.box_mesh([1, 1, 0], [2, 2, 1])  # shares the edge x = y = 1 with the unit box
    vv = np.vstack([v, v2])
    tt = np.vstack([t, t2 + 8])
    # weld the shared edge's two vertex pairs
    remap = np.arange(16)
    for k in range(8, 16):
        same = np.nonzero(np.all(v == vv[k], axis=1))[0]
        if len(same):
            remap[k] = same[0]
    tt = remap[tt]
    assert "more than once" in naive.closed_oriented_problems(tt)
    assert naive.closed_oriented_problems(tt, allow_pinch=True) == ""
    flipped_p = tt.copy()
    flipped_p[0] = flipped_p[0, ::-1]
    assert naive.closed_oriented_problems(flipped_p, allow_pinch=True) != ""
    # two closed boxes in one soup are still closed (a disconnected cell is fine)
    v2 = np.vstack([v, v + 5])
    assert naive.is_closed_oriented(np.vstack([t, t + 8]))
    assert naive.signed_volume(v2, np.vstack([t, t + 8])) == pytest.approx(2.0)


def test_prism_and_ear_clipping():
    poly = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [3, 2], [3, 3], [0, 3]], float)  # a C
    v, t = naive.prism_mesh(poly, -1, 1)
    assert naive.is_closed_oriented(t)
    assert naive.signed_volume(v, t) == pytest.approx(2 * (9 - 2), rel=1e-14)


# ---------------------------------------------------------------- distances


def _random_points(n, scale=2.0):
    return RNG.normal(size=(n, 3)) * scale


def test_octahedron_distance_is_l1():
    v, f = naive.octahedron_mesh()
    site = RNG.normal(size=3)
    p = _random_points(500)
    d = naive.star_distance(p, site, v, f)
    np.testing.assert_allclose(d, np.abs(p - site).sum(axis=1), rtol=1e-13)


def test_cube_distance_is_linf():
    v, f = naive.cube_metric_mesh()
    site = RNG.normal(size=3)
    p = _random_points(500)
    d = naive.star_distance(p, site, v, f)
    np.testing.assert_allclose(d, np.abs(p - site).max(axis=1), rtol=1e-13)


def test_convex_distance_is_max_of_face_functionals():
    # for a convex metric the gauge is max_f n_f . x / b_f
    v, f = naive.icosahedron_mesh()
    R = naive.rotation_matrix(RNG.uniform(0, 2 * np.pi, 3))
    v = v @ R.T
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    off = np.einsum("ij,ij->i", n, a)  # n . x = off on the face plane, off > 0
    p = _random_points(400)
    expect = (p @ n.T / off).max(axis=1)
    np.testing.assert_allclose(naive.star_distance(p, [0, 0, 0], v, f), expect, rtol=1e-12)


def test_nonconvex_distance_agrees_with_ray_casting():
    v, f = naive.icosahedron_mesh()
    radii = RNG.uniform(0.4, 1.6, len(v))
    v = v * radii[:, None]
    site = np.array([0.3, -0.2, 0.1])
    p = _random_points(200)
    d1 = naive.star_distance(p, site, v, f)
    d2 = naive.star_distance_by_ray(p, site, v, f)
    np.testing.assert_allclose(d1, d2, rtol=1e-10)
    # the metric vertices themselves are at distance 1
    np.testing.assert_allclose(naive.star_distance(site + v, site, v, f), 1.0, rtol=1e-12)
    # and it really is non-convex: some midpoint of two vertices is farther than 1
    mids = 0.5 * (v[:, None, :] + v[None, :, :]).reshape(-1, 3)
    mids = mids[np.linalg.norm(mids, axis=1) > 1e-6]
    assert naive.star_distance(site + mids, site, v, f).max() > 1.0 + 1e-3


def test_distance_positive_homogeneity_and_zero_at_site():
    v, f = naive.icosahedron_mesh()
    v = v * RNG.uniform(0.4, 1.6, len(v))[:, None]
    site = RNG.normal(size=3)
    x = _random_points(100)
    d = naive.star_distance(site + x, site, v, f)
    for t in (0.01, 0.5, 3.0, 1e4):
        np.testing.assert_allclose(naive.star_distance(site + t * x, site, v, f), t * d, rtol=1e-12)
    assert naive.star_distance([site], site, v, f)[0] == 0.0


def test_distance_on_cone_boundaries():
    # points exactly on cone separators (and on metric vertex rays) are accepted
    v, f = naive.octahedron_mesh()
    pts = np.array([[1, 1, 0], [2, 0, 0], [0, -3, 3], [1, 1, 1], [-1, 0, 0]], float)
    np.testing.assert_allclose(naive.star_distance(pts, [0, 0, 0], v, f), np.abs(pts).sum(axis=1))


def test_star_distance_rejects_non_star_shaped_input():
    v, f = naive.octahedron_mesh()
    with pytest.raises(ValueError):
        naive.star_distance([v[f[0]].mean(axis=0)], [0, 0, 0], v, f[1:])  # a cone missing


def test_nearest_sites():
    sites = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0]], float)
    p = np.array([[0.1, 0, 0], [0.9, 0.1, 0], [0, 1.4, 0], [0.5, 0, 0]])
    lab, d1, d2 = naive.nearest_sites(p, sites, naive.octahedron_mesh())
    assert lab[:3].tolist() == [0, 1, 2]
    np.testing.assert_allclose(d1, [0.1, 0.2, 0.6, 0.5])
    np.testing.assert_allclose(d2, [0.9, 1.0, 1.4, 0.5])  # last point: a tie
    # per-site metrics: a larger metric makes a site "closer"
    ov, of = naive.octahedron_mesh()
    lab, _, _ = naive.nearest_sites([[0.6, 0, 0]], sites[:2], [(3 * ov, of), (ov, of)])
    assert lab[0] == 0


def test_metric_distance_matches_the_library():
    import starvoronoi as sv

    m = sv.Metric.icosahedron().with_radii(RNG.uniform(0.4, 1.6, 12))
    p = _random_points(300)
    np.testing.assert_allclose(
        m.distance(p), naive.star_distance(p, [0, 0, 0], m.vertices, m.faces), rtol=1e-10
    )


# ---------------------------------------------------------------- geometry helpers


def test_point_triangle_distance_against_dense_sampling():
    a, b, c = RNG.normal(size=(3, 3))
    p = RNG.normal(size=(50, 3)) * 2
    d = naive.point_triangle_distance(p, a[None], b[None], c[None])
    k = 200
    s, t = np.meshgrid(np.linspace(0, 1, k), np.linspace(0, 1, k))
    keep = s + t <= 1
    grid = a + s[keep][:, None] * (b - a) + t[keep][:, None] * (c - a)
    dense = np.linalg.norm(p[:, None, :] - grid[None], axis=2).min(axis=1)
    assert (d <= dense + 1e-12).all()
    step = max(np.linalg.norm(b - a), np.linalg.norm(c - a)) / (k - 1)
    assert (dense - d <= step).all()
    # points on the triangle are at distance 0
    on = naive.sample_triangles(np.array([a, b, c]), np.array([[0, 1, 2]]), 20, RNG)[0]
    np.testing.assert_allclose(naive.point_triangle_distance(on, a[None], b[None], c[None]), 0, atol=1e-14)


def test_point_mesh_distance():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    d, _ = naive.point_mesh_distance([[0.5, 0.5, 0.5], [2, 0.5, 0.5], [0.5, 0.5, 0], [2, 2, 2]], v, t)
    np.testing.assert_allclose(d, [0.5, 1.0, 0.0, 3**0.5], atol=1e-14)


def test_random_points_in_mesh_are_inside():
    v, t = naive.l_shape_mesh(1.0)
    p = naive.random_points_in_mesh(v, t, 200, RNG)
    assert len(p) == 200
    assert not ((p[:, 0] > 0.5) & (p[:, 1] > 0.5)).any()


# ---------------------------------------------------------------- check_diagram on exact diagrams


def two_slabs():
    d = naive.grid_cells_diagram([0, 0.5, 1], [0, 1], [0, 1])
    sites = np.array([[0.25, 0.5, 0.5], [0.75, 0.5, 0.5]])
    return d, sites, naive.octahedron_mesh(), UNIT


def sc_grid(metric=None):
    g = [0.0, 1.0, 2.0, 3.0]
    d = naive.grid_cells_diagram(g, g, g)
    return d, naive.grid_sites(g, g, g), metric or naive.octahedron_mesh(), ([0, 0, 0], [3, 3, 3])


def test_grid_diagram_cell_surface_and_volumes():
    d, sites, m, dom = sc_grid()
    assert len(sites) == 27
    for i in range(27):
        surf = naive.cell_surface(d, i)
        assert len(surf) == 12 and naive.is_closed_oriented(surf)
    np.testing.assert_allclose(naive.cell_volumes(d, 27), 1.0, rtol=1e-14)
    W = naive.cell_winding_numbers(d, 27, sites)
    np.testing.assert_allclose(W, np.eye(27), atol=1e-12)


def test_check_diagram_passes_on_two_slabs():
    stats = naive.check_diagram(*two_slabs())
    np.testing.assert_allclose(stats["volumes"], [0.5, 0.5])


def test_check_diagram_passes_on_three_uneven_slabs():
    # L1 bisectors of sites on a line parallel to x are the mid-planes
    xs = np.array([0.1, 0.4, 0.8])
    d = naive.grid_cells_diagram([0, 0.25, 0.6, 1.0], [0, 1], [0, 1])
    sites = np.c_[xs, np.full(3, 0.3), np.full(3, 0.6)]
    naive.check_diagram(d, sites, naive.octahedron_mesh(), UNIT)


@pytest.mark.parametrize("shape", ["octahedron", "cube", "icosahedron"])
def test_check_diagram_passes_on_sc_lattice(shape):
    m = {"octahedron": naive.octahedron_mesh, "cube": naive.cube_metric_mesh, "icosahedron": naive.icosahedron_mesh}[shape]()
    naive.check_diagram(*sc_grid(m))


def test_check_diagram_passes_on_single_cell_domains():
    for dom in (naive.box_mesh([0, 0, 0], [1, 2, 3]), naive.l_shape_mesh(1.0)):
        v, t = dom
        d = naive.HandDiagram(v, np.zeros((0, 3)), np.zeros((0, 2)), t, np.zeros(len(t)))
        naive.check_diagram(d, [[0.25, 0.25, 0.25]], naive.icosahedron_mesh(), dom)


def test_check_diagram_accepts_per_site_metrics_and_pairs():
    d, sites, m, dom = two_slabs()
    naive.check_diagram(d, sites, [m, m], dom)
    naive.check_diagram(d, sites, m, naive.box_mesh(*dom))


# ---------------------------------------------------------------- ... and fails on broken ones


def _broken(fn, base=two_slabs):
    d, sites, m, dom = base()
    d = copy.deepcopy(d)
    fn(d)
    return d, sites, m, dom


def _expect(oracle, case, checker=naive.check_diagram):
    with pytest.raises(AssertionError, match=rf"\[oracle {oracle}\]"):
        checker(*case)


def test_fails_flipped_interface_triangle():
    def f(d):
        d.interfaces[0] = d.interfaces[0, ::-1]

    _expect("b-orientation", _broken(f))


def test_fails_swapped_interface_sites():
    def f(d):
        d.interface_sites[:] = d.interface_sites[:, ::-1]

    _expect("b-orientation", _broken(f))


def test_fails_missing_interface_triangle():
    def f(d):
        d.interfaces = d.interfaces[1:]
        d.interface_sites = d.interface_sites[1:]

    _expect("c-closed", _broken(f))


def test_fails_missing_boundary_triangle():
    def f(d):
        d.boundary = d.boundary[1:]
        d.boundary_sites = d.boundary_sites[1:]

    _expect("c-closed", _broken(f))


def test_fails_flipped_boundary_triangle():
    def f(d):
        d.boundary[0] = d.boundary[0, ::-1]

    _expect("c-closed", _broken(f))
    c = naive.Case(*_broken(f))
    with pytest.raises(AssertionError, match="g-boundary"):
        naive.check_boundary(c)


def test_fails_wrong_boundary_label():
    def f(d):
        d.boundary_sites[0] = 1 - d.boundary_sites[0]

    _expect("c-closed", _broken(f))
    c = naive.Case(*_broken(f))
    with pytest.raises(AssertionError, match="wrong cell"):
        naive.check_boundary(c)


def test_fails_moved_interface_vertex():
    def f(d):
        k = int(np.argmin(np.linalg.norm(d.vertices - [1, 1, 1], axis=1)))  # the interior vertex
        d.vertices[k] += [0.01, 0.02, -0.03]

    _expect("a-equidistant", _broken(f, sc_grid))


def test_fails_moved_boundary_vertex_along_surface():
    def f(d):
        d.vertices[0] = [0.1, 0.0, 0.0]  # a corner slid along its edge

    _expect("d-volume", _broken(f))


def test_fails_moved_boundary_vertex_off_surface():
    def f(d):
        d.vertices[0] = [-0.1, 0.0, 0.0]

    _expect("d-volume", _broken(f))
    c = naive.Case(*_broken(f))
    with pytest.raises(AssertionError, match="off the domain surface"):
        naive.check_boundary(c)


def test_fails_duplicated_vertex():
    def f(d):
        k = int(d.boundary[0, 0])
        d.vertices = np.vstack([d.vertices, d.vertices[k]])
        d.boundary[0, 0] = len(d.vertices) - 1

    _expect("h-unique", _broken(f))


def test_fails_t_junction():
    # split one interface triangle at the midpoint of one of its edges, but not
    # the triangle across that edge
    def f(d):
        a, b, c = d.interfaces[0]
        m = 0.5 * (d.vertices[a] + d.vertices[b])
        d.vertices = np.vstack([d.vertices, m])
        k = len(d.vertices) - 1
        d.interfaces = np.vstack([[[a, k, c], [k, b, c]], d.interfaces[1:]])
        d.interface_sites = np.vstack([d.interface_sites[:1], d.interface_sites])

    _expect("f-tjunction", _broken(f))


def test_fails_degenerate_triangle():
    def f(d):
        d.boundary = np.vstack([d.boundary, [[0, 0, 1]]])
        d.boundary_sites = np.append(d.boundary_sites, 0)

    _expect("structure", _broken(f))


def test_fails_wrong_bisector_position():
    # slabs split at x = 0.4 although the sites' bisector is x = 0.5
    d = naive.grid_cells_diagram([0, 0.4, 1], [0, 1], [0, 1])
    _expect("a-equidistant", (d, two_slabs()[1], naive.octahedron_mesh(), UNIT))


def test_fails_third_site_nearer():
    # a correct two-site diagram checked against three sites
    d, sites, m, dom = two_slabs()
    sites3 = np.vstack([sites, [[0.5, 0.9, 0.5]]])
    with pytest.raises(AssertionError, match="oracle"):
        naive.check_diagram(d, sites3, m, dom)


def test_fails_swapped_cells_by_winding():
    # relabel the cells wholesale: every surface is closed and oriented, but the
    # points of cell 0 lie nearest to site 1
    def f(d):
        d.interfaces = d.interfaces[:, ::-1].copy()
        d.boundary_sites = 1 - d.boundary_sites

    case = _broken(f)
    _expect("b-orientation", case)
    c = naive.Case(*case)
    naive.check_closed_cells(c)  # still closed ...
    with pytest.raises(AssertionError, match="e-winding"):
        naive.check_winding_labels(c)  # ... but wrong


def test_fails_missing_cell_component():
    # a two-cell diagram whose second cell is dropped entirely: volume and
    # winding catch it
    d, sites, m, dom = two_slabs()
    keep = d.boundary_sites == 0
    broken = naive.HandDiagram(d.vertices, np.zeros((0, 3)), np.zeros((0, 2)), d.boundary[keep], d.boundary_sites[keep])
    with pytest.raises(AssertionError, match="oracle"):
        naive.check_diagram(broken, sites, m, dom)


def test_fails_duplicated_triangle_pair():
    # an interface stored twice, once each way: every surface still "closes"
    # (the copies cancel) but the mesh is broken
    def f(d):
        d.interfaces = np.vstack([d.interfaces, d.interfaces[:1, ::-1]])
        d.interface_sites = np.vstack([d.interface_sites, d.interface_sites[:1, ::-1]])

    _expect("structure", _broken(f))


def test_fails_bad_shapes():
    def f(d):
        d.interface_sites = d.interface_sites[:, :1]

    _expect("structure", _broken(f))

    def g(d):
        d.vertices = d.vertices.astype(np.float32)

    _expect("structure", _broken(g))
