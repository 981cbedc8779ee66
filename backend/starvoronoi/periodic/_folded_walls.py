"""Walls that merging folded onto a cell plane, made to share their corners.

Merging puts points within its tolerance of a cell plane onto it. Where a cell is that thin over a plane,
both of its walls fold onto the plane, each triangulated its own way (through its own crossing line
with the plane, from a fold along a shared edge), so they overlap without sharing corners, and
:func:`._quotient.merge_stacked` (which joins triangles with the same corners) would leave two walls on
one place. :func:`conform_in_planes` refines the triangles lying in each cell plane to their common
overlay: at a vertex strictly inside a triangle (1 -> 3), at a vertex on an edge, and at a point where
two edges cross (a new vertex). Then the overlap is stacked triangles, which ``merge_stacked`` makes one
wall. In an exact (unmerged) shell no vertex lies inside another triangle or on another edge and no
edges cross, so nothing changes.

A crossing's derivative is the chain rule of the two lines' intersection through the derivatives of its
four ends (exact for the current combinatorics), recorded like every other class's in ``weights``.
"""

from dataclasses import replace

import numpy as np
from scipy.sparse import csr_matrix, vstack
from scipy.spatial import cKDTree

from ._quotient import MERGED, edge_keys, overlap_count, split_edges_at, unique_rows, wrapped

MAX_PASSES = 50
"""Refinement passes before :func:`conform_in_planes` stops (each pass splits every triangle at most
once; a fold needs a few); an overlap left then is counted and refused by the shell's final check."""


def conform_in_planes(mesh, tol, near):
    """Refine the triangles lying in cell planes to their common overlay (module notes); ``tol`` (m) is
    the distance below which points are one, ``near`` (m, the merge tolerance) the distance within which a
    vertex is put onto an edge (as a cap's vertex is), so that no crossing lands next to a vertex. Counts
    the splits in ``mesh.stats["plane_splits"]``."""
    splits = 0
    for _ in range(MAX_PASSES):
        t, c, s = _vertices_inside(mesh, tol)
        if len(t):
            _split_triangles_at(mesh, t, c, s)
            splits += len(t)
            continue
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        uniq, inverse, _ = unique_rows(keys.reshape(-1, 5))
        inverse = inverse.reshape(-1, 3)
        planes = _in_plane_edges(mesh, uniq, inverse, tol)
        point_class, point_shift = _vertices_on_edges(mesh, uniq, planes, inverse, tol, near)
        if not np.any(point_class >= 0):
            point_class, point_shift = _crossings(mesh, uniq, planes, inverse, near)
        if not np.any(point_class >= 0):
            break
        split_edges_at(mesh, inverse, a_low, point_class, point_shift)
        splits += int(np.sum(point_class >= 0))
    mesh.stats["plane_splits"] = mesh.stats.get("plane_splits", 0) + splits
    return mesh


def overlap_in_planes(mesh, tol):
    """Whether triangles lying in cell planes overlap (:func:`._quotient.overlap_count` of those alone)."""
    tris = np.unique(np.concatenate([_in_plane_triangles(mesh, k, tol) for k in range(3)]))
    return overlap_count(replace(mesh, tri_class=mesh.tri_class[tris], tri_shift=mesh.tri_shift[tris],
                                 tri_group=mesh.tri_group[tris]), tol) > 0 if len(tris) > 1 else False


def _in_plane_triangles(mesh, k, tol):
    """Triangles lying in a cell plane normal to axis ``k`` (all corners on it, in one frame), but not flat
    ones (height within ``tol``: their corners are on a line, and splitting them at each other's corners
    would go round in circles)."""
    in_plane = np.flatnonzero(np.all(mesh.on_plane[mesh.tri_class, k], axis=1)
                              & np.all(mesh.tri_shift[:, :, k] == mesh.tri_shift[:, :1, k], axis=1))
    corners = mesh.corners()[in_plane]
    e = corners[:, [1, 2, 0]] - corners
    twice_area = np.linalg.norm(np.cross(e[:, 0], e[:, 1]), axis=1)
    return in_plane[twice_area > tol * np.linalg.norm(e, axis=2).max(axis=1)]


def _axes(k):
    return [i for i in range(3) if i != k]


