"""Degenerate inputs, the normal case in metamaterials: lattices, coincident
planes, symmetric sites. Every diagram must pass every oracle (check_diagram),
and where the exact answer is known (unit cubes) it is checked too."""

import itertools
import os
import sys

import numpy as np
import pytest

import starvoronoi as sv

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

METRICS = {
    "octahedron": sv.Metric.octahedron,
    "cube": sv.Metric.cube,
    "icosahedron": sv.Metric.icosahedron,
    "tetrahedron": sv.Metric.tetrahedron,
    "subdivided_octahedron": sv.Metric.subdivided_octahedron,
}


def grid(k, spacing=1.0, offset=0.0):
    return np.array(list(itertools.product(range(k), repeat=3)), float) * spacing + offset


def sc(k=3, a=1.0, offset=0.0):
    """k^3 SC sites at spacing a; the box ends half a spacing beyond them."""
    sites = grid(k, a, offset)
    return sites, sv.Box(np.full(3, offset - a / 2), np.full(3, offset + (k - 0.5) * a))


def bcc(k=3):
    corners = grid(k)
    centres = grid(k - 1) + 0.5
    return np.vstack([corners, centres]), sv.Box(np.full(3, -0.5), np.full(3, k - 0.5))


def fcc(k=3):
    g = grid(k)
    return g[g.sum(axis=1) % 2 == 0], sv.Box(np.full(3, -0.5), np.full(3, k - 0.5))


def assert_well_posed(sites, metric, domain):
    """Precondition of a test case: no full-dimensional ties (else no diagram exists)."""
    frac = naive.tie_fraction(sites, metric, domain, n_points=2000)
    assert frac == 0.0, f"ill-posed test case: {frac:.1%} of the domain is tied between two sites"


def cells_touching(d, vertex):
    out = set()
    for i in range(int(max(d.interface_sites.max(initial=0), d.boundary_sites.max())) + 1):
        if vertex in naive.cell_surface(d, i):
            out.add(i)
    return out


def vertex_at(d, p, tol=1e-9):
    dist = np.linalg.norm(d.vertices - np.asarray(p, float), axis=1)
    k = int(np.argmin(dist))
    assert dist[k] <= tol, f"no diagram vertex at {p} (nearest {d.vertices[k]}, {dist[k]:.3g} away)"
    return k


# ---------------------------------------------------------------- SC: cells are unit cubes


@pytest.mark.parametrize("shape", ["octahedron", "cube", "icosahedron"])
def test_sc_lattice_cells_are_unit_cubes(shape):
    sites, box = sc(3)
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"], 1.0, rtol=1e-9)
    for i, c in enumerate(sites):
        used = np.unique(naive.cell_surface(d, i))
        lo, hi = d.vertices[used].min(axis=0), d.vertices[used].max(axis=0)
        np.testing.assert_allclose(lo, c - 0.5, atol=1e-9)
        np.testing.assert_allclose(hi, c + 0.5, atol=1e-9)
    # 8 cells meet at every interior lattice corner
    for corner in itertools.product([0.5, 1.5], repeat=3):
        k = vertex_at(d, corner)
        assert len(cells_touching(d, k)) == 8, f"corner {corner}: cells {sorted(cells_touching(d, k))}"
    # interfaces lie on the planes x, y or z = 0.5, 1.5
    P = d.vertices[np.unique(d.interfaces)]
    frac = np.abs(P - np.round(P - 0.5) - 0.5)
    assert (frac.min(axis=1) <= 1e-9).all()


@pytest.mark.parametrize("shape", ["octahedron", "cube"])
def test_sc_lattice_small_spacing_unrepresentable(shape):
    # spacing 0.01 and offset 0.003: lattice points are not exact binary numbers,
    # so exact ties become near-ties at rounding level; still unit (a^3) cubes
    a = 0.01
    sites, box = sc(3, a=a, offset=0.003)
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"], a**3, rtol=1e-9)


def test_sc_lattice_cube_rotated_by_right_angle():
    # a cube metric rotated by pi/2: the same cube up to 1e-16 noise in its vertices
    sites, box = sc(3)
    m = sv.Metric.cube().rotated([np.pi / 2, 0.0, np.pi / 2])
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"], 1.0, rtol=1e-9)


def test_sc_lattice_4x4x4_octahedra():
    sites, box = sc(4)
    d = sv.voronoi(sites, sv.Metric.octahedron(), box)
    stats = naive.check_diagram(d, sites, sv.Metric.octahedron(), box)
    np.testing.assert_allclose(stats["volumes"], 1.0, rtol=1e-9)


