"""Convex polytopes and their clipping by half-spaces (Numba kernels).

A polytope is a tuple of plain arrays ``(pos, vertex_planes, face_plane, face_start, face_vertices)``:

- ``pos (nv, 3)``: vertex positions;
- ``vertex_planes (nv, 3)``: ids of three planes through the vertex (its provenance, so every vertex
  can later be recomputed, and differentiated, from closed-form planes);
- ``face_plane (nf,)``: the id of the plane each face lies on;
- ``face_start (nf + 1,)``, ``face_vertices``: each face's vertex loop, counter-clockwise seen from outside.

Clipping is Sutherland–Hodgman on every face loop plus a cap face on the cutting plane. Vertices within
``tol`` of the plane count as on it, so a plane that only touches the polytope (the normal case in lattices)
leaves it unchanged instead of creating slivers.
"""

import numpy as np
from numba import njit

from starvoronoi.diagram._status import CLIP_CUT, CLIP_EMPTY, CLIP_INCONSISTENT, CLIP_UNCHANGED

_EMPTY_POS = np.zeros((0, 3))


@njit(cache=True)
def box_polytope(lo, hi, plane_ids):
    """The box ``[lo, hi]`` as a polytope; ``plane_ids`` are the ids of its -x, +x, -y, +y, -z, +z faces."""
    pos = np.empty((8, 3))
    for v in range(8):
        pos[v, 0] = hi[0] if v & 1 else lo[0]
        pos[v, 1] = hi[1] if v & 2 else lo[1]
        pos[v, 2] = hi[2] if v & 4 else lo[2]
    vertex_planes = np.empty((8, 3), dtype=np.int64)
    for v in range(8):
        vertex_planes[v, 0] = plane_ids[1] if v & 1 else plane_ids[0]
        vertex_planes[v, 1] = plane_ids[3] if v & 2 else plane_ids[2]
        vertex_planes[v, 2] = plane_ids[5] if v & 4 else plane_ids[4]
    # loops counter-clockwise seen from outside
    loops = np.array([[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4],
                      [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]], dtype=np.int64)
    face_plane = plane_ids.copy()
    face_start = np.arange(0, 28, 4).astype(np.int64)
    face_vertices = loops.ravel().copy()
    return pos, vertex_planes, face_plane, face_start, face_vertices


# A stack of polytopes is one set of growable arrays instead of a ``numba.typed.List`` of tuples (whose
# list and reference-counting code took seconds to compile): ``(pos, vertex_planes, face_plane,
# face_start, face_vertices, start, tags)`` holds the polytopes' arrays end to end, entry ``p``'s rows
# from ``start[p] = (vertex, face, face-vertex)`` to ``start[p + 1]`` (its ``face_start``, with
# ``nf + 1`` values, from ``start[p, 1] + p``), and three integer tags per entry. The count of
# entries is kept by the caller.


@njit(cache=True)
def polytope_stack(capacity):
    """An empty polytope stack with room for ``capacity`` boxes (it grows when needed)."""
    return (np.empty((8 * capacity, 3)), np.empty((8 * capacity, 3), dtype=np.int64),
            np.empty(6 * capacity, dtype=np.int64), np.empty(7 * capacity, dtype=np.int64),
            np.empty(24 * capacity, dtype=np.int64), np.zeros((capacity + 1, 3), dtype=np.int64),
            np.empty((capacity, 3), dtype=np.int64))


@njit(cache=True)
def _grown_stack(stack, n, nv, nf, nk):
    """The ``n`` entries of ``stack`` copied into a stack with room for one more of ``nv`` vertices,
    ``nf`` faces and ``nk`` face vertices (capacities at least doubled)."""
    pos, vertex_planes, face_plane, face_start, face_vertices, start, tags = stack
    v, f, k = start[n, 0], start[n, 1], start[n, 2]
    rows_v = max(2 * pos.shape[0], v + nv)
    rows_f = max(2 * face_plane.shape[0], f + nf)
    rows_k = max(2 * face_vertices.shape[0], k + nk)
    entries = max(2 * tags.shape[0], n + 1)
    grown = (np.empty((rows_v, 3)), np.empty((rows_v, 3), dtype=np.int64), np.empty(rows_f, dtype=np.int64),
             np.empty(rows_f + entries, dtype=np.int64), np.empty(rows_k, dtype=np.int64),
             np.zeros((entries + 1, 3), dtype=np.int64), np.empty((entries, 3), dtype=np.int64))
    for r in range(v):
        for d in range(3):
            grown[0][r, d] = pos[r, d]
            grown[1][r, d] = vertex_planes[r, d]
    for r in range(f):
        grown[2][r] = face_plane[r]
    for r in range(f + n):
        grown[3][r] = face_start[r]
    for r in range(k):
        grown[4][r] = face_vertices[r]
    for r in range(n + 1):
        for d in range(3):
            grown[5][r, d] = start[r, d]
    for r in range(n):
        for d in range(3):
            grown[6][r, d] = tags[r, d]
    return grown