def _vertices_inside(mesh, tol):
    """Triangles in a cell plane with a vertex on that plane strictly inside (farther than ``tol`` from
    every edge): each such triangle once (with its deepest vertex), the vertex's class and its shift in
    the triangle's frame; arrays ``(m,)``, ``(m,)``, ``(m, 3)``."""
    a, lo = mesh.size, mesh.lo
    corners = mesh.corners()
    found = []
    for k in range(3):
        axes = _axes(k)
        tris = _in_plane_triangles(mesh, k, tol)
        verts = np.flatnonzero(mesh.on_plane[:, k])
        if len(tris) == 0:
            continue
        flat = corners[tris][:, :, axes]  # (m, 3, 2)
        centre = flat.mean(axis=1)
        reach = np.linalg.norm(flat - centre[:, None], axis=2).max(axis=1)
        point = mesh.position[verts][:, axes]
        ti, vi, offset = _near(point, centre, reach + tol, lo, a)
        depth = _edge_distances(flat[ti], point[vi] + a * offset).min(axis=1)
        inside = depth > tol
        shift = np.zeros((int(inside.sum()), 3), dtype=np.int64)
        shift[:, axes] = offset[inside]
        shift[:, k] = mesh.tri_shift[tris[ti[inside]], 0, k]
        found.append((tris[ti[inside]], verts[vi[inside]], shift, depth[inside]))
    if not found:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64)
    t, c, s, d = (np.concatenate(x) for x in zip(*found))
    order = np.lexsort((-d, t))  # per triangle, the deepest vertex first
    first = np.ones(len(order), dtype=bool)
    first[1:] = t[order[1:]] != t[order[:-1]]
    pick = order[first]
    return t[pick], c[pick], s[pick]


def _near(points, centres, radius, lo, a):
    """Pairs ``(centre i, point j)`` with point ``j`` (periodically) within ``radius[i]`` of centre
    ``i``, and the lattice offset ``(m, 2)`` of the image of point ``j`` nearest centre ``i``."""
    tree = cKDTree(wrapped(points, lo, a), boxsize=a)
    near = tree.query_ball_point(wrapped(centres, lo, a), radius)
    i = np.repeat(np.arange(len(centres)), [len(n) for n in near]).astype(np.int64)
    j = np.concatenate([np.asarray(n, dtype=np.int64) for n in near] + [np.zeros(0, dtype=np.int64)])
    offset = np.round((centres[i] - points[j]) / a).astype(np.int64)
    return i, j, offset


def _edge_distances(triangles, points):
    """``(m, 3)`` signed distances of 2D ``points (m, 2)`` from the edges ``j -> j + 1`` of 2D
    ``triangles (m, 3, 2)``, positive inside (either winding)."""
    e = triangles[:, [1, 2, 0]] - triangles
    r = points[:, None] - triangles
    cross = e[..., 0] * r[..., 1] - e[..., 1] * r[..., 0]
    orientation = np.sign(e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0])
    return orientation[:, None] * cross / np.maximum(np.linalg.norm(e, axis=2), 1e-300)


def _split_triangles_at(mesh, t, c, s):
    """Split triangles ``t`` at the corners ``(c, s)`` inside them, 1 -> 3, keeping winding and piece."""
    tc, ts = mesh.tri_class[t], mesh.tri_shift[t]
    new_c = [np.column_stack([tc[:, j], tc[:, (j + 1) % 3], c]) for j in range(3)]
    new_s = [np.stack([ts[:, j], ts[:, (j + 1) % 3], s], axis=1) for j in range(3)]
    keep = np.ones(len(mesh.tri_class), dtype=bool)
    keep[t] = False
    mesh.tri_class = np.vstack([mesh.tri_class[keep]] + new_c)
    mesh.tri_shift = np.concatenate([mesh.tri_shift[keep]] + new_s)
    mesh.tri_group = np.concatenate([mesh.tri_group[keep]] + [mesh.tri_group[t]] * 3)


def _in_plane_edges(mesh, uniq, inverse, tol):
    """Per axis ``k``: the edges (of non-zero length) of the triangles lying in the cell plane normal to
    ``k`` and their two ends in 2D (the other two axes), in the frame of the edge's low end:
    ``[(edges, p0, p1), ...]``."""
    out = []
    for k in range(3):
        edges = np.unique(inverse[_in_plane_triangles(mesh, k, tol)])
        axes = _axes(k)
        p0 = mesh.position[uniq[edges, 0]][:, axes]
        p1 = mesh.position[uniq[edges, 1]][:, axes] + mesh.size * uniq[edges][:, 2:][:, axes]
        long = np.linalg.norm(p1 - p0, axis=1) > 0.0  # (an edge of zero length has no interior)
        out.append((edges[long], p0[long], p1[long]))
    return out


