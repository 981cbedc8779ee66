"""Triangle meshes on the 3-torus: vertex classes and triangles whose corners are ``(class, lattice shift)``.

A class is one vertex of the periodic shell up to lattice translations; its *canonical* position lies in
the half-open cell (on the ``-`` plane of every cell plane it is on). A triangle corner ``(c, s)`` sits at
``position[c] + a s``. Every operation here (welding twins, merging tiny edges, edge flips, refinement)
works on classes and lattice-relative edge keys, so what happens on a ``+`` face happens identically on
its ``-`` twin, and periodicity is exact by construction.

Each class carries three *weights* rows, one per coordinate: that coordinate is a fixed affine
combination of the clipped base points' coordinates (:mod:`._clip` recipes), or a cell plane's constant
(an empty row), so its derivative is the same combination of theirs. A merged class averages its
points; refinement midpoints average their edge's two classes.
"""

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix, vstack
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ._clip import VERTEX
from ._kernels import flip_kernel

REFINED = -1
"""``kind`` of a refinement vertex (an edge midpoint)."""

CAP_ANGLE = 120.0
"""Degrees: a triangle whose vertex is within the merge tolerance of the opposite edge is a *cap* (and
removed, :func:`remove_caps`) if its angle there is at least this."""

MERGED = -2
"""``kind`` of a class that merges several points, or a point moved onto a cell plane (``weld``)."""

ZERO_AREA = 1e-12
"""A triangle has zero area when twice its area is at most this times its longest edge squared (the
mechanics' ``shell_cell.DEGENERACY_TOLERANCE``, which refuses such a rest triangle)."""


@dataclass
class QuotientMesh:
    """A periodic triangle mesh (module notes). Arrays may be replaced by the operations below."""

    size: float
    position: np.ndarray  # (nc, 3) canonical positions
    on_plane: np.ndarray  # (nc, 3) bool: on the cell plane normal to axis k
    weights: csr_matrix  # (3 nc, 3 n_base): coordinates as combinations of the base points' coordinates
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


def wrapped(points, lo, a):
    """Points moved into ``[0, a)`` per coordinate, cell ``[lo, lo + a)`` (for a periodic ``cKDTree``)."""
    w = np.mod(points - lo, a)
    w[(w >= a) | (w < 0)] = 0.0
    return w


def coordinate_rows(classes):
    """Rows ``3 c, 3 c + 1, 3 c + 2`` of every class ``c`` in ``weights``."""
    return (3 * np.asarray(classes, dtype=np.int64)[:, None] + np.arange(3)).ravel()


def _periodic_clusters(canon, size, radius):
    """Connected components of the points closer than ``radius`` (periodically, in the cell of side
    ``size``), and each point's lattice offset from its component's first point: ``canon[p] ~=
    canon[first] + size * offset[p]`` (``radius`` is far below ``size``, so rounding finds it).

    Returns
    -------
    cluster : (n,) int
        Component of each point, numbered in order of their first points.
    offset : (n, 3) int
    """
    a = size
    n = len(canon)
    pairs = cKDTree(wrapped(canon, -0.5 * a, a), boxsize=a).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    first = np.full(label.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, label, np.arange(n))
    renumber = np.empty_like(first)
    renumber[np.argsort(first)] = np.arange(len(first))
    cluster = renumber[label]
    offset = np.round((canon - canon[first[label]]) / a).astype(np.int64)
    return cluster, offset


