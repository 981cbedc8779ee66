"""Triangle meshes on the 3-torus: vertex classes and triangles whose corners are ``(class, lattice shift)``.

A class is one vertex of the periodic shell up to lattice translations; its *canonical* position lies in
the half-open cell (on the ``-`` plane of every cell plane it is on). A triangle corner ``(c, s)`` sits at
``position[c] + a s``. Every operation here (welding twins, merging tiny edges, edge flips, refinement)
works on classes and lattice-relative edge keys, so what happens on a ``+`` face happens identically on
its ``-`` twin, and periodicity is exact by construction.

Each class carries a *weights* row: its position's derivative is that combination of the derivatives of
the clipped base points (:mod:`._clip` recipes). Merged classes take the recipe of the kept point;
refinement midpoints average their edge's two rows.
"""

from dataclasses import dataclass, field
from math import acos, pi, sqrt

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ._clip import VERTEX

REFINED = -1
"""``class_kind`` of a refinement vertex (an edge midpoint)."""


@dataclass
class QuotientMesh:
    """A periodic triangle mesh (module notes). Arrays may be replaced by the operations below."""

    size: float
    position: np.ndarray  # (nc, 3) canonical positions
    on_plane: np.ndarray  # (nc, 3) bool: on the cell plane normal to axis k
    weights: list  # nc dicts {base point: weight}
    kind: np.ndarray  # (nc,) base kind of the class's recipe, or REFINED
    tri_class: np.ndarray  # (nt, 3)
    tri_shift: np.ndarray  # (nt, 3, 3)
    tri_group: np.ndarray  # (nt,)
    n_merged: int = 0
    stats: dict = field(default_factory=dict)

    @property
    def lo(self):
        return -0.5 * self.size

    def corners(self):
        """``(nt, 3, 3)`` corner positions."""
        return self.position[self.tri_class] + self.size * self.tri_shift


def _find(parent, rel, p):
    """Root of ``p`` with path compression; ``rel[q]`` becomes relative to the root."""
    path = []
    while parent[p] != p:
        path.append(p)
        p = parent[p]
    root = p
    for i in range(len(path) - 2, -1, -1):
        q = path[i]
        rel[q] += rel[path[i + 1]]
        parent[q] = root
    if path:
        parent[path[-1]] = root
    return root


def weld(points, kind, triangles, tri_group, size, tol, merge_tol):
    """The quotient mesh of triangles over ``points`` (cell coordinates): twins on opposite cell faces
    and points closer than ``merge_tol`` (in the periodic sense) become one class.

    Returns
    -------
    QuotientMesh
        ``weights`` refer to indices of ``points``.
    """
    a = size
    lo, hi = -0.5 * a, 0.5 * a
    used = np.unique(triangles)
    x = points[used]
    on_lo = np.abs(x - lo) <= tol
    on_hi = np.abs(x - hi) <= tol
    sigma = on_hi.astype(np.int64)
    canon = x - a * sigma
    canon[on_hi | on_lo] = lo
    wrapped = np.mod(canon - lo, a)
    wrapped[(wrapped >= a) | (wrapped < 0)] = 0.0
    pairs = cKDTree(wrapped, boxsize=a).query_pairs(max(merge_tol, tol), output_type="ndarray")
    n = len(used)
    parent = np.arange(n)
    rel = np.zeros((n, 3), dtype=np.int64)
    merged = 0
    for p, q in pairs:
        delta = np.round((canon[q] - canon[p]) / a).astype(np.int64)
        rp, rq = _find(parent, rel, p), _find(parent, rel, q)
        if rp == rq:
            continue
        if np.linalg.norm(canon[p] + a * delta - canon[q]) > 1e-12 * a:
            merged += 1
        parent[rq] = rp
        rel[rq] = rel[p] + delta - rel[q]
    roots = np.array([_find(parent, rel, p) for p in range(n)], dtype=np.int64)
    n_on = (on_lo | on_hi).sum(axis=1)
    is_vertex = kind[used] == VERTEX
    _, cluster = np.unique(roots, return_inverse=True)
    cluster = cluster.ravel()
    nc = cluster.max() + 1
    # representative: most cell planes, then a Voronoi vertex, then the lowest index
    score = np.lexsort((np.arange(n), ~is_vertex, -n_on, cluster))
    first = np.ones(n, dtype=bool)
    first[1:] = cluster[score[1:]] != cluster[score[:-1]]
    rep = score[first]  # rep of cluster c is rep[c] (clusters sorted)
    rep_of = rep[cluster]
    shift = sigma + rel - rel[rep_of]
    position = canon[rep].copy()
    on_any = np.zeros((nc, 3), dtype=bool)
    np.logical_or.at(on_any, cluster, on_lo | on_hi)
    # classes touching a cell plane sit on its - side
    correction = np.where(on_any, np.round((position - lo) / a).astype(np.int64), 0)
    position = np.where(on_any, lo, position)
    shift = shift + correction[cluster]
    base = used[rep]
    weights = [{int(b): 1.0} for b in base]
    local = np.full(len(points), -1, dtype=np.int64)
    local[used] = np.arange(n)
    corner_point = local[triangles]
    tri_class = cluster[corner_point]
    tri_shift = shift[corner_point]
    mesh = QuotientMesh(size=a, position=position, on_plane=on_any, weights=weights, kind=kind[base].copy(),
                        tri_class=tri_class, tri_shift=tri_shift, tri_group=np.asarray(tri_group).copy(),
                        n_merged=merged)
    mismatch = np.linalg.norm(x - (position[cluster] + a * shift), axis=1)
    mesh.stats["max_merge_displacement"] = float(mismatch.max()) if len(mismatch) else 0.0
    return _drop_degenerate(mesh)


