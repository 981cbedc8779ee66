"""Outer bounds of the cells (``diagram._bounds``): the certificate grid's distance bounds against brute-force
distances, every cone cap against the vertices of diagrams built without caps, and diagrams built with and
without caps against each other."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import config
from starvoronoi.diagram import _bounds, _cells
from starvoronoi.diagram._polytope import polytope_at
from starvoronoi.diagram._status import CellStatus
from starvoronoi.diagram.cells import certificate_grid, site_grid
from starvoronoi.diagram.cones import cone_tables
from starvoronoi.diagram.planes import PlaneIds
from starvoronoi.geometry.shapes import l_shape_domain

from naive import cone_inverses, metric_arrays, star_distance

REFINE = config.CAP_GRID_REFINEMENT


def _random_metrics(rng, n, kind):
    if kind == "convex":
        return [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(n)]
    if kind == "nonconvex":
        return [sv.Metric.octahedron().with_radii(rng.uniform(0.4, 1.6, 6)).rotated(rng.uniform(0, 2 * np.pi, 3))
                for _ in range(n)]
    shapes = [sv.Metric.tetrahedron(), sv.Metric.cube(), sv.Metric.icosahedron(), sv.Metric.subdivided_octahedron()]
    scaled = [m.with_radii(np.full(len(m.vertices), rng.uniform(0.7, 1.3))) for m in shapes]
    return [scaled[k % 4].rotated(rng.uniform(0, 2 * np.pi, 3)) for k in range(n)]


def _setup(sites, metrics, lo, hi):
    cones = cone_tables(metrics)
    grid = site_grid(sites, np.asarray(lo, float), np.asarray(hi, float))
    upper, nearest = certificate_grid(sites, cones, grid, REFINE)
    return cones, grid, upper, nearest


def _caps(i, sites, cones, grid, upper, nearest):
    return _bounds.cone_caps(i, sites, cones.cone_offset, cones.grad, cones.site_convex, cones.site_rmax,
                             *grid[:3], REFINE, upper, nearest, float(upper.max()), config.MAX_CAP_BOXES)


@pytest.mark.parametrize("kind", ["convex", "nonconvex", "mixed"])
def test_box_upper_bounds_hold_at_sampled_points(kind):
    rng = np.random.default_rng(3)
    sites = rng.random((40, 3))
    metrics = _random_metrics(rng, 40, kind)
    cones, grid, upper, nearest = _setup(sites, metrics, [0, 0, 0], [1, 1, 1])
    origin, spacing, dims = grid[0], grid[1], grid[2]
    fdims = dims * REFINE
    h = spacing / REFINE
    assert np.all(nearest >= 0) and np.all(np.isfinite(upper))
    for box in rng.choice(len(upper), 150, replace=False):
        a, rest = divmod(box, fdims[1] * fdims[2])
        b, c = divmod(rest, fdims[2])
        lo = origin + np.array([a, b, c]) * h
        corners = lo + h * np.array([[(v >> d) & 1 for d in range(3)] for v in range(8)])
        points = np.vstack([corners, lo + h * rng.random((60, 3))])
        k = nearest[box]
        d = star_distance(points, sites[k], *metric_arrays(metrics[k]))
        assert d.max() <= upper[box] * (1 + 1e-12)


def _cone_values(points, site, metric):
    """``(p, F)`` cone function values ``g_f . (p - s)`` and whether ``p`` lies in each cone (naive)."""
    mv, mf = metric_arrays(metric)
    w = np.einsum("fij,pj->pfi", cone_inverses(mv, mf), points - site)
    inside = np.all(w >= -1e-9 * np.abs(w).sum(axis=2, keepdims=True), axis=2)
    return w.sum(axis=2), inside


@pytest.mark.parametrize("kind, seed, n", [("convex", 0, 60), ("nonconvex", 1, 30), ("mixed", 2, 40),
                                           ("convex", 3, 3), ("nonconvex", 4, 2)])
def test_caps_bound_every_vertex_of_the_uncapped_cells(kind, seed, n, monkeypatch):
    rng = np.random.default_rng(seed)
    sites = rng.uniform(0.02, 0.98, (n, 3))
    metrics = _random_metrics(rng, n, kind)
    cones, grid, upper, nearest = _setup(sites, metrics, [0, 0, 0], [1, 1, 1])
    all_caps = [_caps(i, sites, cones, grid, upper, nearest) for i in range(n)]
    assert sum(np.isfinite(caps).sum() for caps in all_caps) > 0
    monkeypatch.setattr(config, "MAX_CAP_BOXES", 0)  # no caps: the cells as before them
    d = sv.voronoi(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))
    for i, caps in enumerate(all_caps):
        points = d.vertices[np.unique(d.cell_surface(i))]
        value, inside = _cone_values(points, sites[i], metrics[i])
        # strictly below: the margin keeps every cap away from the cell
        assert np.all(np.where(inside, value, -np.inf) < caps[None, :])


def test_a_cap_below_the_cell_is_reported():
    rng = np.random.default_rng(5)
    sites = rng.random((30, 3))
    metrics = _random_metrics(rng, 30, "convex")
    cones, grid, upper, nearest = _setup(sites, metrics, [0, 0, 0], [1, 1, 1])
    ids = PlaneIds(6, len(cones.sep_site), int(cones.cone_offset[-1]))
    args = (0, sites, cones.site_convex, cones.cone_offset, cones.grad, cones.sep_normal, cones.sep_id,
            cones.site_rmax, float(cones.site_rmax.max()), *grid, np.zeros(3), np.ones(3),
            np.arange(6, dtype=np.int64), 6, ids.n_separators, ids.n_cones, 20, 1e-11, 200_000)
    caps = _caps(0, sites, cones, grid, upper, nearest)
    pieces, n_pieces, status = _cells.cell_pieces(*args, caps)
    assert status == CellStatus.DONE
    top = np.zeros(20)
    for p in range(n_pieces):
        pos, f = polytope_at(pieces, p)[0], pieces[6][p, 0]
        top[f] = max(top[f], np.max((pos - sites[0]) @ cones.grad[f]))
    reached = int(np.argmax(top))
    tight = caps.copy()
    tight[reached] = 0.5 * top[reached]
    assert _cells.cell_pieces(*args, tight)[2] == CellStatus.CAP_TOUCHED


def test_a_cell_with_more_pieces_than_allowed_is_reported():
    rng = np.random.default_rng(5)
    sites = rng.random((30, 3))
    metrics = _random_metrics(rng, 30, "convex")
    cones, grid, _, _ = _setup(sites, metrics, [0, 0, 0], [1, 1, 1])
    ids = PlaneIds(6, len(cones.sep_site), int(cones.cone_offset[-1]))

    def pieces(max_pieces):
        return _cells.cell_pieces(
            0, sites, cones.site_convex, cones.cone_offset, cones.grad, cones.sep_normal, cones.sep_id,
            cones.site_rmax, float(cones.site_rmax.max()), *grid, np.zeros(3), np.ones(3),
            np.arange(6, dtype=np.int64), 6, ids.n_separators, ids.n_cones, 20, 1e-11, max_pieces, np.full(20, np.inf))

    _, n_pieces, status = pieces(200_000)
    assert status == CellStatus.DONE and n_pieces > 2
    # the last piece found had the others finished beside it: one fewer allowed is too few
    assert pieces(n_pieces - 1)[2] == CellStatus.TOO_MANY_PIECES
    assert pieces(1)[2] == CellStatus.TOO_MANY_PIECES


def _summary(d):
    """Per interface (pair of sites) and boundary part (site): area and rounded vertex set."""
    out = {}
    for key, tri in [(tuple(p), d.interfaces[(d.interface_sites == p).all(axis=1)])
                     for p in np.unique(d.interface_sites, axis=0)] + \
                    [(int(c), d.boundary[d.boundary_sites == c]) for c in np.unique(d.boundary_sites)]:
        corners = d.vertices[tri]
        area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                                    axis=1).sum()
        out[key] = (area, frozenset(map(tuple, np.round(d.vertices[np.unique(tri)] * 1e8).astype(np.int64))))
    return out


@pytest.mark.parametrize("case", ["convex", "nonconvex", "lshape"])
def test_diagrams_with_and_without_caps_agree(case, monkeypatch):
    rng = np.random.default_rng(7)
    if case == "lshape":
        domain = l_shape_domain(1.0)
        sites = rng.random((400, 3))
        sites = sites[domain.contains(sites) & (domain.distance_to_boundary(sites) > 1e-3)][:50]
        metrics = _random_metrics(rng, len(sites), "mixed")
    else:
        domain = sv.Box([0, 0, 0], [1, 1, 1])
        sites = rng.random((50, 3))
        metrics = _random_metrics(rng, 50, case)
    capped = _summary(sv.voronoi(sites, metrics, domain))
    monkeypatch.setattr(config, "MAX_CAP_BOXES", 0)
    uncapped = _summary(sv.voronoi(sites, metrics, domain))
    assert capped.keys() == uncapped.keys()
    for key, (area, verts) in uncapped.items():
        assert capped[key][0] == pytest.approx(area, rel=1e-9, abs=1e-15)
        assert capped[key][1] == verts


def test_cells_whose_caps_are_too_tight_are_built_again_without(monkeypatch):
    rng = np.random.default_rng(8)
    domain = sv.Box([0, 0, 0], [1, 1, 1])
    sites = rng.random((30, 3))
    metrics = _random_metrics(rng, 30, "convex")
    reference = _summary(sv.voronoi(sites, metrics, domain))
    cone_caps = _bounds.cone_caps
    monkeypatch.setattr(_bounds, "cone_caps", lambda *args: 0.3 * cone_caps(*args))
    tight = _summary(sv.voronoi(sites, metrics, domain))
    assert tight.keys() == reference.keys()
    for key, (area, verts) in reference.items():
        assert tight[key][0] == pytest.approx(area, rel=1e-9, abs=1e-15)
        assert tight[key][1] == verts