def weld(points, kind, triangles, tri_group, size, tol, merge_tol):
    """The quotient mesh of triangles over ``points`` (cell coordinates).

    Points within ``tol`` of each other (periodically: twins on opposite cell faces, one point reached
    from several pieces) are one *atom*, with the recipe of the one exactly on most cell planes, else a
    Voronoi vertex. With ``merge_tol > tol``, points within ``merge_tol`` of a cell plane are put on it,
    and atoms within ``merge_tol`` of each other (transitively) become one class at their mean, kept on
    every cell plane one of them is on: each coordinate is then a fixed affine combination of the atoms'
    coordinates (or the plane's constant), recorded in ``weights``.

    Returns
    -------
    QuotientMesh
        ``weights`` maps onto the coordinates of ``points``.
    """
    a = size
    lo, hi = -0.5 * a, 0.5 * a
    used = np.unique(triangles)
    n = len(used)
    x = points[used]
    snap = max(tol, merge_tol)
    on_lo = np.abs(x - lo) <= snap
    on_hi = np.abs(x - hi) <= snap
    sigma = on_hi.astype(np.int64)
    canon = x - a * sigma
    canon[on_lo | on_hi] = lo
    # atoms: exact coincidences
    atom, atom_offset = _periodic_clusters(canon, a, tol)
    n_atoms = atom.max() + 1
    exactly_on = ((np.abs(x - lo) <= tol) | (np.abs(x - hi) <= tol)).sum(axis=1)
    score = np.lexsort((np.arange(n), kind[used] != VERTEX, -exactly_on, atom))
    first = np.ones(n, dtype=bool)
    first[1:] = atom[score[1:]] != atom[score[:-1]]
    rep = score[first]  # the recipe point of each atom
    atom_pos = canon[rep]
    point_offset = atom_offset - atom_offset[rep[atom]]  # canon[p] ~= atom_pos[atom[p]] + a * point_offset[p]
    atom_on = np.zeros((n_atoms, 3), dtype=bool)
    np.logical_or.at(atom_on, atom, on_lo | on_hi)
    # classes: atoms closer than merge_tol
    if merge_tol > tol:
        cluster, cluster_offset = _periodic_clusters(atom_pos, a, merge_tol)
    else:
        cluster, cluster_offset = np.arange(n_atoms), np.zeros((n_atoms, 3), dtype=np.int64)
    nc = cluster.max() + 1
    count = np.bincount(cluster, minlength=nc)
    framed = atom_pos - a * cluster_offset  # in the frame of the class's first atom
    position = np.zeros((nc, 3))
    np.add.at(position, cluster, framed)
    position /= count[:, None]
    on_any = np.zeros((nc, 3), dtype=bool)
    np.logical_or.at(on_any, cluster, atom_on)
    # canonical frame: on a cell plane's - side, else in [lo, hi)
    correction = np.where(on_any, np.round((position - lo) / a), np.floor((position - lo) / a)).astype(np.int64)
    position = np.where(on_any, lo, position - a * correction)
    class_of = cluster[atom]
    shift = sigma + point_offset + cluster_offset[atom] + correction[class_of]
    # derivative rows: every off-plane coordinate is the mean of its atoms' coordinates
    k = np.arange(3)
    rows = (3 * cluster[:, None] + k).ravel()
    cols = (3 * used[rep][:, None] + k).ravel()
    vals = np.repeat(1.0 / count[cluster], 3)
    keep = ~on_any[cluster].ravel()
    weights = csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(3 * nc, 3 * len(points)))
    # a class is a merge if it has several atoms or was moved onto a cell plane
    snapped = np.zeros(nc, dtype=bool)
    np.logical_or.at(snapped, cluster, (atom_on.sum(axis=1) > exactly_on[rep]))
    first_atom = np.full(nc, n_atoms, dtype=np.int64)
    np.minimum.at(first_atom, cluster, np.arange(n_atoms))
    class_kind = np.where((count > 1) | snapped, MERGED, kind[used[rep[first_atom]]])
    local = np.full(len(points), -1, dtype=np.int64)
    local[used] = np.arange(n)
    corner_point = local[triangles]
    mesh = QuotientMesh(size=a, position=position, on_plane=on_any, weights=weights, kind=class_kind,
                        tri_class=class_of[corner_point], tri_shift=shift[corner_point],
                        tri_group=np.asarray(tri_group).copy(), n_merged=int(n_atoms - nc))
    displacement = np.linalg.norm(x - (position[class_of] + a * shift), axis=1)
    if n and displacement.max() > 0.25 * a:
        raise RuntimeError(f"merging moved a vertex by {displacement.max() / a:.3g} a: merge_tolerance "
                           "chains too many vertices together")
    mesh.stats["max_merge_displacement"] = float(displacement.max()) if n else 0.0
    mesh.stats["snapped_to_plane"] = int(snapped.sum())
    return _drop_degenerate(mesh)


