"""Never a silently broken diagram: the surface checks every diagram gets, the warning for sites near a
degenerate configuration, and ``snap_sites``, which moves such sites onto a grid where the ties are exact."""

import itertools
import os
import sys
import warnings

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.diagram.defects import surface_defects

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

UNIT_BOX = sv.Box([0, 0, 0], [1, 1, 1])


def lattice(kind, k):
    """SC, BCC or FCC sites, k cells per side of the unit box."""
    g = (np.arange(k) + 0.5) / k
    sc = np.array(list(itertools.product(g, repeat=3)))
    h = 0.5 / k
    shifts = {"sc": [], "bcc": [[h, h, h]], "fcc": [[h, h, 0], [h, 0, h], [0, h, h]]}[kind]
    extra = [sc + s for s in shifts]
    return np.vstack([sc] + [e[(e < 1).all(axis=1)] for e in extra])


def jittered(kind, k, jitter, seed):
    rng = np.random.default_rng(seed)
    unit = lattice(kind, k)
    return unit + jitter / k * rng.uniform(-1, 1, unit.shape)


def defects_of(d):
    return surface_defects(d.vertices, d.interfaces, d.interface_sites, d.boundary, d.boundary_sites)


@pytest.fixture(scope="module")
def random_diagram():
    rng = np.random.default_rng(5)
    sites = rng.uniform(0.05, 0.95, (40, 3))
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in sites]
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        return sv.voronoi(sites, metrics, UNIT_BOX)


def test_a_valid_diagram_has_no_defects(random_diagram):
    assert defects_of(random_diagram) == []


def test_a_missing_interface_triangle_opens_both_cells(random_diagram):
    d = random_diagram
    problems = surface_defects(d.vertices, d.interfaces[1:], d.interface_sites[1:], d.boundary,
                               d.boundary_sites)
    # three edges, each left unbalanced in the two cells the triangle separated
    assert problems == ["6 open cell edge(s)"]


def test_a_missing_boundary_triangle_opens_its_cell(random_diagram):
    d = random_diagram
    problems = surface_defects(d.vertices, d.interfaces, d.interface_sites, d.boundary[1:],
                               d.boundary_sites[1:])
    assert problems == ["3 open cell edge(s)"]


def test_a_reversed_triangle_is_an_open_surface(random_diagram):
    d = random_diagram
    interfaces = d.interfaces.copy()
    interfaces[7] = interfaces[7, ::-1]
    assert surface_defects(d.vertices, interfaces, d.interface_sites, d.boundary, d.boundary_sites) \
        == ["6 open cell edge(s)"]


def test_a_triangle_stored_twice_is_reported(random_diagram):
    d = random_diagram
    # the triangle again, once each way: every surface still balances
    t = d.interfaces[0]
    interfaces = np.vstack([d.interfaces, t[::-1], t])
    sites = np.vstack([d.interface_sites, d.interface_sites[:1], d.interface_sites[:1]])
    assert surface_defects(d.vertices, interfaces, sites, d.boundary, d.boundary_sites) \
        == ["3 triangle(s) stored more than once"]


def test_a_flat_triangle_is_reported(random_diagram):
    d = random_diagram
    a, b = d.interfaces[0, :2]
    vertices = np.vstack([d.vertices, 0.5 * (d.vertices[a] + d.vertices[b])])
    m = len(vertices) - 1
    # a sliver folded back on itself along the edge a-b: both cells' surfaces still balance
    interfaces = np.vstack([d.interfaces, [[a, b, m], [b, a, m]]])
    sites = np.vstack([d.interface_sites, d.interface_sites[:1], d.interface_sites[:1]])
    assert surface_defects(vertices, interfaces, sites, d.boundary, d.boundary_sites) \
        == ["2 triangle(s) stored more than once", "2 flat triangle(s)"]


# Jittered lattices: features far below the diagram's size but above the tolerances. k = 2 lattices with
# four metrics at jitters 1e-9 (the failure band) and 1e-7 (partly resolved).
NEAR_LATTICES = [(kind, shape, jitter) for kind in ("sc", "bcc", "fcc")
                 for shape in ("octahedron", "cube", "icosahedron", "subdivided_octahedron")
                 for jitter in (1e-9, 1e-7)]


