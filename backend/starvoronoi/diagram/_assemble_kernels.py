"""Numba kernels of the face assembly: edge splitting, loop chaining, loop simplification."""

import numpy as np
from numba import njit

from ._definitions import members_by_vertex

# Upper bound on the cells of the vertex grid used to find vertices on edges (a dense table of starts).
MAX_GRID_CELLS = 1 << 22


@njit(cache=True)
def _find_root(parent, v):
    """Union-find root of ``v``, halving the path on the way."""
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit(cache=True)
def _cell_hash(cx, cy, cz):
    # wraps around on overflow, which is fine for a hash; equal cells are confirmed by their coordinates
    return (cx * 73856093) ^ (cy * 19349663) ^ (cz * 83492791)


@njit(cache=True)
def _union_if_close(pos, parent, p, q, tol2):
    """Join points ``p`` and ``q`` if they lie within the weld distance."""
    if (pos[p, 0] - pos[q, 0]) ** 2 + (pos[p, 1] - pos[q, 1]) ** 2 + (pos[p, 2] - pos[q, 2]) ** 2 <= tol2:
        a, b = _find_root(parent, p), _find_root(parent, q)
        if a != b:
            parent[max(a, b)] = min(a, b)


@njit(cache=True)
def _grid_slot(head, cells, cx, cy, cz):
    """The slot of grid cell ``(cx, cy, cz)`` in an open-addressing table of each cell's last point
    (``head``, a power of two long; a cell is known by its point's ``cells`` row), or the empty slot
    where it would go."""
    mask = head.shape[0] - 1
    slot = _cell_hash(cx, cy, cz) & mask
    while head[slot] >= 0 and (cells[head[slot], 0] != cx or cells[head[slot], 1] != cy
                               or cells[head[slot], 2] != cz):
        slot = (slot + 1) & mask
    return slot


@njit(cache=True)
def weld_points(pos, tol):
    """Label points closer than ``tol`` (transitively) with one component id, numbered in order of each
    component's first point. Returns ``(n_components, component)``.

    Points are hashed into a grid of cells much larger than ``tol`` (a hash table of cells, each with the
    list of its points: no sort), so a point meets its partners in its own cell, and looks in a
    neighbouring cell only when it lies within ``tol`` of the border between them (a few percent of points).
    """
    n = pos.shape[0]
    component = np.empty(n, dtype=np.int64)
    if n == 0:
        return 0, component
    spacing = 64.0 * tol
    lo = np.empty(3)
    for d in range(3):
        lo[d] = pos[:, d].min()
    size = 16
    while size < 2 * n:
        size *= 2
    head = np.full(size, -1, dtype=np.int64)
    earlier = np.empty(n, dtype=np.int64)  # the point put in the same cell before this one, or -1
    cells = np.empty((n, 3), dtype=np.int64)
    parent = np.arange(n)
    tol2 = tol * tol
    for p in range(n):
        for d in range(3):
            cells[p, d] = np.int64((pos[p, d] - lo[d]) / spacing)
        slot = _grid_slot(head, cells, cells[p, 0], cells[p, 1], cells[p, 2])
        earlier[p] = head[slot]
        head[slot] = p
        q = earlier[p]
        while q >= 0:
            _union_if_close(pos, parent, p, q, tol2)
            q = earlier[q]
    low = np.empty(3, dtype=np.int64)
    high = np.empty(3, dtype=np.int64)
    for p in range(n):
        near_border = False
        for d in range(3):
            offset = pos[p, d] - lo[d] - cells[p, d] * spacing
            low[d] = -1 if offset <= tol else 0
            high[d] = 1 if offset >= spacing - tol else 0
            near_border = near_border or low[d] != 0 or high[d] != 0
        if not near_border:
            continue
        for dx in range(low[0], high[0] + 1):
            for dy in range(low[1], high[1] + 1):
                for dz in range(low[2], high[2] + 1):
                    if dx != 0 or dy != 0 or dz != 0:
                        slot = _grid_slot(head, cells, cells[p, 0] + dx, cells[p, 1] + dy, cells[p, 2] + dz)
                        q = head[slot]
                        while q >= 0:
                            _union_if_close(pos, parent, p, q, tol2)
                            q = earlier[q]
    # number the components in order of their first point
    root_label = np.full(n, -1, dtype=np.int64)
    n_components = 0
    for p in range(n):
        root = _find_root(parent, p)
        if root_label[root] < 0:
            root_label[root] = n_components
            n_components += 1
        component[p] = root_label[root]
    return n_components, component