def _drop_degenerate(mesh):
    """Remove triangles with two identical corners (from merges)."""
    c, s = mesh.tri_class, mesh.tri_shift
    same = np.zeros(len(c), dtype=bool)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        same |= (c[:, i] == c[:, j]) & np.all(s[:, i] == s[:, j], axis=1)
    mesh.stats["dropped_degenerate"] = mesh.stats.get("dropped_degenerate", 0) + int(same.sum())
    keep = ~same
    mesh.tri_class, mesh.tri_shift, mesh.tri_group = c[keep], s[keep], mesh.tri_group[keep]
    return mesh


def split_self_images(mesh):
    """Split every edge that joins a vertex to its own periodic image (a Voronoi edge exactly one lattice
    vector long, e.g. cubes on a shifted cubic lattice), so that no element uses one free vertex twice."""
    for _ in range(4):
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        uniq, inverse, _ = unique_rows(keys.reshape(-1, 5))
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
        _split_edges(mesh, uniq, inverse, a_low, first)
    raise RuntimeError("could not split the edges joining a vertex to its own periodic image")


def twin_numbering(n_classes, image_keys):
    """Vertices of a periodic mesh: every class once at shift 0 (in class order), then the images that
    ``image_keys`` (rows ``(class, shift x, y, z)``) name, in key order. Returns ``(periodic_source,
    periodic_shift, index)``, ``index[i]`` the vertex of ``image_keys[i]``."""
    free_keys = np.concatenate([np.arange(n_classes)[:, None], np.zeros((n_classes, 3), dtype=np.int64)], axis=1)
    keys, inverse, _ = unique_rows(np.vstack([free_keys, image_keys]))
    is_free = np.all(keys[:, 1:] == 0, axis=1)
    order = np.concatenate([np.flatnonzero(is_free), np.flatnonzero(~is_free)])
    rank = np.empty(len(keys), dtype=np.int64)
    rank[order] = np.arange(len(keys))
    keys = keys[order]
    return np.ascontiguousarray(keys[:, 0]), np.ascontiguousarray(keys[:, 1:]), rank[inverse[n_classes:]]


def unique_rows(rows):
    """``np.unique(rows, axis=0, return_inverse=True, return_counts=True)`` for small-integer rows, through
    one mixed-radix code per row (same order: lexicographic)."""
    rows = np.asarray(rows, dtype=np.int64)
    if len(rows) == 0:
        return rows.copy(), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    low = rows.min(axis=0)
    radix = rows.max(axis=0) - low + 1
    if np.prod(radix.astype(float)) >= 2.0**62:
        uniq, inverse, counts = np.unique(rows, axis=0, return_inverse=True, return_counts=True)
        return uniq, inverse.ravel(), counts
    code = np.zeros(len(rows), dtype=np.int64)
    for k in range(rows.shape[1]):
        code = code * radix[k] + (rows[:, k] - low[k])
    _, first, inverse, counts = np.unique(code, return_index=True, return_inverse=True, return_counts=True)
    return rows[first], inverse.ravel(), counts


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
    uniq, inverse, counts = unique_rows(keys.reshape(-1, 5))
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
    mesh.weights = mesh.weights[coordinate_rows(np.flatnonzero(used))]
    mesh.tri_class = renumber[mesh.tri_class]
    return mesh


# --------------------------------------------------------------------------- edge flips


