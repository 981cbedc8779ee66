"""Property-based runs of the construction: every random diagram passes every oracle.

Random sites (5–30) kept 1e-3 from the boundary and from each other, random
rotations, random per-vertex radii in [0.4, 1.6] (non-convex metrics), mixed
library shapes, box domains and a non-convex L-shaped domain.
"""

import os
import sys

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import starvoronoi as sv
from starvoronoi.geometry.shapes import l_shape_domain

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

MARGIN = 1e-3
SEPARATION = 1e-3

# Shrinking a failure of a whole-diagram property can take many minutes: CI
# reports the failing example unshrunk (it runs derandomized, so it reproduces).
_PHASES = [Phase.explicit, Phase.reuse, Phase.generate] + ([] if os.environ.get("CI") else [Phase.shrink])

SETTINGS = settings(
    max_examples=20,
    deadline=None,
    phases=_PHASES,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)

SHAPES = ["tetrahedron", "octahedron", "cube", "icosahedron", "subdivided_octahedron"]

# fewer samples than the fixed-case tests: many examples, each must stay quick
CHECK = dict(samples_per_triangle=1, max_sample_points=6000, n_winding_points=150, max_orientation_triangles=1500)


def l_shape():
    return l_shape_domain(1.0)


def in_l_shape(p, margin):
    """Inside [0,1]^3 minus x, y > 1/2, at least ``margin`` (Euclidean) from its surface."""
    inside_cube = np.all((p >= margin) & (p <= 1 - margin), axis=1)
    # distance to the removed quarter (x >= 1/2, y >= 1/2), in the xy-plane
    dx = np.maximum(0.5 - p[:, 0], 0.0)
    dy = np.maximum(0.5 - p[:, 1], 0.0)
    return inside_cube & (np.hypot(dx, dy) >= margin)


def well_separated(sites):
    if len(sites) < 2:
        return True
    d = np.linalg.norm(sites[:, None, :] - sites[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d.min() >= SEPARATION


unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)
angle = st.floats(0.0, 2 * np.pi, allow_nan=False, allow_infinity=False)
euler = st.tuples(angle, angle, angle)


@st.composite
def box_sites(draw, lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0), min_n=5, max_n=30):
    n = draw(st.integers(min_n, max_n))
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    u = np.array(draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n)))
    sites = lo + MARGIN + u * (hi - lo - 2 * MARGIN)
    assume(well_separated(sites))
    return sites


@st.composite
def l_sites(draw):
    n = draw(st.integers(8, 30))
    u = np.array(draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n)))
    sites = u[in_l_shape(u, MARGIN)]
    assume(len(sites) >= 5 and well_separated(sites))
    return sites


def radii_for(m):
    return st.lists(st.floats(0.4, 1.6), min_size=len(m.vertices), max_size=len(m.vertices))


def run(sites, metrics, domain):
    # no full-dimensional ties (a diagram exists): generic inputs always pass,
    # shrunk examples with unrotated metrics and aligned sites may not
    assume(not naive.may_tie_on_regions(sites, metrics))
    d = sv.voronoi(sites, metrics, domain)
    naive.check_diagram(d, sites, metrics, domain, **CHECK)


@SETTINGS
@given(sites=box_sites(), e=euler)
def test_random_sites_one_rotated_icosahedron(sites, e):
    run(sites, sv.Metric.icosahedron().rotated(e), sv.Box([0, 0, 0], [1, 1, 1]))


@SETTINGS
@given(data=st.data(), sites=box_sites())
def test_random_rotations_per_site(data, sites):
    metrics = [sv.Metric.icosahedron().rotated(data.draw(euler)) for _ in sites]
    run(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))


@SETTINGS
@given(data=st.data(), sites=box_sites(max_n=20))
def test_random_radii_nonconvex_icosahedra(data, sites):
    ico = sv.Metric.icosahedron()
    metrics = [ico.with_radii(data.draw(radii_for(ico))).rotated(data.draw(euler)) for _ in sites]
    run(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))


@SETTINGS
@given(data=st.data(), sites=box_sites(max_n=20))
def test_mixed_metric_shapes(data, sites):
    metrics = []
    for _ in sites:
        m = getattr(sv.Metric, data.draw(st.sampled_from(SHAPES)))()
        if data.draw(st.booleans()):
            m = m.with_radii(data.draw(radii_for(m)))
        metrics.append(m.rotated(data.draw(euler)))
    run(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))


@SETTINGS
@given(
    data=st.data(),
    lo=st.tuples(*[st.floats(-2, 2)] * 3),
    ext=st.tuples(*[st.floats(0.2, 3.0)] * 3),
)
def test_random_boxes(data, lo, ext):
    lo = np.array(lo)
    hi = lo + np.array(ext)
    sites = data.draw(box_sites(lo, hi, max_n=20))
    shape = data.draw(st.sampled_from(SHAPES))
    m = getattr(sv.Metric, shape)().rotated(data.draw(euler))
    # metric size comparable to the box or not: both must work
    scale = data.draw(st.sampled_from([0.05, 1.0, 20.0]))
    m = m.with_radii(scale * np.linalg.norm(m.vertices, axis=1))
    run(sites, m, sv.Box(lo, hi))


@SETTINGS
@given(data=st.data(), sites=l_sites())
def test_l_shaped_domain(data, sites):
    ico = sv.Metric.icosahedron()
    nonconvex = data.draw(st.booleans())
    metrics = []
    for _ in sites:
        m = ico.with_radii(data.draw(radii_for(ico))) if nonconvex else ico
        metrics.append(m.rotated(data.draw(euler)))
    run(sites, metrics, l_shape())


@SETTINGS
@given(sites=box_sites(max_n=15), e=euler, t=st.floats(0.1, 10.0), shift=st.tuples(*[st.floats(-5, 5)] * 3))
def test_similarity_invariance(sites, e, t, shift):
    # scaling every metric by the same factor leaves the diagram unchanged;
    # translating and scaling the whole scene moves and scales it (volumes x s^3)
    box = sv.Box([0, 0, 0], [1, 1, 1])
    m = sv.Metric.icosahedron().rotated(e)
    assume(not naive.may_tie_on_regions(sites, m))
    d1 = sv.voronoi(sites, m, box)
    v1 = naive.cell_volumes(d1, len(sites))
    d2 = sv.voronoi(sites, m.with_radii(t * np.linalg.norm(m.vertices, axis=1)), box)
    np.testing.assert_allclose(naive.cell_volumes(d2, len(sites)), v1, rtol=1e-8, atol=1e-14)
    s = 3.0
    shift = np.array(shift)
    d3 = sv.voronoi(s * sites + shift, m, sv.Box(shift, shift + s))
    naive.check_diagram(d3, s * sites + shift, m, sv.Box(shift, shift + s), **CHECK)
    np.testing.assert_allclose(naive.cell_volumes(d3, len(sites)), s**3 * v1, rtol=1e-8, atol=1e-14)