@njit(cache=True)
def _parameter_on_segment(ax, ay, az, abx, aby, abz, length2, px, py, pz, tol2):
    """``t`` in (0, 1) where point ``p`` lies on the open segment from ``a`` along ``ab`` (squared length
    ``length2 > 0``) within distance ``sqrt(tol2)``, else -1. Scalar arguments: this runs for every
    (edge, candidate) pair, so it must neither allocate nor re-read the edge's end points."""
    avx, avy, avz = px - ax, py - ay, pz - az
    t = (avx * abx + avy * aby + avz * abz) / length2
    if t <= 0.0 or t >= 1.0:
        return -1.0
    ox, oy, oz = avx - t * abx, avy - t * aby, avz - t * abz
    return t if ox * ox + oy * oy + oz * oz <= tol2 else -1.0


@njit(cache=True)
def _segment_parameter(pos, a, b, v, tol):
    """``t`` in (0, 1) where vertex ``v`` lies on the open segment ``a -> b`` within ``tol``, else -1."""
    abx, aby, abz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
    length2 = abx * abx + aby * aby + abz * abz
    if length2 == 0.0:
        return -1.0
    return _parameter_on_segment(pos[a, 0], pos[a, 1], pos[a, 2], abx, aby, abz, length2, pos[v, 0], pos[v, 1],
                                 pos[v, 2], tol * tol)


@njit(cache=True)
def _grown(out_from, out_to, out_tag, extra):
    """The three output buffers with room for at least ``extra`` more rows (doubling)."""
    grow = out_from.shape[0] + extra
    return (np.concatenate((out_from, np.empty(grow, dtype=np.int64))),
            np.concatenate((out_to, np.empty(grow, dtype=np.int64))),
            np.concatenate((out_tag, np.empty(grow, dtype=np.int64))))


@njit(cache=True)
def _emit_split(out_from, out_to, out_tag, m, a, b, tag, found_v, found_t, n_found):
    """Write the edge ``a -> b`` split at the found vertices (in order of ``t``) from row ``m``; returns the
    next free row. The caller makes room first (see ``_grown``).

    Buffers are passed in and never returned by the per-edge helpers: reassigning arrays inside the hot
    loops would make every iteration pay for reference counting.
    """
    prev = a
    if n_found > 0:  # (the common unsplit edge must not pay for a sort)
        order = np.argsort(found_t[:n_found])
        for j in range(n_found):
            v = found_v[order[j]]
            out_from[m], out_to[m], out_tag[m] = prev, v, tag
            m += 1
            prev = v
    out_from[m], out_to[m], out_tag[m] = prev, b, tag
    return m + 1


@njit(cache=True)
def _add_found(found_v, found_t, n_found, v, t):
    """Record vertex ``v`` at parameter ``t`` once (the caller sized the buffers); returns the count."""
    for j in range(n_found):
        if found_v[j] == v:
            return n_found
    found_v[n_found] = v
    found_t[n_found] = t
    return n_found + 1


@njit(cache=True, inline="always")
def _vertices_on_edge(pos, a, b, abx, aby, abz, length2, cand_vertex, cand_pos, k0, k1, tol2, found_v, found_t,
                      n_found):
    """Record the candidates ``k0 <= k < k1`` (vertex ``cand_vertex[k]`` at ``cand_pos[k]``) lying inside the
    edge ``a -> b`` (direction ``ab``, squared length ``length2 > 0``); returns the new count.

    Inlined: it runs once per edge and grid cell, and a real call passing arrays pays reference counting.
    """
    for k in range(k0, k1):
        v = cand_vertex[k]
        if v == a or v == b:
            continue
        t = _parameter_on_segment(pos[a, 0], pos[a, 1], pos[a, 2], abx, aby, abz, length2, cand_pos[k, 0],
                                  cand_pos[k, 1], cand_pos[k, 2], tol2)
        if t > 0.0:
            n_found = _add_found(found_v, found_t, n_found, v, t)
    return n_found


@njit(cache=True)
def _grid_keys(cells, dims):
    return (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]