def flip_to_delaunay(mesh, tol, max_length=np.inf, max_sweeps=50, max_rounds=20):
    """Edge flips inside each interface piece (planar, up to merge displacements) until every interior
    edge is locally Delaunay, never making an edge longer than ``max_length`` (m; a refinement's target
    stays met); :func:`._kernels.flip_kernel`.

    Only edges used by exactly two triangles of the same piece, in the same lattice frame, are flipped,
    and only where both new triangles keep the pair's orientation; vertex positions never change, so
    derivatives are unaffected. A piece that merging bent along a crease can still have a flip lay a
    triangle over another triangle of its plane (over the piece's other facet, or a wall it was merged
    onto): the flips are then made again from the start with every triangle a flip made overlap another
    left as it was, until none does (:func:`overlapping_triangles`, within ``tol``).
    """
    tc0 = np.ascontiguousarray(mesh.tri_class, dtype=np.int64)
    ts0 = np.ascontiguousarray(mesh.tri_shift, dtype=np.int64)
    pos = np.ascontiguousarray(mesh.position, dtype=float)
    frozen = np.zeros(len(tc0), dtype=bool)
    for _ in range(max_rounds):
        tc, ts = tc0.copy(), ts0.copy()
        # a triangle of a group of its own has no partner to flip with
        tg = np.where(frozen, -1 - np.arange(len(tc0)), mesh.tri_group).astype(np.int64)
        flips = flip_kernel(tc, ts, tg, pos, float(mesh.size), float(max_length),
                            max_sweeps * 3 * max(1, len(tc)))
        flipped = np.flatnonzero(np.any(tc != tc0, axis=1) | np.any(ts != ts0, axis=(1, 2)))
        bad = np.intersect1d(overlapping_triangles(replace(mesh, tri_class=tc, tri_shift=ts),
                                                   tol, flipped), flipped)
        if len(bad) == 0:
            break
        frozen[bad] = True
    mesh.tri_class, mesh.tri_shift = tc, ts
    mesh.stats["flips"] = mesh.stats.get("flips", 0) + int(flips)
    return mesh


# --------------------------------------------------------------------------- refinement


def refine(mesh, target):
    """Longest-edge bisection (Rivara) until no edge is longer than ``target``.

    Each round splits every *terminal* edge longer than ``target`` (the longest edge of every triangle
    containing it), at its midpoint, in every triangle that contains it. The midpoint's class averages
    its edge's two classes, so it is a fixed affine combination of the unrefined vertices.
    """
    a = mesh.size
    for _ in range(200):
        keys, a_low = edge_keys(mesh.tri_class, mesh.tri_shift)
        flat = keys.reshape(-1, 5)
        uniq, inverse, _ = unique_rows(flat)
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
        _split_edges(mesh, uniq, inverse, a_low, split)
    else:
        raise RuntimeError("refinement did not converge in 200 rounds")
    return mesh


def _split_edges(mesh, uniq, inverse, a_low, split):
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
    # on a cell plane exactly when both ends are (then the midpoint is exactly ``lo`` there)
    on = mesh.on_plane[c_lo] & mesh.on_plane[c_hi] & (delta == 0)
    sigma = np.where(on, 0, np.floor((mid - lo) / a)).astype(np.int64)
    mid = mid - a * sigma
    mesh.position = np.vstack([mesh.position, mid])
    mesh.on_plane = np.vstack([mesh.on_plane, on])
    mesh.kind = np.concatenate([mesh.kind, np.full(len(chosen), REFINED, dtype=np.int64)])
    k = len(chosen)
    rows = np.concatenate([coordinate_rows(np.arange(k))] * 2)
    cols = np.concatenate([coordinate_rows(c_lo), coordinate_rows(c_hi)])
    average = csr_matrix((np.full(len(rows), 0.5), (rows, cols)), shape=(3 * k, 3 * nc))
    mesh.weights = vstack([mesh.weights, average @ mesh.weights], format="csr")
    mid_sigma = np.zeros((len(uniq), 3), dtype=np.int64)
    mid_sigma[chosen] = sigma
    split_edges_at(mesh, inverse, a_low, new_class, mid_sigma)


