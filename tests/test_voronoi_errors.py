"""Bad input -> ValueError with a message saying what is wrong (never a hang,
a Numba crash or a silently broken mesh)."""

import os
import sys

import numpy as np
import pytest

import starvoronoi as sv

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

BOX = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
ICO = sv.Metric.icosahedron()
GOOD = np.array([[0.2, 0.3, 0.4], [0.7, 0.6, 0.5], [0.4, 0.8, 0.2]])


def test_good_input_is_accepted():
    sv.voronoi(GOOD, ICO, BOX)  # the baseline the bad cases are variations of


# ---------------------------------------------------------------- sites


@pytest.mark.parametrize("bad", [[2.0, 0.5, 0.5], [0.5, -0.1, 0.5], [0.5, 0.5, 1.0 + 1e-6]])
def test_site_outside_the_domain(bad):
    sites = np.vstack([GOOD, [bad]])
    with pytest.raises(ValueError, match=r"(?i)outside|not inside|boundary"):
        sv.voronoi(sites, ICO, BOX)


@pytest.mark.parametrize("bad", [[0.0, 0.5, 0.5], [0.5, 1.0, 0.5], [1.0, 1.0, 1.0], [0.3, 0.0, 1.0]])
def test_site_on_the_domain_boundary(bad):
    sites = np.vstack([GOOD, [bad]])
    with pytest.raises(ValueError, match=r"(?i)boundary|on the (domain )?surface|not strictly inside"):
        sv.voronoi(sites, ICO, BOX)


def test_site_outside_a_non_convex_domain():
    dom = sv.Domain(*naive.l_shape_mesh(1.0))
    sites = np.array([[0.25, 0.25, 0.5], [0.75, 0.75, 0.5]])  # the second is in the notch
    with pytest.raises(ValueError, match=r"(?i)outside|not inside"):
        sv.voronoi(sites, ICO, dom)


def test_site_on_a_reentrant_face():
    dom = sv.Domain(*naive.l_shape_mesh(1.0))
    sites = np.array([[0.25, 0.25, 0.5], [0.5, 0.75, 0.5]])  # on the face x = 0.5
    with pytest.raises(ValueError, match=r"(?i)boundary|surface|outside"):
        sv.voronoi(sites, ICO, dom)


def test_coincident_sites():
    sites = np.vstack([GOOD, GOOD[1:2]])
    with pytest.raises(ValueError, match=r"(?i)coincid|duplicate|same position"):
        sv.voronoi(sites, ICO, BOX)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_sites(value):
    sites = GOOD.copy()
    sites[1, 2] = value
    with pytest.raises(ValueError, match=r"(?i)nan|finite|inf"):
        sv.voronoi(sites, ICO, BOX)


@pytest.mark.parametrize("shape", [(3, 2), (3, 4), (3, 3, 1), (9,), (0, 3)])
def test_wrong_site_array_shape(shape):
    sites = np.full(shape, 0.5)
    with pytest.raises(ValueError, match=r"(?i)shape|\(n, ?3\)|at least one|empty|no sites"):
        sv.voronoi(sites, ICO, BOX)


def test_non_numeric_sites():
    with pytest.raises((ValueError, TypeError)):
        sv.voronoi([["a", "b", "c"]], ICO, BOX)


def test_ragged_sites():
    with pytest.raises(ValueError, match=r"sites must be an \(n, 3\) array of numbers"):
        sv.voronoi([[0.1, 0.2, 0.3], [0.3, 0.4]], ICO, BOX)


# ---------------------------------------------------------------- metrics


def test_complex_sites():
    # (NumPy would drop the imaginary part with only a warning)
    with pytest.raises(ValueError, match="complex"):
        sv.voronoi(GOOD + 0.1j, ICO, BOX)


@pytest.mark.parametrize("count", [2, 4])
def test_wrong_number_of_metrics(count):
    with pytest.raises(ValueError, match=r"(?i)metric"):
        sv.voronoi(GOOD, [ICO] * count, BOX)


def test_vertices_and_faces_for_a_metric():
    # a (vertices, faces) pair is one metric not yet built, not a list of two
    with pytest.raises(ValueError, match=r"metrics\[0\] is a ndarray, not a starvoronoi.Metric \(from vertices "
                                         r"and faces: starvoronoi.Metric\(vertices, faces\)\)"):
        sv.voronoi(GOOD, (ICO.vertices, ICO.faces), BOX)


def test_not_a_metric():
    with pytest.raises((ValueError, TypeError), match=r"(?i)metric"):
        sv.voronoi(GOOD, [ICO, ICO, "octahedron"], BOX)
    with pytest.raises(ValueError, match="metrics must be a starvoronoi.Metric or a sequence"):
        sv.voronoi(GOOD, None, BOX)


def _octahedron():
    v, f = naive.octahedron_mesh()
    return v.copy(), f.copy()


STAR = r"(?i)star|origin|inside|orient|self|cover|once|graz"


def test_metric_origin_outside():
    v, f = _octahedron()
    with pytest.raises(ValueError, match=STAR):
        sv.Metric(v + [2.0, 0.0, 0.0], f)


def test_metric_origin_on_surface():
    v, f = _octahedron()
    with pytest.raises(ValueError, match=STAR):
        sv.Metric(v + [1.0, 0.0, 0.0], f)  # origin at a vertex