@njit(cache=True)
def push_polytope(stack, n, poly, tag0, tag1, tag2):
    """Store ``poly`` (copied) and its tags as entry ``n``; returns the stack, reallocated if it was full."""
    pos, vertex_planes, face_plane, face_start, face_vertices = poly
    nv, nf, nk = pos.shape[0], face_plane.shape[0], face_vertices.shape[0]
    v, f, k = stack[5][n, 0], stack[5][n, 1], stack[5][n, 2]
    if (v + nv > stack[0].shape[0] or f + nf > stack[2].shape[0] or f + n + nf + 1 > stack[3].shape[0]
            or k + nk > stack[4].shape[0] or n + 1 > stack[6].shape[0]):
        stack = _grown_stack(stack, n, nv, nf, nk)
    s_pos, s_vertex_planes, s_face_plane, s_face_start, s_face_vertices, start, tags = stack
    for r in range(nv):
        for d in range(3):
            s_pos[v + r, d] = pos[r, d]
            s_vertex_planes[v + r, d] = vertex_planes[r, d]
    for r in range(nf):
        s_face_plane[f + r] = face_plane[r]
    for r in range(nf + 1):
        s_face_start[f + n + r] = face_start[r]
    for r in range(nk):
        s_face_vertices[k + r] = face_vertices[r]
    start[n + 1, 0], start[n + 1, 1], start[n + 1, 2] = v + nv, f + nf, k + nk
    tags[n, 0], tags[n, 1], tags[n, 2] = tag0, tag1, tag2
    return stack


@njit(cache=True)
def polytope_at(stack, p):
    """Entry ``p`` of a polytope stack as a polytope of views into the stack's arrays (valid until the
    entry is overwritten)."""
    pos, vertex_planes, face_plane, face_start, face_vertices, start, _ = stack
    v0, f0, k0 = start[p, 0], start[p, 1], start[p, 2]
    v1, f1, k1 = start[p + 1, 0], start[p + 1, 1], start[p + 1, 2]
    return (pos[v0:v1], vertex_planes[v0:v1], face_plane[f0:f1], face_start[f0 + p:f1 + p + 1],
            face_vertices[k0:k1])


@njit(cache=True)
def clip_workspace(rows):
    """Scratch arrays for :func:`clip`, reused across calls: a clip runs thousands of times per cell, and
    allocating its temporaries each time would cost more than its arithmetic. ``rows`` bounds the vertex
    and half-edge counts of the polytopes clipped (a larger one gets a temporary workspace)."""
    index = np.empty((12, rows), dtype=np.int64)
    flags = np.empty((3, rows), dtype=np.bool_)
    return np.empty(rows), np.empty((rows, 3)), np.empty((rows, 3), dtype=np.int64), index, flags


# How much coarser the on-plane band gets when a clip must be retried (see ``clip``); the band stays
# below ``config.VERTEX_MERGE_REL_DIAGONAL`` for the default ``CLIP_BAND_REL_DIAGONAL``.
RETRY_TOLERANCE_FACTOR = 8.0


@njit(cache=True)
def clip(poly, normal, offset, plane_id, tol, workspace):
    """Keep the part of ``poly`` where ``normal . x + offset <= 0``.

    ``workspace`` comes from :func:`clip_workspace`. Returns ``(status, polytope)``, the status a
    ``_status.ClipStatus``: unchanged (the input is returned), cut, empty (nothing strictly inside), or
    inconsistent (the cap could not be closed: numerically inconsistent input).

    A vertex just beyond the on-plane band (a sliver of the tolerance's thickness) can leave the cap
    without a closed loop; then the classification is redone once with a coarser band, which counts that
    vertex as on the plane.
    """
    status, result = _clip_with_band(poly, normal, offset, plane_id, tol, workspace)
    if status == CLIP_INCONSISTENT:
        status, result = _clip_with_band(poly, normal, offset, plane_id, tol * RETRY_TOLERANCE_FACTOR,
                                         workspace)
    return status, result