def split_edges_at(mesh, inverse, a_low, point_class, point_shift):
    """Split every edge ``e`` with ``point_class[e] >= 0`` at that class, whose corner sits at shift
    ``point_shift[e]`` relative to the edge's low end, in every triangle containing it (at most one split
    edge per triangle); ``inverse``/``a_low`` as from :func:`edge_keys` of the current triangles."""
    tri_edge = inverse
    has = point_class[tri_edge] >= 0
    t_idx, j_idx = np.nonzero(has)
    tc, ts, tg = mesh.tri_class, mesh.tri_shift, mesh.tri_group
    e = tri_edge[t_idx, j_idx]
    # frame of the edge's low end in this triangle
    low_is_start = a_low[t_idx, j_idx]
    start_shift = ts[t_idx, j_idx]
    end_shift = ts[t_idx, (j_idx + 1) % 3]
    low_shift = np.where(low_is_start[:, None], start_shift, end_shift)
    m_corner_class = point_class[e]
    m_corner_shift = point_shift[e] + low_shift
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


def remove_caps(mesh, height, rel=1e-12, max_passes=20):
    """Remove *caps*: triangles whose vertex ``M`` lies within ``height`` of the opposite, longest edge
    ``P Q`` (or on it to rounding, ``rel |P Q|``: a zero-area sliver of a piece cut by a cell plane). Every
    other triangle on ``P Q`` is split at ``M`` and the cap is dropped, so the mesh stays conforming and
    ``M``'s position, an existing vertex, keeps its derivative; the surface moves by at most the cap's
    height. A cap is left (for a later pass) unless the splits keep every neighbour's orientation and
    raise the smallest angle among the triangles they replace; ``caps_kept`` counts those left at the end.
    """
    a = mesh.size
    removed = 0
    for _ in range(max_passes):
        corners = mesh.corners()
        is_cap, flatness = _caps(corners, height, rel)
        length = np.linalg.norm(corners[:, [1, 2, 0]] - corners, axis=2)
        caps = np.flatnonzero(is_cap)
        caps = caps[np.argsort(flatness[caps], kind="stable")]  # flattest first
        if len(caps) == 0:
            break
        keys, _ = edge_keys(mesh.tri_class, mesh.tri_shift)
        uniq, inverse, _ = unique_rows(keys.reshape(-1, 5))
        inverse = inverse.reshape(-1, 3)
        order = np.argsort(inverse.ravel(), kind="stable")
        starts = np.searchsorted(inverse.ravel()[order], np.arange(len(uniq) + 1))
        tc, ts, tg = mesh.tri_class.tolist(), mesh.tri_shift.tolist(), mesh.tri_group.tolist()
        drop, touched = set(), set()
        kept = 0
        for t in caps.tolist():
            if t in touched:
                continue
            j = int(np.argmax(length[t]))  # edge j -> j+1 is the long edge P Q
            m = (j + 2) % 3  # the vertex across it
            edge = inverse[t, j]
            others = [h // 3 for h in order[starts[edge]:starts[edge + 1]].tolist() if h // 3 != t]
            if any(u in touched for u in others):
                continue
            P = (tc[t][j], ts[t][j])
            Q = (tc[t][(j + 1) % 3], ts[t][(j + 1) % 3])
            m_cls, m_sh = tc[t][m], ts[t][m]
            new, twins = [], []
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
                i, delta = found
                mid_sh = [m_sh[c] + delta[c] for c in range(3)]
                if tc[u][(i + 2) % 3] == m_cls and ts[u][(i + 2) % 3] == mid_sh:
                    twins.append(u)  # the same cap, from the piece on its other side
                    continue
                i1, i2 = (i + 1) % 3, (i + 2) % 3
                new.append((u, [tc[u][i], m_cls, tc[u][i2]], [ts[u][i], mid_sh, ts[u][i2]]))
                new.append((u, [m_cls, tc[u][i1], tc[u][i2]], [mid_sh, ts[u][i1], ts[u][i2]]))
            if not _splits_well(mesh, corners, [t] + twins + [u for u, _, _ in new[::2]], new):
                kept += 1
                continue
            for u, c, s in new:
                tc.append(c)
                ts.append(s)
                tg.append(tg[u])
            for u in [t] + twins + [u for u, _, _ in new]:
                drop.add(u)
                touched.add(u)
            removed += 1
        mesh.stats["caps_kept"] = kept
        if not drop:
            break
        keep = np.ones(len(tc), dtype=bool)
        keep[list(drop)] = False
        mesh.tri_class = np.asarray(tc, dtype=np.int64).reshape(-1, 3)[keep]
        mesh.tri_shift = np.asarray(ts, dtype=np.int64).reshape(-1, 3, 3)[keep]
        mesh.tri_group = np.asarray(tg, dtype=np.int64)[keep]
        _drop_degenerate(mesh)
    mesh.stats["caps_removed"] = mesh.stats.get("caps_removed", 0) + removed
    return mesh



def overlap_count(mesh, tol):
    """Number of triangles that partly cover another one in one plane (within ``tol``; interiors
    overlapping by more than ``tol`` in every direction) without having its corners: two walls on one
    place, triangulated differently (:func:`stack_count` counts those with the same corners)."""
    return len(overlapping_triangles(mesh, tol))


def overlapping_triangles(mesh, tol, among=None):
    """Indices of the triangles counted by :func:`overlap_count`; with ``among`` (indices), only overlaps
    with one of those triangles are looked for (both triangles of each such pair are returned)."""
    pairs, corners, shift = _near_triangle_pairs(mesh, tol, among)
    if len(pairs) == 0:
        return np.zeros(0, dtype=np.int64)
    t, u = pairs[:, 0], pairs[:, 1]
    shape_id, _ = _shape_ids(mesh)
    A = corners[t]
    B = corners[u] + mesh.size * shift[:, None]
    normal = np.cross(A[:, 1] - A[:, 0], A[:, 2] - A[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    height = np.abs(np.einsum("ijk,ik->ij", B - A[:, :1], normal)).max(axis=1)
    candidate = (height <= tol) & (shape_id[t] != shape_id[u])
    A, B, normal = A[candidate], B[candidate], normal[candidate]
    # in-plane coordinates, and the separating-axis test over the six edge normals
    e1 = A[:, 1] - A[:, 0]
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e2 = np.cross(normal, e1)
    basis = np.stack([e1, e2], axis=2)  # (m, 3, 2)
    a2 = np.einsum("ijk,ikl->ijl", A, basis)
    b2 = np.einsum("ijk,ikl->ijl", B, basis)
    overlapping = np.ones(len(A), dtype=bool)
    for tri in (a2, b2):
        for j in range(3):
            edge = tri[:, (j + 1) % 3] - tri[:, j]
            axis = np.stack([-edge[:, 1], edge[:, 0]], axis=1)
            axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-300)
            pa, pb = np.einsum("ijk,ik->ij", a2, axis), np.einsum("ijk,ik->ij", b2, axis)
            depth = np.minimum(pa.max(axis=1), pb.max(axis=1)) - np.maximum(pa.min(axis=1), pb.min(axis=1))
            overlapping &= depth > tol
    return np.unique(pairs[candidate][overlapping])


def _near_triangle_pairs(mesh, tol, among=None):
    """Pairs ``(t, u)`` of triangles whose circumscribing balls about their centroids meet (periodically;
    ``t < u``, or with ``among``, ``t`` one of those and ``u`` any other), the corner positions
    ``(nt, 3, 3)``, and the lattice shift ``(m, 3)`` that brings ``u`` next to ``t``."""
    a = mesh.size
    corners = mesh.corners()
    centre = corners.mean(axis=1)
    reach = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1)
    if len(centre) < 2 or (among is not None and len(among) == 0):
        return np.zeros((0, 2), dtype=np.int64), corners, np.zeros((0, 3), dtype=np.int64)
    tree = cKDTree(wrapped(centre, mesh.lo, a), boxsize=a)
    radius = 2 * reach.max() + tol
    if among is None:
        pairs = tree.query_pairs(radius, output_type="ndarray")
    else:
        near = tree.query_ball_point(wrapped(centre[among], mesh.lo, a), radius)
        pairs = np.column_stack([np.repeat(among, [len(n) for n in near]),
                                 np.concatenate([np.asarray(n, dtype=np.int64) for n in near])])
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    shift = np.round((centre[pairs[:, 0]] - centre[pairs[:, 1]]) / a).astype(np.int64)
    gap = np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]] - a * shift, axis=1)
    close = gap <= reach[pairs[:, 0]] + reach[pairs[:, 1]] + tol
    return pairs[close], corners, shift[close]