def _drop_degenerate(mesh):
    """Remove triangles with two identical corners (from merges)."""
    c, s = mesh.tri_class, mesh.tri_shift
    same = np.zeros(len(c), dtype=bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        same |= (c[:, i] == c[:, j]) & np.all(s[:, i] == s[:, j], axis=1)
    mesh.stats["dropped_degenerate"] = int(same.sum())
    keep = ~same
    mesh.tri_class, mesh.tri_shift, mesh.tri_group = c[keep], s[keep], mesh.tri_group[keep]
    return mesh


def split_self_images(mesh, tol):
    """Split every edge that joins a vertex to its own periodic image (a Voronoi edge exactly one lattice
    vector long, e.g. cubes on a shifted cubic lattice), so that no element uses one free vertex twice."""
    for _ in range(4):
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        uniq, inverse = np.unique(keys.reshape(-1, 5), axis=0, return_inverse=True)
        inverse = inverse.reshape(-1, 3)
        split = uniq[:, 0] == uniq[:, 1]
        if not np.any(split):
            return mesh
        # one split edge per triangle per pass
        first = np.zeros(len(uniq), dtype=bool)
        taken = np.zeros(len(inverse), dtype=bool)
        for e in np.flatnonzero(split).tolist():
            tris = np.flatnonzero(np.any(inverse == e, axis=1))
            if not np.any(taken[tris]):
                first[e] = True
                taken[tris] = True
        _split_edges(mesh, uniq, inverse, a_low, first, tol)
    raise RuntimeError("could not split the edges joining a vertex to its own periodic image")


def edge_keys(tri_class, tri_shift):
    """Lattice-relative key ``(c_lo, c_hi, dx, dy, dz)`` of each half-edge ``(t, j) -> (t, j+1)``, shape
    ``(nt, 3, 5)``, and whether the half-edge's start is the key's low end ``(nt, 3)``."""
    a_c, b_c = tri_class, tri_class[:, [1, 2, 0]]
    a_s, b_s = tri_shift, tri_shift[:, [1, 2, 0]]
    ka = np.concatenate([a_c[..., None], a_s], axis=2)
    kb = np.concatenate([b_c[..., None], b_s], axis=2)
    diff = kb - ka
    first = np.argmax(diff != 0, axis=2)
    a_low = np.take_along_axis(diff, first[..., None], axis=2)[..., 0] > 0
    lo_c = np.where(a_low, a_c, b_c)
    hi_c = np.where(a_low, b_c, a_c)
    d = np.where(a_low[..., None], b_s - a_s, a_s - b_s)
    return np.concatenate([lo_c[..., None], hi_c[..., None], d], axis=2), a_low


def edge_counts(mesh):
    """``(keys (ne, 5), counts (ne,), inverse (nt, 3))`` of the mesh's edges."""
    keys, _ = edge_keys(mesh.tri_class, mesh.tri_shift)
    uniq, inverse, counts = np.unique(keys.reshape(-1, 5), axis=0, return_inverse=True, return_counts=True)
    return uniq, counts, inverse.reshape(-1, 3)


def check_conforming(mesh):
    """Raise unless every edge is shared by at least two triangles (a periodic foam has no free edge)."""
    keys, counts, _ = edge_counts(mesh)
    free = np.flatnonzero(counts < 2)
    if free.size:
        k = keys[free[0]]
        x = mesh.position[k[0]]
        raise RuntimeError(f"{free.size} edges of the periodic diagram have a single face (first near "
                           f"{np.round(x, 12).tolist()}): the cut-out diagram is not periodic or not conforming")


def keep_triangles(mesh, keep):
    """The mesh with only triangles ``keep`` (bool), unused classes removed."""
    mesh.tri_class = mesh.tri_class[keep]
    mesh.tri_shift = mesh.tri_shift[keep]
    mesh.tri_group = mesh.tri_group[keep]
    used = np.zeros(len(mesh.position), dtype=bool)
    used[mesh.tri_class.ravel()] = True
    renumber = np.full(len(mesh.position), -1, dtype=np.int64)
    renumber[used] = np.arange(int(used.sum()))
    mesh.position = mesh.position[used]
    mesh.on_plane = mesh.on_plane[used]
    mesh.kind = mesh.kind[used]
    mesh.weights = [w for w, u in zip(mesh.weights, used) if u]
    mesh.tri_class = renumber[mesh.tri_class]
    return mesh


# --------------------------------------------------------------------------- edge flips


def _angle(p, q, r):
    """Angle at ``p`` of triangle ``p q r``."""
    u = [q[i] - p[i] for i in range(3)]
    v = [r[i] - p[i] for i in range(3)]
    uv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    nu = sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    nv = sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if nu == 0.0 or nv == 0.0:
        return pi
    return acos(max(-1.0, min(1.0, uv / (nu * nv))))


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _sub(p, q):
    return (p[0] - q[0], p[1] - q[1], p[2] - q[2])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def flip_to_delaunay(mesh, max_sweeps=50):
    """Edge flips inside each planar interface piece until every interior edge is locally Delaunay.

    Only edges shared by exactly two triangles of the same piece, in the same lattice frame, are
    flipped; vertex positions never change, so derivatives are unaffected. Flat triangles (a vertex on
    the opposite edge) are removed where the neighbour across that edge allows.
    """
    a = mesh.size
    tc = mesh.tri_class.tolist()
    ts = [[tuple(s) for s in t] for t in mesh.tri_shift.tolist()]
    tg = mesh.tri_group.tolist()
    pos = mesh.position.tolist()

    def corner(t, j):
        c, s = tc[t][j], ts[t][j]
        p = pos[c]
        return (p[0] + a * s[0], p[1] + a * s[1], p[2] + a * s[2])

    def key(t, j):
        ca, sa = tc[t][j], ts[t][j]
        cb, sb = tc[t][(j + 1) % 3], ts[t][(j + 1) % 3]
        return (ca, sa, cb, sb) if (ca, sa) < (cb, sb) else (cb, sb, ca, sa)

    edges = {}
    for t in range(len(tc)):
        for j in range(3):
            edges.setdefault(key(t, j), []).append((t, j))
    stack = list(edges)
    flips = 0
    budget = max_sweeps * max(1, len(stack))
    while stack and budget > 0:
        budget -= 1
        k = stack.pop()
        inc = edges.get(k)
        if inc is None or len(inc) != 2:
            continue
        (t1, j1), (t2, j2) = inc
        if tg[t1] != tg[t2]:
            continue
        # t1 = (p, q, r) with edge p->q, t2 must have q->p in the same frame
        p1, q1 = (tc[t1][j1], ts[t1][j1]), (tc[t1][(j1 + 1) % 3], ts[t1][(j1 + 1) % 3])
        p2, q2 = (tc[t2][j2], ts[t2][j2]), (tc[t2][(j2 + 1) % 3], ts[t2][(j2 + 1) % 3])
        if not (p1 == q2 and q1 == p2):
            continue
        P, Q = corner(t1, j1), corner(t1, (j1 + 1) % 3)
        R, S = corner(t1, (j1 + 2) % 3), corner(t2, (j2 + 2) % 3)
        if _angle(R, P, Q) + _angle(S, Q, P) <= pi * (1.0 + 1e-9):
            continue
        n = _cross(_sub(Q, P), _sub(R, P))
        n2 = _cross(_sub(P, Q), _sub(S, Q))
        n = (n[0] + n2[0], n[1] + n2[1], n[2] + n2[2])
        # new triangles (P, S, R) and (S, Q, R) must keep the orientation
        if _dot(_cross(_sub(S, P), _sub(R, P)), n) <= 0 or _dot(_cross(_sub(Q, S), _sub(R, S)), n) <= 0:
            continue
        r1, s2 = (tc[t1][(j1 + 2) % 3], ts[t1][(j1 + 2) % 3]), (tc[t2][(j2 + 2) % 3], ts[t2][(j2 + 2) % 3])
        if r1[0] == s2[0]:
            continue  # the new edge would join a vertex to its own image
        old = [key(t1, j) for j in range(3)] + [key(t2, j) for j in range(3)]
        for t in (t1, t2):
            for j in range(3):
                lst = edges[key(t, j)]
                lst.remove((t, j))
                if not lst:
                    del edges[key(t, j)]
        tc[t1], ts[t1] = [p1[0], s2[0], r1[0]], [p1[1], s2[1], r1[1]]
        tc[t2], ts[t2] = [s2[0], q1[0], r1[0]], [s2[1], q1[1], r1[1]]
        for t in (t1, t2):
            for j in range(3):
                edges.setdefault(key(t, j), []).append((t, j))
        flips += 1
        stack.extend(kk for kk in old if kk != k)
    mesh.tri_class = np.asarray(tc, dtype=np.int64).reshape(-1, 3)
    mesh.tri_shift = np.asarray(ts, dtype=np.int64).reshape(-1, 3, 3)
    mesh.stats["flips"] = mesh.stats.get("flips", 0) + flips
    return mesh


# --------------------------------------------------------------------------- refinement


def refine(mesh, target, tol):
    """Longest-edge bisection (Rivara) until no edge is longer than ``target``.

    Each round splits every *terminal* edge longer than ``target`` (the longest edge of every triangle
    containing it), at its midpoint, in every triangle that contains it. The midpoint's class averages
    its edge's two classes, so it is a fixed affine combination of the unrefined vertices.
    """
    a = mesh.size
    lo = -0.5 * a
    for _ in range(200):
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        flat = keys.reshape(-1, 5)
        uniq, inverse = np.unique(flat, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1, 3)
        length = np.linalg.norm(mesh.position[uniq[:, 1]] + a * uniq[:, 2:] - mesh.position[uniq[:, 0]], axis=1)
        if length.max() <= target:
            break
        # each triangle's longest edge (ties broken by the edge's key order, deterministic)
        rank = np.empty(len(uniq), dtype=np.int64)
        rank[np.lexsort((np.arange(len(uniq)), length))] = np.arange(len(uniq))
        longest = inverse[np.arange(len(inverse)), np.argmax(rank[inverse], axis=1)]
        is_longest_count = np.bincount(longest, minlength=len(uniq))
        total = np.bincount(inverse.ravel(), minlength=len(uniq))
        split = (is_longest_count == total) & (length > target)
        _split_edges(mesh, uniq, inverse, a_low, split, tol)
    else:
        raise RuntimeError("refinement did not converge in 200 rounds")
    return mesh


def _split_edges(mesh, uniq, inverse, a_low, split, tol):
    """Split the edges ``uniq[split]`` at their midpoints in every triangle containing them (at most one
    per triangle); ``inverse``/``a_low`` as from :func:`edge_keys` of the current triangles."""
    a = mesh.size
    lo = -0.5 * a
    new_class = np.full(len(uniq), -1, dtype=np.int64)
    chosen = np.flatnonzero(split)
    nc = len(mesh.position)
    new_class[chosen] = nc + np.arange(len(chosen))
    c_lo, c_hi, delta = uniq[chosen, 0], uniq[chosen, 1], uniq[chosen, 2:]
    mid = 0.5 * (mesh.position[c_lo] + mesh.position[c_hi] + a * delta)
    sigma = np.floor((mid - lo) / a + tol / a).astype(np.int64)
    mid = mid - a * sigma
    on = np.abs(mid - lo) <= tol
    mid[on] = lo
    mesh.position = np.vstack([mesh.position, mid])
    mesh.on_plane = np.vstack([mesh.on_plane, on])
    mesh.kind = np.concatenate([mesh.kind, np.full(len(chosen), REFINED, dtype=np.int64)])
    for lo_c, hi_c in zip(c_lo.tolist(), c_hi.tolist()):
        w = {}
        for src in (lo_c, hi_c):
            for b, v in mesh.weights[src].items():
                w[b] = w.get(b, 0.0) + 0.5 * v
        mesh.weights.append(w)
    mid_sigma = np.zeros((len(uniq), 3), dtype=np.int64)
    mid_sigma[chosen] = sigma
    # split triangles: at most one split edge each (terminal edges are each triangle's longest)
    tri_edge = inverse
    has = split[tri_edge]
    t_idx, j_idx = np.nonzero(has)
    tc, ts, tg = mesh.tri_class, mesh.tri_shift, mesh.tri_group
    e = tri_edge[t_idx, j_idx]
    # frame of the edge's low end in this triangle
    low_is_start = a_low[t_idx, j_idx]
    start_shift = ts[t_idx, j_idx]
    end_shift = ts[t_idx, (j_idx + 1) % 3]
    low_shift = np.where(low_is_start[:, None], start_shift, end_shift)
    m_corner_class = new_class[e]
    m_corner_shift = mid_sigma[e] + low_shift
    j0, j1, j2 = j_idx, (j_idx + 1) % 3, (j_idx + 2) % 3
    first_c = np.stack([tc[t_idx, j0], m_corner_class, tc[t_idx, j2]], axis=1)
    first_s = np.stack([ts[t_idx, j0], m_corner_shift, ts[t_idx, j2]], axis=1)
    second_c = np.stack([m_corner_class, tc[t_idx, j1], tc[t_idx, j2]], axis=1)
    second_s = np.stack([m_corner_shift, ts[t_idx, j1], ts[t_idx, j2]], axis=1)
    keep = np.ones(len(tc), dtype=bool)
    keep[t_idx] = False
    mesh.tri_class = np.vstack([tc[keep], first_c, second_c])
    mesh.tri_shift = np.concatenate([ts[keep], first_s, second_s])
    mesh.tri_group = np.concatenate([tg[keep], tg[t_idx], tg[t_idx]])


# --------------------------------------------------------------------------- reports


def triangle_angles(corners):
    """``(nt, 3)`` interior angles (radians) of triangles ``corners (nt, 3, 3)``."""
    out = np.empty(corners.shape[:2])
    for j in range(3):
        u = corners[:, (j + 1) % 3] - corners[:, j]
        v = corners[:, (j + 2) % 3] - corners[:, j]
        cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) + 1e-300)
        out[:, j] = np.arccos(np.clip(cos, -1.0, 1.0))
    return out