@pytest.mark.parametrize("kind, shape, jitter", NEAR_LATTICES)
def test_a_diagram_is_valid_or_its_defects_are_reported(kind, shape, jitter):
    sites = jittered(kind, 2, jitter, seed=len(kind) + len(shape))
    metric = getattr(sv.Metric, shape)()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = sv.voronoi(sites, metric, UNIT_BOX)
    warned = [w for w in caught if issubclass(w.category, sv.DiagramDefectWarning)]
    problems = defects_of(d)
    assert bool(warned) == bool(problems)
    if warned:
        message = str(warned[0].message)
        assert "snap_sites" in message and problems[0] in message
    else:
        # what the check promises, by the independent oracles: closed, oriented cells, no repeated or
        # collinear triangle (a vertex within the weld distance of another triangle's edge, a T-junction
        # without an open edge, is not looked for: see the module docstring of diagram.defects)
        case = naive.Case(d, sites, metric, UNIT_BOX)
        naive.check_structure(case)
        naive.check_closed_cells(case)


@pytest.mark.parametrize("kind, shape, k", [(kind, shape, k) for kind in ("sc", "bcc", "fcc")
                                             for shape in ("tetrahedron", "octahedron", "cube", "icosahedron",
                                                           "subdivided_octahedron")
                                             for k in (2, 3)])
def test_snapped_sites_give_a_valid_diagram(kind, shape, k):
    # (jitters of 1e-9 and 1e-7 snap to the same sites)
    sites = sv.snap_sites(jittered(kind, k, 1e-7, seed=len(kind) + len(shape)), UNIT_BOX)
    metric = getattr(sv.Metric, shape)()
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        d = sv.voronoi(sites, metric, UNIT_BOX)
    naive.check_diagram(d, sites, metric, UNIT_BOX)


@pytest.mark.parametrize("k", [3, 4])
def test_snapping_a_jittered_lattice_gives_the_snapped_lattice(k):
    box = sv.Box([-0.3, 0.2, 1.0], [0.7, 2.2, 1.5])
    lo, hi = (np.asarray(b) for b in box.bounds)
    exact = lo + lattice("fcc", k) * (hi - lo)
    rng = np.random.default_rng(k)
    near = exact + 1e-9 * (hi - lo) * rng.uniform(-1, 1, exact.shape)
    snapped = sv.snap_sites(near, box)
    np.testing.assert_array_equal(snapped, sv.snap_sites(exact, box))
    # on the grid of 2**16 steps per side, and moved by at most half a step
    steps = (snapped - lo) / (hi - lo) * 2 ** 16
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.all(np.abs(snapped - near) <= 0.5 * (hi - lo) / 2 ** 16 * (1 + 1e-9))


def test_snap_sites_rejects_bad_arguments():
    with pytest.raises(ValueError, match="bits must be an integer from 4 to 40"):
        sv.snap_sites(np.full((2, 3), 0.5), UNIT_BOX, bits=2)
    with pytest.raises(ValueError, match="bits must be an integer"):
        sv.snap_sites(np.full((2, 3), 0.5), UNIT_BOX, bits=16.0)
    with pytest.raises(ValueError, match=r"sites must have shape \(n, 3\)"):
        sv.snap_sites(np.full((2, 2), 0.5), UNIT_BOX)
    with pytest.raises(ValueError, match="sites contain NaN or infinite coordinates"):
        sv.snap_sites([[0.5, 0.5, 0.5], [0.2, np.nan, 0.3]], UNIT_BOX)
    with pytest.raises(ValueError, match=r"site 1 at \[0.2, 1.5, 0.3\] lies outside the domain's bounding box"):
        sv.snap_sites([[0.5, 0.5, 0.5], [0.2, 1.5, 0.3]], UNIT_BOX)
    with pytest.raises(ValueError, match=r"sites must be an \(n, 3\) array of numbers"):
        sv.snap_sites([[0.5, 0.5, 0.5], [0.2, 0.3]], UNIT_BOX)