def _vertices_on_edges(mesh, uniq, planes, inverse, tol, near):
    """A vertex on each in-plane edge that has one in its interior (within ``near`` of the line, farther
    than ``tol`` from both ends), at most one split edge per triangle: ``(point_class (ne,), -1 for none,
    point_shift (ne, 3))`` relative to the edge's low end."""
    a, lo = mesh.size, mesh.lo
    point_class = np.full(len(uniq), -1, dtype=np.int64)
    point_shift = np.zeros((len(uniq), 3), dtype=np.int64)
    for k, (edges, p0, p1) in enumerate(planes):
        if len(edges) == 0:
            continue
        axes = _axes(k)
        verts = np.flatnonzero(mesh.on_plane[:, k])
        point = mesh.position[verts][:, axes]
        d = p1 - p0
        length = np.linalg.norm(d, axis=1)
        ei, vi, offset = _near(point, 0.5 * (p0 + p1), 0.5 * length + near, lo, a)
        r = point[vi] + a * offset - p0[ei]
        along = np.einsum("ij,ij->i", r, d[ei]) / length[ei]
        off_line = np.abs(d[ei, 0] * r[:, 1] - d[ei, 1] * r[:, 0]) / length[ei]
        on = (off_line <= near) & (along > tol) & (along < length[ei] - tol)
        shift = np.zeros((int(on.sum()), 3), dtype=np.int64)
        shift[:, axes] = offset[on]
        chosen = _one_per_triangle(edges[ei[on]], inverse, len(mesh.tri_class), point_class >= 0)
        point_class[edges[ei[on]][chosen]] = verts[vi[on]][chosen]
        point_shift[edges[ei[on]][chosen]] = shift[chosen]
    return point_class, point_shift


def _one_per_triangle(candidates, inverse, n_triangles, already):
    """Indices into ``candidates`` (edge ids, in order) such that no triangle gets two split edges, nor
    one beside the edges ``already`` (bool over edges) split."""
    taken = np.zeros(n_triangles, dtype=bool)
    taken[np.any(already[inverse], axis=1)] = True
    used = already.copy()
    chosen = []
    for i, e in enumerate(candidates.tolist()):
        tris = np.flatnonzero(np.any(inverse == e, axis=1))
        if used[e] or np.any(taken[tris]):
            continue
        used[e] = True
        taken[tris] = True
        chosen.append(i)
    return np.asarray(chosen, dtype=np.int64)


def _crossings(mesh, uniq, planes, inverse, tol):
    """New vertices where two in-plane edges cross (each end farther than ``tol`` from the other line, else
    :func:`_vertices_on_edges` puts it onto that line),
    at most one per edge and one split edge per triangle: ``(point_class, point_shift)`` as
    :func:`_vertices_on_edges`, the classes appended to ``mesh``."""
    a, lo = mesh.size, mesh.lo
    point_class = np.full(len(uniq), -1, dtype=np.int64)
    point_shift = np.zeros((len(uniq), 3), dtype=np.int64)
    for k, (edges, p0, p1) in enumerate(planes):
        if len(edges) < 2:
            continue
        mid = 0.5 * (p0 + p1)
        half = 0.5 * np.linalg.norm(p1 - p0, axis=1)
        i, j, offset = _near(mid, mid, half + half.max() + tol, lo, a)
        keep = i < j
        i, j, offset = i[keep], j[keep], offset[keep]  # edge j's image next to edge i
        q0, q1 = p0[j] + a * offset, p1[j] + a * offset
        q_sides = np.stack([_side(p0[i], p1[i], q0), _side(p0[i], p1[i], q1)], axis=1)
        p_sides = np.stack([_side(q0, q1, p0[i]), _side(q0, q1, p1[i])], axis=1)
        crossing = np.ones(len(i), dtype=bool)
        for sides in (q_sides, p_sides):  # each segment's ends strictly on both sides of the other's line
            crossing &= (sides[:, 0] * sides[:, 1] < 0) & (np.abs(sides).min(axis=1) > tol)
        i, j, offset, q0, q1 = i[crossing], j[crossing], offset[crossing], q0[crossing], q1[crossing]
        pairs = np.column_stack([edges[i], edges[j]])
        chosen = _one_per_triangle_pairs(pairs, inverse, len(mesh.tri_class), point_class >= 0)
        if len(chosen) == 0:
            continue
        i, j, offset, q0, q1 = i[chosen], j[chosen], offset[chosen], q0[chosen], q1[chosen]
        x, rows = _intersections(mesh, uniq, k, edges[i], edges[j], p0[i], p1[i], q0, q1)
        new = _append_classes(mesh, k, x, rows)
        # the new point's shift relative to each edge's low end (edge i's frame is the point's frame)
        axes = _axes(k)
        canonical = mesh.position[new][:, axes]
        point_class[edges[i]] = new
        point_shift[edges[i]] = _shift3(k, np.round((x - canonical) / a))
        point_class[edges[j]] = new
        point_shift[edges[j]] = _shift3(k, np.round((x - a * offset - canonical) / a))
    return point_class, point_shift