@njit(cache=True)
def vertex_grid(pos, he_from, he_to, vertex_mask, tol):
    """The masked vertices bucketed for :func:`split_edges_on_grid`: ``(lo, spacing, dims, cell_start,
    grid_vertex, grid_pos)``, the vertices of cell ``key`` being rows ``cell_start[key]:cell_start[key + 1]``
    of ``grid_vertex``/``grid_pos`` (contiguous, so the queries stream through memory)."""
    n_edges = he_from.shape[0]
    candidates = np.nonzero(vertex_mask)[0]
    lo = np.zeros(3)
    hi = np.zeros(3)
    if candidates.shape[0] > 0:
        for d in range(3):
            lo[d] = pos[candidates, d].min() - tol
            hi[d] = pos[candidates, d].max() + tol
    # grid spacing: twice the mean edge length, coarser if the grid would exceed MAX_GRID_CELLS cells
    total = 0.0
    for e in range(n_edges):
        a, b = he_from[e], he_to[e]
        total += np.sqrt((pos[b, 0] - pos[a, 0]) ** 2 + (pos[b, 1] - pos[a, 1]) ** 2 + (pos[b, 2] - pos[a, 2]) ** 2)
    volume = max((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]), 1e-300)
    spacing = max(2.0 * total / max(n_edges, 1), 10.0 * tol, (volume / MAX_GRID_CELLS) ** (1.0 / 3.0))
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = max(1, min(int((hi[d] - lo[d]) / spacing) + 1, MAX_GRID_CELLS))
    cells = np.empty((candidates.shape[0], 3), dtype=np.int64)
    for c in range(candidates.shape[0]):
        for d in range(3):
            cells[c, d] = min(dims[d] - 1, max(0, int((pos[candidates[c], d] - lo[d]) / spacing)))
    keys = _grid_keys(cells, dims)
    order = np.argsort(keys)
    cell_start = np.searchsorted(keys[order], np.arange(dims[0] * dims[1] * dims[2] + 1))
    grid_vertex = candidates[order]
    return lo, spacing, dims, cell_start, grid_vertex, pos[grid_vertex]


@njit(cache=True, nogil=True)
def split_edges_on_grid(pos, he_from, he_to, he_tag, lo, spacing, dims, cell_start, grid_vertex, grid_pos, tol):
    """Split every half-edge at the vertices of the grid (:func:`vertex_grid`) lying strictly inside it
    (within ``tol``).

    Sub-edges come out in input order, each edge's pieces from its start to its end, carrying the tag.
    """
    n_edges = he_from.shape[0]
    tol2 = tol * tol
    out_from = np.empty(n_edges + 16, dtype=np.int64)
    out_to = np.empty(n_edges + 16, dtype=np.int64)
    out_tag = np.empty(n_edges + 16, dtype=np.int64)
    m = np.int64(0)  # not a literal 0: Numba would compile _emit_split once more for it
    found_v = np.empty(64, dtype=np.int64)
    found_t = np.empty(64)
    c_lo = np.empty(3, dtype=np.int64)
    c_hi = np.empty(3, dtype=np.int64)
    for e in range(n_edges):
        a, b = he_from[e], he_to[e]
        n_found = np.int64(0)
        abx, aby, abz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
        length2 = abx * abx + aby * aby + abz * abz
        if length2 > 0.0 and grid_vertex.shape[0] > 0:
            for d in range(3):
                c_lo[d] = min(dims[d] - 1, max(0, int((min(pos[a, d], pos[b, d]) - tol - lo[d]) / spacing)))
                c_hi[d] = min(dims[d] - 1, max(0, int((max(pos[a, d], pos[b, d]) + tol - lo[d]) / spacing)))
            reachable = 0
            for x in range(c_lo[0], c_hi[0] + 1):
                for y in range(c_lo[1], c_hi[1] + 1):
                    key = (x * dims[1] + y) * dims[2]
                    reachable += cell_start[key + c_hi[2] + 1] - cell_start[key + c_lo[2]]
            if reachable > found_v.shape[0]:
                found_v = np.empty(2 * reachable, dtype=np.int64)
                found_t = np.empty(2 * reachable)
            for x in range(c_lo[0], c_hi[0] + 1):
                for y in range(c_lo[1], c_hi[1] + 1):
                    for z in range(c_lo[2], c_hi[2] + 1):
                        key = (x * dims[1] + y) * dims[2] + z
                        n_found = _vertices_on_edge(pos, a, b, abx, aby, abz, length2, grid_vertex, grid_pos,
                                                    cell_start[key], cell_start[key + 1], tol2, found_v, found_t,
                                                    n_found)
        if m + n_found + 1 > out_from.shape[0]:
            out_from, out_to, out_tag = _grown(out_from, out_to, out_tag, n_found + 1)
        m = _emit_split(out_from, out_to, out_tag, m, a, b, he_tag[e], found_v, found_t, n_found)
    return out_from[:m].copy(), out_to[:m].copy(), out_tag[:m].copy()