def components(mesh):
    """Connected components of the classes through triangle edges, and for each component the rank of
    the lattice of periodic translations it connects to itself by (3: it spans the tiling in all
    directions; less: it is a layer, a rod or an island of the infinite structure).

    Returns
    -------
    labels : (nc,) int
    ranks : (n_components,) int
    """
    nc = len(mesh.position)
    keys, _, _ = edge_counts(mesh)
    graph = coo_matrix((np.ones(len(keys)), (keys[:, 0], keys[:, 1])), shape=(nc, nc))
    n_comp, labels = connected_components(graph, directed=False)
    # lift: offset of each class in the universal cover along a spanning forest (BFS)
    adj = [[] for _ in range(nc)]
    for c0, c1, dx, dy, dz in keys.tolist():
        adj[c0].append((c1, (dx, dy, dz)))
        adj[c1].append((c0, (-dx, -dy, -dz)))
    lift = [None] * nc
    cycles = [[] for _ in range(n_comp)]
    for root in range(nc):
        if lift[root] is not None:
            continue
        lift[root] = (0, 0, 0)
        queue = [root]
        while queue:
            u = queue.pop()
            lu = lift[u]
            for v, d in adj[u]:
                lv = (lu[0] + d[0], lu[1] + d[1], lu[2] + d[2])
                if lift[v] is None:
                    lift[v] = lv
                    queue.append(v)
                elif lift[v] != lv:
                    cycles[labels[u]].append(tuple(lv[i] - lift[v][i] for i in range(3)))
    ranks = np.array([np.linalg.matrix_rank(np.array(c, dtype=float)) if c else 0 for c in cycles],
                     dtype=np.int64)
    return labels, ranks


