"""Assembly kernels against brute force: vertex welding, splitting edges at the vertices on them, untangling
loops and resolving repeated triangles."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from starvoronoi.diagram._assemble_kernels import (repeated_triangles, split_edges_within_groups,
                                                 surplus_half_edges, untangle_loops, weld_points)
from starvoronoi.diagram.assemble import _resolve_repeated_triangles, split_edges_at_vertices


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


def test_split_edges_at_vertices_in_ranges_matches_brute_force(monkeypatch):
    from starvoronoi.diagram import assemble

    rng = np.random.default_rng(9)
    pos, he_from, he_to = _grid_segments(rng, 200)
    mask = rng.random(len(pos)) < 0.7
    ranges = assemble.item_ranges
    monkeypatch.setattr(assemble, "item_ranges", lambda n, size: ranges(n, 10))
    monkeypatch.setattr("os.cpu_count", lambda: 4)  # several ranges even on a machine of one core
    assert len(assemble.item_ranges(len(he_from), 0)) > 2
    sf, st, tag = split_edges_at_vertices(pos, he_from, he_to, np.arange(len(he_from)), mask, 1e-9)
    assert list(zip(sf, st)) == _brute_force_split(pos, he_from, he_to, np.flatnonzero(mask), 1e-9)
    assert np.array_equal(tag, np.sort(tag))  # sub-edges in input order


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


def _net_half_edges(loops):
    """``count(a -> b) - count(b -> a)`` per vertex pair with ``a < b``, over closed loops."""
    net = {}
    for ring in loops:
        for a, b in zip(ring, list(ring[1:]) + [ring[0]]):
            if a != b:
                key, step = ((a, b), 1) if a < b else ((b, a), -1)
                net[key] = net.get(key, 0) + step
    return {k: v for k, v in net.items() if v}


@pytest.mark.parametrize("seed", range(6))
def test_untangled_loops_are_simple_and_keep_their_half_edges(seed):
    # loops through a vertex twice (pinches), back and forth along an edge (spikes), repeated vertices
    rng = np.random.default_rng(seed)
    loops = [[0, 1, 2, 3], [4, 5, 6, 5, 7], [8, 9, 10, 8, 11, 12], [13, 14, 15, 16, 14, 17, 13, 18],
             [19, 19, 20, 21], [22, 23, 22], [24, 25, 26, 27, 26]]
    loops += [list(rng.integers(30, 38, rng.integers(3, 12))) for _ in range(30)]
    start = np.cumsum([0] + [len(lp) for lp in loops]).astype(np.int64)
    out_start, out_vertex, origin = untangle_loops(start, np.concatenate(loops).astype(np.int64), 40)
    parts = [list(out_vertex[s:e]) for s, e in zip(out_start[:-1], out_start[1:])]
    for ring in parts:
        assert len(ring) >= 3 and len(set(ring)) == len(ring)
    for k, ring in enumerate(loops):
        assert _net_half_edges([p for p, o in zip(parts, origin) if o == k]) == _net_half_edges([ring])
    assert [p for p, o in zip(parts, origin) if o == 0] == [[0, 1, 2, 3]]  # a simple loop is kept as it is
    assert sorted(map(sorted, (p for p, o in zip(parts, origin) if o == 2))) == [[8, 9, 10], [8, 11, 12]]
    assert not any(o == 5 for o in origin)  # a lone spike vanishes


def _coverage(triangles, groups, group_key):
    """Net oriented coverage of each vertex triple per side (cell, or -1 for outside the domain)."""
    net = {}
    for tri, g in zip(triangles.tolist(), groups.tolist()):
        cell, kind, other = group_key[g][:3]
        base = tuple(sorted(tri))
        sign = 1 if tuple(tri) in {base, base[1:] + base[:1], base[2:] + base[:2]} else -1
        for side, s in ((cell, sign), (other if kind == 0 else -1, -sign)):
            net[(base, side)] = net.get((base, side), 0) + s
    return {k: v for k, v in net.items() if v}


def test_a_fin_of_no_volume_becomes_the_face_between_its_neighbours():
    # rows (cell, kind, other, cone, other_cone, plane); kind 0 an interface, 1 the boundary
    group_key = np.array([[0, 0, 1, 5, 7, 100], [0, 0, 2, 6, 9, 101], [0, 1, -1, -1, -1, 3], [1, 0, 2, 8, 9, 102],
                          [2, 1, -1, -1, -1, 3]])
    triangles = np.array([[0, 1, 2], [2, 1, 0],  # cell 0 back to back between cells 1 and 2
                          [3, 4, 5], [5, 4, 3],  # cell 0 back to back between cell 1 and the outside
                          [6, 7, 8], [8, 7, 6],  # cell 0 folded against itself (both sides cell 1)
                          [9, 10, 11]])  # an ordinary triangle of cells 1 | 2
    groups = np.array([0, 1, 0, 2, 0, 0, 3])
    tris, grp, key = _resolve_repeated_triangles(triangles, groups, group_key)
    assert _coverage(tris, grp, key) == _coverage(triangles, groups, group_key)  # every cell stays closed
    assert len(np.unique(np.sort(tris, axis=1), axis=0)) == len(tris) == 3  # each place once; the fold is gone
    rows = {tuple(sorted(t)): tuple(key[g][:3]) for t, g in zip(tris.tolist(), grp.tolist())}
    assert rows[(0, 1, 2)] == (1, 0, 2)  # now the interface 1 | 2
    assert rows[(3, 4, 5)] == (1, 1, -1) and key[grp[np.flatnonzero(np.sort(tris, axis=1)[:, 0] == 3)[0]]][5] == 3
    assert rows[(9, 10, 11)] == (1, 0, 2)


def test_repeated_triangles_match_sorting():
    rng = np.random.default_rng(3)
    triangles = rng.integers(0, 30, (4000, 3))
    triangles = triangles[(triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2])
                          & (triangles[:, 0] != triangles[:, 2])]
    _, inverse, counts = np.unique(np.sort(triangles, axis=1), axis=0, return_inverse=True, return_counts=True)
    expected = counts[inverse.ravel()] > 1
    assert 0 < expected.sum() < len(triangles)
    assert np.array_equal(repeated_triangles(triangles), expected)