def test_metric_inward_oriented():
    v, f = _octahedron()
    with pytest.raises(ValueError, match=STAR + r"|outward|inward|negative"):
        sv.Metric(v, f[:, ::-1])


def test_metric_not_star_shaped_origin_inside():
    # a C-shaped prism around the origin (in its spine): a valid closed solid,
    # but the ray towards (2.5, -1, 0) leaves the spine, crosses the gap and
    # re-enters the lower arm: three crossings
    poly = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [3, 2], [3, 3], [0, 3]], float) - [0.5, 1.5]
    v, f = naive.prism_mesh(poly, -1.0, 1.0)
    assert naive.is_closed_oriented(f) and naive.signed_volume(v, f) > 0
    assert naive.winding_number([[0.0, 0.0, 0.0]], v, f)[0] > 0.5  # origin inside
    with pytest.raises(ValueError, match=STAR):
        sv.Metric(v, f)


def test_metric_not_closed():
    v, f = _octahedron()
    with pytest.raises(ValueError, match=r"(?i)closed|boundary|manifold|watertight|open"):
        sv.Metric(v, f[1:])


def test_metric_with_radii_rejects_non_positive():
    with pytest.raises(ValueError, match=r"(?i)positive|radii"):
        ICO.with_radii(np.r_[-1.0, np.ones(11)])


# ---------------------------------------------------------------- domains


def test_domain_not_closed():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match=r"(?i)closed|boundary|manifold|watertight|open"):
        sv.Domain(v, t[1:])


def test_domain_inconsistently_oriented():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    t = t.copy()
    t[0] = t[0, ::-1]
    with pytest.raises(ValueError, match=r"(?i)orient|manifold|closed"):
        sv.Domain(v, t)


def test_domain_inside_out():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match=r"(?i)orient|outward|inward|negative|volume"):
        sv.Domain(v, t[:, ::-1])


def test_domain_non_finite():
    v, t = naive.box_mesh([0, 0, 0], [1, 1, 1])
    v = v.copy()
    v[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"(?i)nan|finite"):
        sv.Domain(v, t)


def test_box_empty():
    with pytest.raises(ValueError, match=r"(?i)lo|hi|empty|positive"):
        sv.Box([0, 0, 0], [1, 0, 1])


def test_not_a_domain():
    with pytest.raises((ValueError, TypeError), match=r"(?i)domain|box"):
        sv.voronoi(GOOD, ICO, ([0, 0, 0], [1, 1, 1]))


# ---------------------------------------------------------------- near the limits: a clear error or a valid diagram


def _error_or_valid(sites, metrics, domain, pattern):
    try:
        d = sv.voronoi(sites, metrics, domain)
    except ValueError as e:
        assert __import__("re").search(pattern, str(e), flags=2), f"unclear message: {e}"
        return None
    naive.check_diagram(d, sites, metrics, domain)
    return d


@pytest.mark.parametrize("gap", [1e-13, 1e-11, 1e-9, 1e-7])
def test_nearly_coincident_sites(gap):
    sites = np.vstack([GOOD, GOOD[1] + [gap, 0.0, 0.0]])
    _error_or_valid(sites, ICO, BOX, r"coincid|duplicate|close")


@pytest.mark.parametrize("gap", [1e-13, 1e-11, 1e-9, 1e-7])
def test_site_nearly_on_the_boundary(gap):
    sites = np.vstack([GOOD, [[gap, 0.5, 0.5]]])
    _error_or_valid(sites, ICO, BOX, r"boundary|outside|close")


def test_sites_given_as_lists_and_ints():
    # array-likes are accepted (converted to float64)
    d = sv.voronoi([[0, 0, 0], [1, 1, 1]], ICO, sv.Box([-1, -1, -1], [2, 2, 2]))
    naive.check_diagram(d, np.array([[0, 0, 0], [1, 1, 1]], float), ICO, sv.Box([-1, -1, -1], [2, 2, 2]))


# ---------------------------------------------------------------- magnitudes


@pytest.mark.parametrize("make", [
    lambda: sv.voronoi([[5e300] * 3], ICO, sv.Box([0.0] * 3, [1e301] * 3)),
    lambda: sv.Box([-1e60, 0.0, 0.0], [1.0, 1.0, 1.0]),
    lambda: sv.Domain(BOX.vertices * 1e200, BOX.faces),
    lambda: sv.Metric(ICO.vertices * 1e301, ICO.faces),
])
def test_coordinates_too_large_to_square(make):
    # areas and volumes of lengths near 1e301 overflow to inf (and the hull test fails from 1e80): named, not
    # a RuntimeWarning followed by an OverflowError or a Qhull error
    with np.errstate(all="raise"):
        with pytest.raises(ValueError, match=r"MAX_COORDINATE"):
            make()


@pytest.mark.parametrize("far", [1e301, -1e308])
def test_site_far_outside_the_domain(far):
    with np.errstate(all="raise"):  # rejected before any distance to it is computed
        with pytest.raises(ValueError, match="outside"):
            sv.voronoi(np.vstack([GOOD, [[0.5, far, 0.5]]]), ICO, BOX)


def test_large_but_representable_domain():
    sites = GOOD * 1e40
    domain = sv.Box([0.0] * 3, [1e40] * 3)
    with np.errstate(over="raise"):
        d = sv.voronoi(sites, ICO, domain)
    naive.check_diagram(d, sites, ICO, domain)