# ---------------------------------------------------------------- BCC, FCC


def _central_mirror(sites, centre):
    """Index of each site's mirror image through ``centre``."""
    mirrored = 2 * np.asarray(centre) - sites
    dist = np.linalg.norm(sites[None, :, :] - mirrored[:, None, :], axis=2)
    k = np.argmin(dist, axis=1)
    assert np.allclose(dist[np.arange(len(sites)), k], 0)
    return k


@pytest.mark.parametrize("shape", ["icosahedron", "octahedron", "cube"])
def test_bcc_lattice(shape):
    sites, box = bcc(3)
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    # centrally symmetric input (the library shapes are): mirrored cells have equal volume
    mirror = _central_mirror(sites, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(stats["volumes"], stats["volumes"][mirror], rtol=1e-9)


def test_bcc_inner_cells_have_equal_volume_icosahedra():
    # translation symmetry: the body-centred sites of a 4x4x4 block well inside
    # the box are equivalent, so their cells are congruent
    sites, box = bcc(4)
    m = sv.Metric.icosahedron()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    # the central body-centred site (1.5,1.5,1.5) and a lattice corner's cell:
    # in an infinite BCC lattice all cells have volume 1/2 (two sites per unit cell)
    k = int(np.argmin(np.linalg.norm(sites - 1.5, axis=1)))
    assert stats["volumes"][k] == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("shape", ["octahedron", "icosahedron"])
def test_fcc_lattice(shape):
    sites, box = fcc(3)
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    mirror = _central_mirror(sites, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(stats["volumes"], stats["volumes"][mirror], rtol=1e-9)


# ---------------------------------------------------------------- coincident planes


@pytest.mark.parametrize("shape", ["octahedron", "cube", "icosahedron", "subdivided_octahedron"])
def test_two_sites_bisector_is_the_mid_plane(shape):
    # sites differing along one axis: the bisector is x = 1 (the metrics are
    # mirror-symmetric in x); for the octahedron both sites' cone separators
    # y = 0.5 and z = 0.5 coincide along the whole interface
    sites = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]])
    box = sv.Box([0, 0, 0], [2, 1, 1])
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"], [1.0, 1.0], rtol=1e-9)
    np.testing.assert_allclose(d.vertices[np.unique(d.interfaces), 0], 1.0, atol=1e-12)


def test_bisector_on_a_cone_separator_of_a_third_site():
    # octahedron: the bisector x = 1 of sites 0 and 1 is the cone separator
    # x = 1 of site 2, which sits on it
    sites = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [1.0, 0.5, 0.9]])
    box = sv.Box([0, 0, 0], [2, 1, 1])
    m = sv.Metric.octahedron()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    naive.check_diagram(d, sites, m, box)


def test_coplanar_sites():
    # all sites on z = 0.5: every site's cone separator z = 0.5 is the same plane
    rng = np.random.default_rng(7)
    sites = np.c_[rng.uniform(0.05, 0.95, (12, 2)), np.full(12, 0.5)]
    box = sv.Box([0, 0, 0], [1, 1, 1])
    for m in (sv.Metric.octahedron(), sv.Metric.icosahedron()):
        assert_well_posed(sites, m, box)
        d = sv.voronoi(sites, m, box)
        naive.check_diagram(d, sites, m, box)


def test_collinear_sites_octahedra():
    sites = np.c_[np.linspace(0.1, 0.9, 6), np.full(6, 0.5), np.full(6, 0.5)]
    box = sv.Box([0, 0, 0], [1, 1, 1])
    m = sv.Metric.octahedron()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"][1:-1], 0.16, rtol=1e-9)


def notched_domain():
    """[-1,3] x [-1,3] x [-1,1] minus the block x > 0.5, y > 1.5 (non-convex)."""
    poly = [[-1, -1], [3, -1], [3, 1.5], [0.5, 1.5], [0.5, 3], [-1, 3]]
    return sv.Domain(*naive.prism_mesh(poly, -1.0, 1.0))


def test_domain_face_on_a_bisector():
    # L1 sites a = (0,0,0), b = (2,1,0): for y > 1 their bisector is the plane
    # x = 0.5, which is also the notch face x = 0.5 (y in [1.5, 3]) of the domain
    sites = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0]])
    dom = notched_domain()
    m = sv.Metric.octahedron()
    assert_well_posed(sites, m, dom)
    p = np.array([[0.5, 2.0, 0.3], [0.5, 2.9, -0.2]])
    lab, d1, d2 = naive.nearest_sites(p, sites, m)
    np.testing.assert_allclose(d1, d2)  # the notch face really is on the bisector
    d = sv.voronoi(sites, m, dom)
    naive.check_diagram(d, sites, m, dom)