def _splits_well(mesh, corners, removed, new):
    """Whether the triangles ``new`` (``(old triangle, classes, shifts)``) face the way their old triangles
    do and raise the smallest angle among the triangles ``removed`` (indices): each accepted removal does,
    so the removal terminates (finitely many triangles on the classes)."""
    old_angle = triangle_angles(corners[removed]).min()
    if not new:
        return True
    old = corners[[u for u, _, _ in new]]
    p = mesh.position[np.array([c for _, c, _ in new])] + mesh.size * np.array([s for _, _, s in new])
    n_old = np.cross(old[:, 1] - old[:, 0], old[:, 2] - old[:, 0])
    n_new = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return bool(np.all(np.einsum("ij,ij->i", n_old, n_new) > 0.0) and triangle_angles(p).min() > old_angle)


def _caps(corners, height, rel):
    """Which triangles ``corners (nt, 3, 3)`` are caps: the vertex across the longest edge is within
    ``max(height, rel * longest)`` of it and its angle is at least :data:`CAP_ANGLE`; and each triangle's
    height over its longest edge (``(nt,)``)."""
    e = corners[:, [1, 2, 0]] - corners  # edge j: corner j -> j + 1
    length = np.linalg.norm(e, axis=2)
    j = np.argmax(length, axis=1)
    rows = np.arange(len(corners))
    longest = length[rows, j]
    twice_area = np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
    # the angle at the vertex m = j + 2, between its edges to j and to j + 1
    m = (j + 2) % 3
    to_j = corners[rows, j] - corners[rows, m]
    to_next = corners[rows, (j + 1) % 3] - corners[rows, m]
    cos = np.einsum("ij,ij->i", to_j, to_next) / np.maximum(length[rows, m] * length[rows, (j + 1) % 3], 1e-300)
    flatness = twice_area / np.maximum(longest, 1e-300)
    is_cap = (flatness <= np.maximum(height, rel * longest)) & (cos <= np.cos(np.radians(CAP_ANGLE)))
    return is_cap, flatness