@njit(cache=True)
def chain_loops(pos, he_from, he_to, he_group, group_normal):
    """Chain each group's boundary half-edges into closed loops.

    Where a group's boundary touches itself (several outgoing edges at a vertex), the leftmost turn is
    taken, which keeps the region on the left and its loops simple.
    Returns ``(loops_start, loops_vertex, loops_group)``.
    """
    n = he_from.shape[0]
    order = np.argsort(he_group * (he_from.max() + 1 if n else 1) + he_from)
    used = np.zeros(n, dtype=np.bool_)
    loops_start = [0]
    loops_vertex = []
    loops_group = []
    # position of each half-edge in sorted order, to find outgoing edges of (group, vertex) quickly
    sorted_key = np.empty(n, dtype=np.int64)
    base = he_from.max() + 1 if n else 1
    for k in range(n):
        e = order[k]
        sorted_key[k] = he_group[e] * base + he_from[e]
    for k0 in range(n):
        start = order[k0]
        if used[start]:
            continue
        g = he_group[start]
        e = start
        count = 0
        while True:
            used[e] = True
            loops_vertex.append(he_from[e])
            count += 1
            v = he_to[e]
            key = g * base + v
            k = np.searchsorted(sorted_key, key)
            best = -1
            best_turn = -10.0
            while k < n and sorted_key[k] == key:
                cand = order[k]
                k += 1
                if used[cand] and cand != start:
                    continue
                turn = np.arctan2(_turn(pos, he_from[e], v, he_to[cand], group_normal, g),
                                  _dot_edges(pos, he_from[e], v, he_to[cand]))
                if turn > best_turn:
                    best_turn = turn
                    best = cand
            if best < 0 or best == start or count > n:
                break
            e = best
        loops_start.append(len(loops_vertex))
        loops_group.append(g)
    return np.array(loops_start, dtype=np.int64), np.array(loops_vertex, dtype=np.int64), \
        np.array(loops_group, dtype=np.int64)


@njit(cache=True)
def _turn(pos, a, b, c, normal, g):
    """``((b - a) x (c - b)) . normal[g]``: twice the signed area of the corner ``a, b, c`` seen along the
    group normal (positive = left turn). Scalar arithmetic on indices: these run per corner and candidate."""
    ux, uy, uz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
    vx, vy, vz = pos[c, 0] - pos[b, 0], pos[c, 1] - pos[b, 1], pos[c, 2] - pos[b, 2]
    return (uy * vz - uz * vy) * normal[g, 0] + (uz * vx - ux * vz) * normal[g, 1] \
        + (ux * vy - uy * vx) * normal[g, 2]


@njit(cache=True)
def _dot_edges(pos, a, b, c):
    """``(b - a) . (c - b)``."""
    return (pos[b, 0] - pos[a, 0]) * (pos[c, 0] - pos[b, 0]) + (pos[b, 1] - pos[a, 1]) * (pos[c, 1] - pos[b, 1]) \
        + (pos[b, 2] - pos[a, 2]) * (pos[c, 2] - pos[b, 2])


@njit(cache=True)
def _distance2(pos, a, b):
    return (pos[b, 0] - pos[a, 0]) ** 2 + (pos[b, 1] - pos[a, 1]) ** 2 + (pos[b, 2] - pos[a, 2]) ** 2


@njit(cache=True)
def _straight(pos, a, v, b, tol):
    """Whether ``v`` lies on the segment from ``a`` to ``b`` (within ``tol``)."""
    if _distance2(pos, a, b) == 0.0:
        return True
    return _segment_parameter(pos, a, b, v, tol) > 0.0