def weights_matrix(weights, n_base):
    """``csr (nc, n_base)`` from the per-class weight dicts."""
    rows, cols, vals = [], [], []
    for i, w in enumerate(weights):
        for b, v in w.items():
            rows.append(i)
            cols.append(b)
            vals.append(v)
    return csr_matrix((vals, (rows, cols)), shape=(len(weights), n_base))


def remove_flat(mesh, rel=1e-12, max_passes=20):
    """Remove zero-area triangles (a vertex ``M`` on the opposite edge ``P Q``, e.g. a sliver of a piece
    cut by a cell plane), keeping the mesh conforming: every other triangle on edge ``P Q`` is split at
    ``M`` (an existing vertex, so positions and derivatives are unchanged), then the flat one is dropped."""
    a = mesh.size
    removed = 0
    for _ in range(max_passes):
        corners = mesh.corners()
        e = corners[:, [1, 2, 0]] - corners
        twice_area = np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
        longest_sq = np.max(np.sum(e**2, axis=2), axis=1)
        flat = np.flatnonzero(twice_area <= rel * longest_sq)
        if len(flat) == 0:
            break
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        uniq, inverse = np.unique(keys.reshape(-1, 5), axis=0, return_inverse=True)
        inverse = inverse.reshape(-1, 3)
        order = np.argsort(inverse.ravel(), kind="stable")
        starts = np.searchsorted(inverse.ravel()[order], np.arange(len(uniq) + 1))
        tc, ts, tg = mesh.tri_class.tolist(), mesh.tri_shift.tolist(), mesh.tri_group.tolist()
        drop, touched = set(), set()
        for t in flat.tolist():
            if t in touched:
                continue
            angles = triangle_angles(corners[t][None])[0]
            m = int(np.argmax(angles))  # the middle vertex
            j = (m + 1) % 3  # edge j -> j+1 is the long edge P Q
            edge = inverse[t, j]
            others = [h // 3 for h in order[starts[edge]:starts[edge + 1]].tolist() if h // 3 != t]
            if any(u in touched for u in others):
                continue
            P = (tc[t][j], ts[t][j])
            Q = (tc[t][(j + 1) % 3], ts[t][(j + 1) % 3])
            m_cls, m_sh = tc[t][m], ts[t][m]
            for u in others:
                found = None
                for i in range(3):
                    a0, a1 = (tc[u][i], ts[u][i]), (tc[u][(i + 1) % 3], ts[u][(i + 1) % 3])
                    for first, second in ((P, Q), (Q, P)):
                        if a0[0] == first[0] and a1[0] == second[0]:
                            delta = [a0[1][c] - first[1][c] for c in range(3)]
                            if all(a1[1][c] - second[1][c] == delta[c] for c in range(3)):
                                found = (i, delta)
                if found is None:
                    continue
                if sorted(tc[u]) == sorted(tc[t]):
                    drop.add(u)  # the same sliver, from the piece on its other side
                    touched.add(u)
                    continue
                i, delta = found
                mid_sh = [m_sh[c] + delta[c] for c in range(3)]
                i1, i2 = (i + 1) % 3, (i + 2) % 3
                tc.append([tc[u][i], m_cls, tc[u][i2]])
                ts.append([ts[u][i], mid_sh, ts[u][i2]])
                tg.append(tg[u])
                tc.append([m_cls, tc[u][i1], tc[u][i2]])
                ts.append([mid_sh, ts[u][i1], ts[u][i2]])
                tg.append(tg[u])
                drop.add(u)
                touched.add(u)
            drop.add(t)
            touched.add(t)
            removed += 1
        keep = np.ones(len(tc), dtype=bool)
        keep[list(drop)] = False
        mesh.tri_class = np.asarray(tc, dtype=np.int64).reshape(-1, 3)[keep]
        mesh.tri_shift = np.asarray(ts, dtype=np.int64).reshape(-1, 3, 3)[keep]
        mesh.tri_group = np.asarray(tg, dtype=np.int64)[keep]
        _drop_degenerate(mesh)
    mesh.stats["flat_removed"] = mesh.stats.get("flat_removed", 0) + removed
    return mesh
