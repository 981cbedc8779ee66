"""Assembly kernels against brute force: vertex welding and splitting edges at the vertices on them."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from starvoronoi.diagram._assemble_kernels import (split_edges_at_vertices, split_edges_within_groups,
                                                 surplus_half_edges, weld_points)


def _brute_force_weld(pos, tol):
    """Components of the graph joining every pair of points at most ``tol`` apart (all pairs tested)."""
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    a, b = np.nonzero(np.triu(dist <= tol, k=1))
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(pos), len(pos)))
    return connected_components(graph, directed=False)


@pytest.mark.parametrize("seed", range(12))
def test_weld_matches_all_pairs(seed):
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.uniform(-3, 3)
    tol = scale * 10.0 ** rng.uniform(-10, -4)
    base = rng.random((rng.integers(1, 120), 3)) * scale + rng.uniform(-1e3, 1e3, 3) * scale * (seed % 2)
    copies = rng.integers(1, 6, len(base))
    pts = np.repeat(base, copies, axis=0) + rng.normal(size=(copies.sum(), 3)) * tol * 0.4
    # chains of points just under tol apart (transitive welding) and pairs just over it (kept apart)
    step = rng.normal(size=3)
    step *= 0.9 * tol / np.linalg.norm(step)
    chain = base[0] + np.arange(6)[:, None] * step
    apart = base[-1] + np.array([[0, 0, 0], [1.1 * tol, 0, 0]])
    pts = np.vstack([pts, chain, apart])[rng.permutation(len(pts) + 8)]
    expected_n, expected = _brute_force_weld(pts, tol)
    n, component = weld_points(pts, tol)
    assert n == expected_n
    # same partition, numbered in order of each component's first point
    assert np.array_equal(component, expected)


def test_weld_across_grid_cell_borders():
    # points on both sides of many grid-cell borders (cells are 64 tol wide, from the minimum)
    tol = 1e-6
    lo = np.zeros(3)
    border = 64 * tol * np.arange(1, 40)
    left = np.column_stack([border - 0.3 * tol, border, border])
    right = np.column_stack([border + 0.3 * tol, border + 0.2 * tol, border - 0.1 * tol])
    pts = np.vstack([lo, left, right])
    n, component = weld_points(pts, tol)
    assert n == 1 + len(border)
    assert np.array_equal(component[1:len(border) + 1], component[len(border) + 1:])


def _brute_force_split(pos, he_from, he_to, candidates, tol):
    """Each edge's interior vertices among ``candidates``, in order along the edge."""
    out = []
    for a, b in zip(he_from, he_to):
        ab = pos[b] - pos[a]
        found = []
        for v in candidates:
            if v in (a, b) or ab @ ab == 0:
                continue
            t = (pos[v] - pos[a]) @ ab / (ab @ ab)
            if 0 < t < 1 and np.linalg.norm(pos[v] - pos[a] - t * ab) <= tol:
                found.append((t, v))
        chain = [a] + [v for _, v in sorted(found)] + [b]
        out.extend(zip(chain[:-1], chain[1:]))
    return out


def _grid_segments(rng, n_edges):
    """Points on a coarse lattice, so that many lie exactly (or within rounding) on edges between others."""
    pos = rng.integers(0, 4, (60, 3)).astype(float) * 0.25 + rng.normal(size=(60, 3)) * 1e-13
    pos = np.unique(pos.round(12), axis=0)
    he_from = rng.integers(0, len(pos), n_edges)
    he_to = rng.integers(0, len(pos), n_edges)
    return pos, he_from, he_to


@pytest.mark.parametrize("seed", range(4))
def test_split_edges_at_vertices_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    pos, he_from, he_to = _grid_segments(rng, 200)
    mask = rng.random(len(pos)) < 0.7
    tol = 1e-9
    sf, st, tag = split_edges_at_vertices(pos, he_from, he_to, np.arange(len(he_from)), mask, tol)
    assert len(sf) > len(he_from)  # the case does split edges
    assert list(zip(sf, st)) == _brute_force_split(pos, he_from, he_to, np.flatnonzero(mask), tol)
    assert np.array_equal(np.unique(tag), np.unique(np.arange(len(he_from))))


@pytest.mark.parametrize("seed", range(4))
def test_split_edges_within_groups_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    pos, he_from, he_to = _grid_segments(rng, 300)
    group = np.sort(rng.integers(0, 12, len(he_from)))
    tol = 1e-9
    sf, st, sg = split_edges_within_groups(pos, he_from, he_to, group, tol)
    expected, expected_group = [], []
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        pairs = _brute_force_split(pos, he_from[members], he_to[members], np.unique(he_from[members]), tol)
        expected.extend(pairs)
        expected_group.extend([g] * len(pairs))
    assert len(sf) > len(he_from)
    assert list(zip(sf, st)) == expected
    assert list(sg) == expected_group


@pytest.mark.parametrize("seed", range(4))
def test_opposite_half_edges_cancel_within_groups(seed):
    rng = np.random.default_rng(seed)
    group = np.sort(rng.integers(0, 8, 400))
    he_from = rng.integers(0, 6, 400)
    he_to = (he_from + rng.integers(1, 6, 400)) % 6
    keep = surplus_half_edges(he_from, he_to, group)
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        pairs = list(zip(he_from[members], he_to[members]))
        for k, (u, v) in zip(members, pairs):
            same = [m for m, p in zip(members, pairs) if p == (u, v)]
            surplus = len(same) - min(len(same), pairs.count((v, u)))
            # the first ``surplus`` copies of each directed edge remain
            assert keep[k] == (same.index(k) < surplus)
    assert 0 < keep.sum() < len(keep)