def _shape_ids(mesh):
    """``(nt,)`` id of each triangle's corner set up to a lattice translation (equal ids: the same
    triangle of the quotient, whatever its winding), and ``(nt,)`` whether its winding is the reverse of
    its corners' canonical order."""
    c, s = mesh.tri_class, mesh.tri_shift
    _, corner_rank, _ = unique_rows(np.concatenate([c.reshape(-1, 1), s.reshape(-1, 3)], axis=1))
    order = np.argsort(corner_rank.reshape(-1, 3), axis=1)  # corners by class, then shift
    c_sorted = np.take_along_axis(c, order, axis=1)
    s_sorted = np.take_along_axis(s, order[..., None], axis=1)
    relative = (s_sorted - s_sorted[:, :1]).reshape(-1, 9)
    _, shape_id, _ = unique_rows(np.concatenate([c_sorted, relative], axis=1))
    # a permutation is a rotation (same winding) iff order[1] follows order[0] cyclically
    reversed_ = (order[:, 1] - order[:, 0]) % 3 != 1
    return shape_id, reversed_


def stack_count(mesh):
    """Number of triangles that repeat another one's corners (stacked walls)."""
    if len(mesh.tri_class) == 0:
        return 0
    shape_id, _ = _shape_ids(mesh)
    return int(len(shape_id) - len(np.unique(shape_id)))