@njit(cache=True)
def simplify_loops(pos, loops_start, loops_vertex, protected, tol):
    """Drop loop vertices where the loop runs straight through them, unless protected.

    Loops left with fewer than three vertices become empty.
    """
    out_start = [0]
    out_vertex = []
    for loop in range(loops_start.shape[0] - 1):
        s, e = loops_start[loop], loops_start[loop + 1]
        m = e - s
        ring = loops_vertex[s:e]
        # start from a corner, which is certainly kept
        first = -1
        for k in range(m):
            if protected[ring[k]] or not _straight(pos, ring[(k - 1) % m], ring[k], ring[(k + 1) % m], tol):
                first = k
                break
        if first >= 0 and m >= 3:
            kept = [ring[first]]
            for step in range(1, m):
                k = (first + step) % m
                v = ring[k]
                nxt = ring[(k + 1) % m]
                if protected[v] or not _straight(pos, kept[-1], v, nxt, tol):
                    kept.append(v)
            if len(kept) >= 3:
                for v in kept:
                    out_vertex.append(v)
        out_start.append(len(out_vertex))
    return np.array(out_start, dtype=np.int64), np.array(out_vertex, dtype=np.int64)


@njit(cache=True)
def untangle_loops(loops_start, loops_vertex, n_vertices):
    """Loops made simple again after their edges were split at the vertices lying on them.

    Splitting an edge at a vertex within the weld distance of it can route a loop through a vertex it already
    visits (the face is narrower than the weld distance there): back and forth along one edge (a spike,
    ``a -> b -> a``) or through one vertex twice (a pinch). Each stretch of a loop from a vertex back to it is
    cut off as a loop of its own; one of two vertices is a spike, whose half-edges cancel, and is dropped.
    The loops keep their half-edges (up to the cancelled pairs), so the cells stay closed.

    Returns ``(start, vertex, origin)``: the simple loops and the input loop each came from.
    """
    out_start = [0]
    out_vertex = []
    out_origin = []
    on_stack = np.full(n_vertices, -1, dtype=np.int64)  # position of each vertex on the stack, -1 if absent
    stack = np.empty(max(1, loops_vertex.shape[0]), dtype=np.int64)
    for loop in range(loops_start.shape[0] - 1):
        n = 0
        for k in range(loops_start[loop], loops_start[loop + 1]):
            v = loops_vertex[k]
            j = on_stack[v]
            if j < 0:
                stack[n] = v
                on_stack[v] = n
                n += 1
                continue
            # back at v: the stretch since is a loop of its own (none for a repeated vertex, a spike for two)
            if n - j >= 3:
                for q in range(j, n):
                    out_vertex.append(stack[q])
                out_start.append(len(out_vertex))
                out_origin.append(loop)
            for q in range(j + 1, n):
                on_stack[stack[q]] = -1
            n = j + 1
        for q in range(n):
            on_stack[stack[q]] = -1
        if n >= 3:
            for q in range(n):
                out_vertex.append(stack[q])
            out_start.append(len(out_vertex))
            out_origin.append(loop)
    return np.array(out_start, dtype=np.int64), np.array(out_vertex, dtype=np.int64), \
        np.array(out_origin, dtype=np.int64)


@njit(cache=True)
def _sorted3(a, b, c):
    """The three integers in increasing order."""
    if a > b:
        a, b = b, a
    if b > c:
        b, c = c, b
    if a > b:
        a, b = b, a
    return a, b, c


@njit(cache=True)
def repeated_triangles(triangles):
    """Whether each triangle's vertex set is that of another triangle too (an open-addressing hash table of
    the sorted vertex triples: one pass, as this runs on every diagram and repeats are rare)."""
    nt = triangles.shape[0]
    size = 16
    while size < 2 * nt:
        size *= 2
    table = np.full(size, -1, dtype=np.int64)
    repeated = np.zeros(nt, dtype=np.bool_)
    for t in range(nt):
        a, b, c = _sorted3(triangles[t, 0], triangles[t, 1], triangles[t, 2])
        slot = _cell_hash(a, b, c) & (size - 1)
        while True:
            other = table[slot]
            if other < 0:
                table[slot] = t
                break
            if _sorted3(triangles[other, 0], triangles[other, 1], triangles[other, 2]) == (a, b, c):
                repeated[t] = True
                repeated[other] = True
                break
            slot = (slot + 1) & (size - 1)
    return repeated