def _side(p, q, r):
    """Signed distance of ``r`` from the line ``p -> q`` (2D, rows)."""
    d = q - p
    return (d[:, 0] * (r - p)[:, 1] - d[:, 1] * (r - p)[:, 0]) / np.maximum(np.linalg.norm(d, axis=1), 1e-300)


def _shift3(k, offset2):
    shift = np.zeros((len(offset2), 3), dtype=np.int64)
    shift[:, _axes(k)] = offset2.astype(np.int64)
    return shift


def _one_per_triangle_pairs(pairs, inverse, n_triangles, already):
    """Indices of the edge pairs ``pairs (m, 2)`` to split together: no edge twice, no triangle with
    two split edges (greedy, in order)."""
    taken = np.zeros(n_triangles, dtype=bool)
    taken[np.any(already[inverse], axis=1)] = True
    used = already.copy()
    chosen = []
    for n, (e, f) in enumerate(pairs.tolist()):
        tris = np.flatnonzero(np.any((inverse == e) | (inverse == f), axis=1))
        if used[e] or used[f] or np.any(taken[tris]):
            continue
        used[e] = used[f] = True
        taken[tris] = True
        chosen.append(n)
    return np.asarray(chosen, dtype=np.int64)


def _perp(u):
    """``J(u)`` with ``u x v = J(u) . v`` (2D cross product as a row vector), rows."""
    return np.stack([-u[:, 1], u[:, 0]], axis=1)


def _intersections(mesh, uniq, k, e, f, p0, p1, q0, q1):
    """Crossing points ``x (m, 2)`` of segments ``p0 p1`` (edges ``e``) and ``q0 q1`` (edges ``f``, moved
    next to them), and their derivative rows ``(3 m, 3 nc)`` over the classes' coordinates: from
    ``(p1 - p0) x (x - p0) = 0`` and the same for ``q``, ``M dx = (J(dp) - J(x - p0)) dp0 + J(x - p0) dp1``
    (first row) and the same for ``q`` (second row), ``M = [J(p1 - p0); J(q1 - q0)]``."""
    dp, dq = p1 - p0, q1 - q0
    s = (dq[:, 0] * (q0 - p0)[:, 1] - dq[:, 1] * (q0 - p0)[:, 0]) / (dq[:, 0] * dp[:, 1] - dq[:, 1] * dp[:, 0])
    x = p0 + s[:, None] * dp
    inv = np.linalg.inv(np.stack([_perp(dp), _perp(dq)], axis=1))  # (m, 2, 2)
    terms = [(uniq[e, 0], inv[:, :, 0:1] * (_perp(dp) - _perp(x - p0))[:, None, :]),
             (uniq[e, 1], inv[:, :, 0:1] * _perp(x - p0)[:, None, :]),
             (uniq[f, 0], inv[:, :, 1:2] * (_perp(dq) - _perp(x - q0))[:, None, :]),
             (uniq[f, 1], inv[:, :, 1:2] * _perp(x - q0)[:, None, :])]
    axes = np.array(_axes(k))
    m = len(x)
    rows, cols, vals = [], [], []
    for cls, block in terms:  # block (m, 2, 2): d x[axes[r]] / d position[cls, axes[c]]
        for r in range(2):
            for c in range(2):
                rows.append(3 * np.arange(m) + axes[r])
                cols.append(3 * cls + axes[c])
                vals.append(block[:, r, c])
    chain = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(3 * m, 3 * len(mesh.position)))
    return x, chain @ mesh.weights


def _append_classes(mesh, k, x, weight_rows):
    """Append classes at the 2D points ``x`` on the cell plane normal to ``k`` (canonical frame, in
    ``[lo, lo + a)`` along the other axes) with derivative rows ``weight_rows``; returns their ids."""
    a, lo = mesh.size, mesh.lo
    position = np.full((len(x), 3), lo)
    position[:, _axes(k)] = x - a * np.floor((x - lo) / a)
    on = np.zeros((len(x), 3), dtype=bool)
    on[:, k] = True
    new = len(mesh.position) + np.arange(len(x))
    mesh.position = np.vstack([mesh.position, position])
    mesh.on_plane = np.vstack([mesh.on_plane, on])
    mesh.kind = np.concatenate([mesh.kind, np.full(len(x), MERGED, dtype=np.int64)])
    mesh.weights = vstack([mesh.weights, weight_rows], format="csr")
    return new