def zero_area_count(mesh):
    """Number of triangles of zero area (:data:`ZERO_AREA`): three corners on one line, no wall at all."""
    edges = np.diff(mesh.corners()[:, [0, 1, 2, 0]], axis=1)
    twice_area = np.linalg.norm(np.cross(edges[:, 0], -edges[:, 2]), axis=1)
    return int(np.sum(twice_area <= ZERO_AREA * np.max(np.sum(edges**2, axis=2), axis=1)))


def free_edge_count(mesh):
    """Number of edges used by a single triangle (holes; a periodic foam has none)."""
    _, counts, _ = edge_counts(mesh)
    return int(np.sum(counts == 1))


def _merged_sides(members, reversed_, tri_group, group_sites):
    """The two cells on either side of a stack of coincident triangles ``members`` (the first is kept),
    in the kept triangle's winding: walls ``i|k`` and ``k|j`` of a collapsed region of cell ``k`` chain
    to ``i|j``. ``None`` if the chain has no two distinct ends (a collapsed wedge of one cell in another)."""
    flow = {}
    for t in members:
        i, j = group_sites[tri_group[t]]
        if reversed_[t] != reversed_[members[0]]:
            i, j = j, i
        flow[i] = flow.get(i, 0) + 1
        flow[j] = flow.get(j, 0) - 1
    source = [s for s, f in flow.items() if f == 1]
    sink = [s for s, f in flow.items() if f == -1]
    if len(source) == 1 and len(sink) == 1 and all(abs(f) <= 1 for f in flow.values()):
        return source[0], sink[0]
    return None


def merge_stacked(mesh, group_sites, same_site):
    """Make walls that merging laid onto each other one wall, and remove what that leaves hanging.

    Triangles with the same corners (up to a lattice translation, either winding) are coincident walls:
    the collapsed region of a cell thinner than the merge tolerance between two others. One is kept, as
    the wall between the cells on the stack's two sides (:func:`_merged_sides`; a new piece in
    ``group_sites``), unless those are copies of one site (``same_site(i, j)``) or not two distinct
    cells, when it keeps its own pair. The stack's other triangles are dropped, so the wall is counted
    once. Where a collapsed region ended in a fold (a thin wedge), the kept triangle then has an edge of
    its own: triangles with such a free edge are a fin of the merge's size and are removed until none is
    left, so the mesh never has a hole.

    Returns
    -------
    mesh : QuotientMesh
    group_sites : (ng', 2) int
        ``group_sites`` with the new pieces appended (``tri_group`` indexes it).
    """
    group_sites = np.asarray(group_sites)
    merged = pruned = 0
    if len(mesh.tri_class):
        shape_id, reversed_ = _shape_ids(mesh)
        order = np.argsort(shape_id, kind="stable")
        bounds = np.flatnonzero(np.diff(np.concatenate([[-1], shape_id[order], [-1]])))
        keep = np.ones(len(shape_id), dtype=bool)
        new_rows = {}
        group = mesh.tri_group.copy()
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            if hi - lo < 2:
                continue
            members = order[lo:hi].tolist()
            keep[members[1:]] = False
            merged += hi - lo - 1
            sides = _merged_sides(members, reversed_, mesh.tri_group, group_sites)
            if sides is None or same_site(*sides):
                continue
            key = (int(group[members[0]]),) + tuple(int(s) for s in sides)
            group[members[0]] = new_rows.setdefault(key, len(group_sites) + len(new_rows))
        if new_rows:
            group_sites = np.vstack([group_sites, [k[1:] for k in new_rows]])
        mesh.tri_group = group
        mesh = keep_triangles(mesh, keep)
        while len(mesh.tri_class):
            _, counts, inverse = edge_counts(mesh)
            fin = np.any(counts[inverse] == 1, axis=1)
            if not np.any(fin):
                break
            pruned += int(fin.sum())
            mesh = keep_triangles(mesh, ~fin)
    mesh.stats["stacked_merged"] = mesh.stats.get("stacked_merged", 0) + merged
    mesh.stats["fin_triangles_removed"] = mesh.stats.get("fin_triangles_removed", 0) + pruned
    return mesh, group_sites