@njit(cache=True)
def _clip_with_band(poly, normal, offset, plane_id, tol, workspace):
    """:func:`clip` with vertices within ``tol`` of the plane counted as on it."""
    pos, vertex_planes, face_plane, face_start, face_vertices = poly
    nv = pos.shape[0]
    nf = face_plane.shape[0]
    n_fv = face_vertices.shape[0]
    # at most one new vertex per edge; face loops gain at most two vertices each, the cap one per edge
    rows = max(nv + n_fv, 2 * n_fv + 2 * nf, nf + 2)
    if rows > workspace[0].shape[0]:
        workspace = clip_workspace(rows)
    side, new_pos, new_planes, index, flags = workspace
    n_out = 0
    n_in = 0
    for v in range(nv):
        s = normal[0] * pos[v, 0] + normal[1] * pos[v, 1] + normal[2] * pos[v, 2] + offset
        side[v] = s
        if s > tol:
            n_out += 1
        elif s < -tol:
            n_in += 1
    if n_out == 0:
        return CLIP_UNCHANGED, poly
    if n_in == 0:
        return CLIP_EMPTY, poly
    # rows of the index scratch (plain integers, not views: views cost reference counting)
    REMAP, CROSS_A, CROSS_B, CROSS_ID, OUT_PLANE, OUT_START, OUT_VERTS = 0, 1, 2, 3, 4, 5, 6
    CAND_A, CAND_B, CAP_FROM, CAP_TO, FINAL = 7, 8, 9, 10, 11
    ON_PLANE, USED_V, USED = 0, 1, 2

    count = 0
    for v in range(nv):
        index[REMAP, v] = -1
        if side[v] <= tol:
            new_pos[count, 0] = pos[v, 0]
            new_pos[count, 1] = pos[v, 1]
            new_pos[count, 2] = pos[v, 2]
            new_planes[count, 0] = vertex_planes[v, 0]
            new_planes[count, 1] = vertex_planes[v, 1]
            new_planes[count, 2] = vertex_planes[v, 2]
            index[REMAP, v] = count
            count += 1
    n_cross = 0

    index[OUT_START, 0] = 0
    n_faces = 0
    n_loop = 0
    for f in range(nf):
        s, e = face_start[f], face_start[f + 1]
        begin = n_loop
        for k in range(s, e):
            u = face_vertices[k]
            w = face_vertices[k + 1 if k + 1 < e else s]
            if side[u] <= tol:
                index[OUT_VERTS, n_loop] = index[REMAP, u]
                n_loop += 1
            if (side[u] < -tol and side[w] > tol) or (side[u] > tol and side[w] < -tol):
                lo_v, hi_v = (u, w) if u < w else (w, u)
                found = -1
                for c in range(n_cross):
                    if index[CROSS_A, c] == lo_v and index[CROSS_B, c] == hi_v:
                        found = index[CROSS_ID, c]
                        # the second face through the edge: the vertex's second plane
                        new_planes[found, 1] = face_plane[f]
                        break
                if found < 0:
                    t = side[u] / (side[u] - side[w])
                    for d in range(3):
                        new_pos[count, d] = pos[u, d] + t * (pos[w, d] - pos[u, d])
                    # (the second plane is set when the edge's other face meets it, which on a closed
                    # polytope always happens)
                    new_planes[count, 0] = face_plane[f]
                    new_planes[count, 1] = face_plane[f]
                    new_planes[count, 2] = plane_id
                    index[CROSS_A, n_cross] = lo_v
                    index[CROSS_B, n_cross] = hi_v
                    index[CROSS_ID, n_cross] = count
                    n_cross += 1
                    found = count
                    count += 1
                index[OUT_VERTS, n_loop] = found
                n_loop += 1
        if n_loop - begin >= 3:
            index[OUT_PLANE, n_faces] = face_plane[f]
            n_faces += 1
            index[OUT_START, n_faces] = n_loop
        else:
            n_loop = begin

    # The cap: half-edges lying in the cutting plane whose twin no kept face has, reversed.
    for v in range(count):
        flags[ON_PLANE, v] = False
    for v in range(nv):
        if index[REMAP, v] >= 0 and side[v] >= -tol:
            flags[ON_PLANE, index[REMAP, v]] = True
    for c in range(n_cross):
        flags[ON_PLANE, index[CROSS_ID, c]] = True
    n_cand = 0
    for f in range(n_faces):
        s, e = index[OUT_START, f], index[OUT_START, f + 1]
        for k in range(s, e):
            a = index[OUT_VERTS, k]
            b = index[OUT_VERTS, k + 1 if k + 1 < e else s]
            if flags[ON_PLANE, a] and flags[ON_PLANE, b]:
                index[CAND_A, n_cand] = a
                index[CAND_B, n_cand] = b
                n_cand += 1
    n_cap = 0
    for c in range(n_cand):
        twin = False
        for d in range(n_cand):
            if index[CAND_A, d] == index[CAND_B, c] and index[CAND_B, d] == index[CAND_A, c]:
                twin = True
                break
        if not twin:
            index[CAP_FROM, n_cap] = index[CAND_B, c]
            index[CAP_TO, n_cap] = index[CAND_A, c]
            n_cap += 1
    if n_cap < 3:
        return CLIP_INCONSISTENT, poly
    for c in range(n_cap):
        flags[USED, c] = False
    begin = n_loop
    current = 0
    for step in range(n_cap):
        flags[USED, current] = True
        index[OUT_VERTS, n_loop] = index[CAP_FROM, current]
        n_loop += 1
        target = index[CAP_TO, current]
        if target == index[CAP_FROM, 0]:
            break
        nxt = -1
        for c in range(n_cap):
            if not flags[USED, c] and index[CAP_FROM, c] == target:
                nxt = c
                break
        if nxt < 0:
            return CLIP_INCONSISTENT, poly
        current = nxt
    if n_loop - begin != n_cap:
        return CLIP_INCONSISTENT, poly  # more than one cap loop: inconsistent classification
    index[OUT_PLANE, n_faces] = plane_id
    n_faces += 1
    index[OUT_START, n_faces] = n_loop

    # drop vertices no face uses any more (on-plane vertices of removed faces)
    for v in range(count):
        flags[USED_V, v] = False
    for k in range(n_loop):
        flags[USED_V, index[OUT_VERTS, k]] = True
    m = 0
    for v in range(count):
        index[FINAL, v] = -1
        if flags[USED_V, v]:
            index[FINAL, v] = m
            m += 1
    res_pos = np.empty((m, 3))
    # the result's integer arrays share one allocation
    res_int = np.empty(3 * m + n_faces + (n_faces + 1) + n_loop, dtype=np.int64)
    res_planes = res_int[:3 * m].reshape((m, 3))
    res_face_plane = res_int[3 * m:3 * m + n_faces]
    res_start = res_int[3 * m + n_faces:3 * m + 2 * n_faces + 1]
    res_verts = res_int[3 * m + 2 * n_faces + 1:]
    for v in range(count):
        if index[FINAL, v] >= 0:
            for d in range(3):
                res_pos[index[FINAL, v], d] = new_pos[v, d]
                res_planes[index[FINAL, v], d] = new_planes[v, d]
    for f in range(n_faces):
        res_face_plane[f] = index[OUT_PLANE, f]
    for f in range(n_faces + 1):
        res_start[f] = index[OUT_START, f]
    for k in range(n_loop):
        res_verts[k] = index[FINAL, index[OUT_VERTS, k]]
    return CLIP_CUT, (res_pos, res_planes, res_face_plane, res_start, res_verts)


@njit(cache=True)
def face_normal(pos, face_start, face_vertices, f):
    """Newell normal (length = twice the area) of face ``f``."""
    s, e = face_start[f], face_start[f + 1]
    n = np.zeros(3)
    for k in range(s, e):
        p = pos[face_vertices[k]]
        q = pos[face_vertices[k + 1 if k + 1 < e else s]]
        n[0] += (p[1] - q[1]) * (p[2] + q[2])
        n[1] += (p[2] - q[2]) * (p[0] + q[0])
        n[2] += (p[0] - q[0]) * (p[1] + q[1])
    return n