def test_domain_face_on_a_bisector_three_sites():
    sites = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [-0.5, 2.5, 0.5]])
    dom = notched_domain()
    m = sv.Metric.octahedron()
    assert_well_posed(sites, m, dom)
    d = sv.voronoi(sites, m, dom)
    naive.check_diagram(d, sites, m, dom)


def test_domain_face_on_a_cone_separator():
    # site (0.5, 1, 0) with the octahedron has the cone separator x = 0.5: the notch face
    sites = np.array([[0.5, 1.0, 0.0], [-0.5, -0.5, 0.2], [2.0, 0.0, -0.3], [-0.5, 2.6, 0.45]])
    dom = notched_domain()
    m = sv.Metric.octahedron()
    assert_well_posed(sites, m, dom)
    d = sv.voronoi(sites, m, dom)
    naive.check_diagram(d, sites, m, dom)


# ---------------------------------------------------------------- symmetric sites


@pytest.mark.parametrize("shape", ["icosahedron", "octahedron", "cube", "subdivided_octahedron"])
def test_sites_symmetric_about_the_domain_centre(shape):
    rng = np.random.default_rng(11)
    half = rng.uniform(0.05, 0.95, (8, 3))
    sites = np.vstack([half, 1.0 - half])  # mirrored through (0.5, 0.5, 0.5)
    box = sv.Box([0, 0, 0], [1, 1, 1])
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    v = stats["volumes"]
    np.testing.assert_allclose(v[:8], v[8:], rtol=1e-9)


@pytest.mark.parametrize("shape", ["octahedron", "subdivided_octahedron"])
def test_sites_mirror_symmetric_in_the_domain(shape):
    # mirror x -> 1 - x with x-mirror-symmetric metrics: mirrored cells have equal
    # volume. (Not the library icosahedron or cube: they have faces whose normal
    # is perpendicular to x, so a site and its mirror image tie on whole regions
    # and no diagram is defined there; assert_well_posed guards that.)
    rng = np.random.default_rng(5)
    half = rng.uniform(0.05, 0.45, (8, 3)) * [1, 2, 2]
    sites = np.vstack([half, half * [-1, 1, 1] + [1, 0, 0]])
    box = sv.Box([0, 0, 0], [1, 1, 1])
    m = METRICS[shape]()
    assert_well_posed(sites, m, box)
    d = sv.voronoi(sites, m, box)
    stats = naive.check_diagram(d, sites, m, box)
    np.testing.assert_allclose(stats["volumes"][:8], stats["volumes"][8:], rtol=1e-9)


def test_mirror_pairs_with_icosahedra_are_ill_posed():
    # documents why the case above avoids the icosahedron: the oracle sees the ties
    rng = np.random.default_rng(5)
    half = rng.uniform(0.05, 0.45, (8, 3)) * [1, 2, 2]
    sites = np.vstack([half, half * [-1, 1, 1] + [1, 0, 0]])
    assert naive.tie_fraction(sites, sv.Metric.icosahedron(), sv.Box([0, 0, 0], [1, 1, 1])) > 0


# ---------------------------------------------------------------- vertex types (math.md §3, Table 1)

VERTEX_TYPES = {"3B", "2B1M", "2B1V", "1B1M1V", "1B2V", "2M1V", "MM1V", "1M2V", "3V"}


def _type_names(d):
    codes = np.asarray(d.vertex_types)
    assert np.issubdtype(codes.dtype, np.integer)
    return {sv.VERTEX_TYPES[c] for c in codes.tolist() if c >= 0}  # negative: "no listed type"


def test_every_vertex_type_occurs():
    rng = np.random.default_rng(2024)
    box = sv.Box([0, 0, 0], [1, 1, 1])
    seen = set()
    for trial in range(4):
        sites = naive.random_sites(20, box, rng)
        ico = sv.Metric.icosahedron()
        metrics = [
            ico.with_radii(rng.uniform(0.4, 1.6, 12)).rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in sites
        ]
        d = sv.voronoi(sites, metrics, box)
        names = _type_names(d)
        assert names <= VERTEX_TYPES, f"unknown vertex types {names - VERTEX_TYPES}"
        vp = np.asarray(d.vertex_planes)
        assert vp.shape == (len(d.vertices), 3) and np.issubdtype(vp.dtype, np.integer)
        seen |= names
        if seen == VERTEX_TYPES:
            break
    assert seen == VERTEX_TYPES, f"vertex types never hit: {sorted(VERTEX_TYPES - seen)}"