@njit(cache=True)
def shared_group_edges(triangles, groups, n_vertices):
    """Which triangle edges (``3 t + k``: corner ``k`` to ``k + 1``) another triangle of the same group has
    too, either way round: the diagonals a group's triangulation drew. The edges are bucketed by their
    lower vertex (a counting sort), and each bucket compared within itself."""
    n_edges = 3 * triangles.shape[0]
    low = np.empty(n_edges, dtype=np.int64)
    high = np.empty(n_edges, dtype=np.int64)
    for t in range(triangles.shape[0]):
        for k in range(3):
            a, b = triangles[t, k], triangles[t, (k + 1) % 3]
            low[3 * t + k], high[3 * t + k] = min(a, b), max(a, b)
    first, bucket = members_by_vertex(low, n_vertices)
    shared = np.zeros(n_edges, dtype=np.bool_)
    for v in range(n_vertices):
        for r in range(first[v], first[v + 1]):
            e = bucket[r]
            for q in range(r + 1, first[v + 1]):
                o = bucket[q]
                if high[o] == high[e] and groups[o // 3] == groups[e // 3]:
                    shared[e] = True
                    shared[o] = True
    return shared


@njit(cache=True, inline="always")
def _add_use(first, key, sign, a, b, cell, n_vertices):
    """Record the use ``a -> b`` of an edge by a cell's surface in the bucket of its lower vertex."""
    low, high = (a, b) if a < b else (b, a)
    r = first[low]
    first[low] += 1
    key[r] = cell * n_vertices + high
    sign[r] = 1 if a < b else -1


@njit(cache=True)
def unpaired_cell_edges(interfaces, interface_sites, boundary, boundary_sites, n_vertices):
    """How many edges of the cells' surfaces are not closed: undirected edges whose uses ``a -> b`` and
    ``b -> a`` by one cell's triangles do not balance (an interface runs out of its first cell, into its
    second; a boundary triangle out of its cell).

    The uses are bucketed by their lower vertex (a counting sort: this runs on every diagram); each bucket,
    a few dozen uses, is sorted by (cell, higher vertex) and its runs summed.
    """
    first = np.zeros(n_vertices + 1, dtype=np.int64)
    for tris, copies in ((interfaces, 2), (boundary, 1)):
        for t in range(tris.shape[0]):
            for k in range(3):
                first[min(tris[t, k], tris[t, (k + 1) % 3]) + 1] += copies
    for v in range(n_vertices):
        first[v + 1] += first[v]
    n_uses = first[n_vertices]
    fill = first[:-1].copy()
    key = np.empty(n_uses, dtype=np.int64)
    sign = np.empty(n_uses, dtype=np.int64)
    for t in range(interfaces.shape[0]):
        for k in range(3):
            a, b = interfaces[t, k], interfaces[t, (k + 1) % 3]
            _add_use(fill, key, sign, a, b, interface_sites[t, 0], n_vertices)
            _add_use(fill, key, sign, b, a, interface_sites[t, 1], n_vertices)
    for t in range(boundary.shape[0]):
        for k in range(3):
            _add_use(fill, key, sign, boundary[t, k], boundary[t, (k + 1) % 3], boundary_sites[t], n_vertices)
    unpaired = 0
    for v in range(n_vertices):
        s, e = first[v], first[v + 1]
        for r in range(s + 1, e):  # insertion sort: buckets are small
            q = r
            while q > s and key[q - 1] > key[q]:
                key[q - 1], key[q] = key[q], key[q - 1]
                sign[q - 1], sign[q] = sign[q], sign[q - 1]
                q -= 1
        r = s
        while r < e:
            balance = 0
            q = r
            while q < e and key[q] == key[r]:
                balance += sign[q]
                q += 1
            if balance != 0:
                unpaired += 1
            r = q
    return unpaired


@njit(cache=True)
def flat_triangles(pos, triangles, flatness):
    """How many triangles have twice their area at most ``flatness`` x their longest edge squared."""
    flat = 0
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ux, uy, uz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
        vx, vy, vz = pos[c, 0] - pos[a, 0], pos[c, 1] - pos[a, 1], pos[c, 2] - pos[a, 2]
        twice_area = np.sqrt((uy * vz - uz * vy) ** 2 + (uz * vx - ux * vz) ** 2 + (ux * vy - uy * vx) ** 2)
        longest = max(_distance2(pos, a, b), max(_distance2(pos, b, c), _distance2(pos, c, a)))
        if twice_area <= flatness * longest:
            flat += 1
    return flat


@njit(cache=True)
def _in_triangle(pos, p, a, b, c, normal, g):
    """Whether vertex ``p`` lies inside or on triangle ``abc`` (counter-clockwise around ``normal[g]``)."""
    return (_turn(pos, a, b, p, normal, g) >= 0.0 and _turn(pos, b, c, p, normal, g) >= 0.0
            and _turn(pos, c, a, p, normal, g) >= 0.0)


@njit(cache=True)
def _clip_ears(pos, ring, normal, tris, tri_group, n_tris, g, tol):
    """Ear-clip one simple counter-clockwise loop (collinear vertices allowed); fattest ear first.

    An ear is a strictly convex corner whose triangle holds no other loop vertex, not even on its edges,
    so no triangle has zero area and the diagonals never pass through a vertex. The loop's triangles
    (group ``g``) go to rows ``n_tris, n_tris + 1, ...`` of ``tris``; returns the new count of rows, or
    ``n_tris`` (the rows written are left to be overwritten) if the loop cannot be finished that way.
    """
    m = ring.shape[0]
    prev = np.empty(m, dtype=np.int64)
    nxt = np.empty(m, dtype=np.int64)
    for k in range(m):
        prev[k] = (k - 1) % m
        nxt[k] = (k + 1) % m
    alive = np.ones(m, dtype=np.bool_)
    n = n_tris
    for _ in range(m - 2):
        best = -1
        best_quality = 0.0
        for k in range(m):
            if not alive[k]:
                continue
            a, b, c = ring[prev[k]], ring[k], ring[nxt[k]]
            area2 = _turn(pos, a, b, c, normal, g)
            longest = max(_distance2(pos, a, b), max(_distance2(pos, b, c), _distance2(pos, c, a)))
            if area2 <= 1e-12 * longest or _straight(pos, a, b, c, tol):
                continue  # flat (within the weld tolerance too) or reflex corner
            quality = area2 / longest
            if quality <= best_quality:
                continue
            empty = True
            for j in range(m):
                if alive[j] and j != k and j != prev[k] and j != nxt[k] \
                        and ring[j] != ring[prev[k]] and ring[j] != ring[nxt[k]] and ring[j] != ring[k]:
                    # nor within tol of the new diagonal: that would be a T-junction within tolerance
                    if _in_triangle(pos, ring[j], a, b, c, normal, g) or _straight(pos, a, ring[j], c, tol):
                        empty = False
                        break
            if empty:
                best_quality = quality
                best = k
        if best < 0:
            return n_tris
        tris[n, 0], tris[n, 1], tris[n, 2] = ring[prev[best]], ring[best], ring[nxt[best]]
        tri_group[n] = g
        n += 1
        p, q = prev[best], nxt[best]
        nxt[p] = q
        prev[q] = p
        alive[best] = False
    return n


@njit(cache=True)
def triangulate_loops(pos, loops_start, loops_vertex, loops_group, group_normal, n_groups, tol):
    """Triangulate every group whose loops are all counter-clockwise (no holes) by ear clipping.

    Returns ``(triangles, triangle_group, handled)``; groups not ``handled`` (holes, or a loop ear clipping
    cannot finish) are left to a general triangulator.
    """
    handled = np.ones(n_groups, dtype=np.bool_)
    present = np.zeros(n_groups, dtype=np.bool_)
    n_rows = np.int64(0)  # a loop of m vertices gives m - 2 triangles
    for loop in range(loops_start.shape[0] - 1):
        s, e = loops_start[loop], loops_start[loop + 1]
        if e - s < 3:
            continue
        n_rows += e - s - 2
        g = loops_group[loop]
        present[g] = True
        # twice the loop's area along the normal: the sum of its corners' turns about its first vertex
        twice_area = 0.0
        for k in range(s + 1, e - 1):
            twice_area += _turn(pos, loops_vertex[s], loops_vertex[k], loops_vertex[k + 1], group_normal, g)
        if twice_area <= 0.0:
            handled[g] = False  # a hole
    out = np.empty((n_rows, 3), dtype=np.int64)
    out_group = np.empty(n_rows, dtype=np.int64)
    n_tris = np.int64(0)
    for loop in range(loops_start.shape[0] - 1):
        s, e = loops_start[loop], loops_start[loop + 1]
        g = loops_group[loop]
        if e - s < 3 or not handled[g]:
            continue
        n = _clip_ears(pos, loops_vertex[s:e], group_normal, out, out_group, n_tris, g, tol)
        if n == n_tris:
            handled[g] = False
        n_tris = n
    # drop the triangles of groups that a later loop left unhandled (rows kept in order)
    m = 0
    for t in range(n_tris):
        if handled[out_group[t]]:
            out[m, 0], out[m, 1], out[m, 2] = out[t, 0], out[t, 1], out[t, 2]
            out_group[m] = out_group[t]
            m += 1
    return out[:m], out_group[:m], handled & present


@njit(cache=True, nogil=True)
def split_edges_within_groups(pos, he_from, he_to, he_group, tol):
    """Split every half-edge at the vertices of its own group lying strictly inside it (within ``tol``).

    Input half-edges must be sorted by group; sub-edges come out in input order, carrying the group.
    Groups are small, so each edge is tested against its group's vertices directly.
    """
    n = he_from.shape[0]
    out_from = np.empty(n + 16, dtype=np.int64)
    out_to = np.empty(n + 16, dtype=np.int64)
    out_group = np.empty(n + 16, dtype=np.int64)
    m = np.int64(0)  # not a literal 0: Numba would compile _emit_split once more for it
    found_v = np.empty(64, dtype=np.int64)
    found_t = np.empty(64)
    # the group's candidate vertices, copied contiguously: each is tested against every edge of the group
    group_vertex = np.empty(64, dtype=np.int64)
    group_pos = np.empty((64, 3))
    tol2 = tol * tol
    g0 = 0
    while g0 < n:
        g1 = g0
        while g1 < n and he_group[g1] == he_group[g0]:
            g1 += 1
        if g1 - g0 > group_pos.shape[0]:
            group_vertex = np.empty(2 * (g1 - g0), dtype=np.int64)
            group_pos = np.empty((2 * (g1 - g0), 3))
            found_v = np.empty(2 * (g1 - g0), dtype=np.int64)
            found_t = np.empty(2 * (g1 - g0))
        for c in range(g0, g1):
            group_vertex[c - g0] = he_from[c]
            for d in range(3):
                group_pos[c - g0, d] = pos[he_from[c], d]
        for e in range(g0, g1):
            a, b = he_from[e], he_to[e]
            n_found = np.int64(0)
            abx, aby, abz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
            length2 = abx * abx + aby * aby + abz * abz
            if length2 > 0.0:
                n_found = _vertices_on_edge(pos, a, b, abx, aby, abz, length2, group_vertex, group_pos, 0, g1 - g0,
                                            tol2, found_v, found_t, n_found)
            if m + n_found + 1 > out_from.shape[0]:
                out_from, out_to, out_group = _grown(out_from, out_to, out_group, n_found + 1)
            m = _emit_split(out_from, out_to, out_group, m, a, b, he_group[e], found_v, found_t, n_found)
        g0 = g1
    return out_from[:m].copy(), out_to[:m].copy(), out_group[:m].copy()


@njit(cache=True, nogil=True)
def surplus_half_edges(he_from, he_to, he_group):
    """Which half-edges remain when, within each group, opposite half-edges cancel one for one (the edges
    the group's polygons share); of several equal half-edges, the first ones in input order remain.

    Input sorted by group. Groups are small, so each half-edge is compared with its group directly.
    """
    n = he_from.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    g0 = 0
    while g0 < n:
        g1 = g0
        while g1 < n and he_group[g1] == he_group[g0]:
            g1 += 1
        for e in range(g0, g1):
            same = 0
            earlier = 0
            opposite = 0
            for c in range(g0, g1):
                if he_from[c] == he_from[e] and he_to[c] == he_to[e]:
                    same += 1
                    if c < e:
                        earlier += 1
                elif he_from[c] == he_to[e] and he_to[c] == he_from[e]:
                    opposite += 1
            keep[e] = earlier < same - min(same, opposite)
        g0 = g1
    return keep
