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


@njit(cache=True)
def _find_face_with_edge(face_start, face_vertices, a, b):
    """Index of the face whose loop contains the directed edge a -> b, or -1."""
    for f in range(face_start.shape[0] - 1):
        s, e = face_start[f], face_start[f + 1]
        for k in range(s, e):
            nxt = k + 1 if k + 1 < e else s
            if face_vertices[k] == a and face_vertices[nxt] == b:
                return f
    return -1


@njit(cache=True)
def clip(poly, normal, offset, plane_id, tol):
    """Keep the part of ``poly`` where ``normal . x + offset <= 0``.

    Returns ``(status, polytope)`` with status 0 = unchanged (the input is returned), 1 = cut,
    2 = empty (nothing strictly inside), -1 = the cap could not be closed (numerically inconsistent input).
    """
    pos, vertex_planes, face_plane, face_start, face_vertices = poly
    nv = pos.shape[0]
    side = np.empty(nv)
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
        return 0, poly
    if n_in == 0:
        return 2, poly

    nf = face_plane.shape[0]
    max_new = face_vertices.shape[0]  # at most one new vertex per edge
    new_pos = np.empty((nv + max_new, 3))
    new_planes = np.empty((nv + max_new, 3), dtype=np.int64)
    remap = -np.ones(nv + max_new, dtype=np.int64)
    count = 0
    for v in range(nv):
        if side[v] <= tol:
            new_pos[count] = pos[v]
            new_planes[count] = vertex_planes[v]
            remap[v] = count
            count += 1
    # crossing edges: (lower, higher) original vertex pair -> new vertex index
    cross_a = np.empty(max_new, dtype=np.int64)
    cross_b = np.empty(max_new, dtype=np.int64)
    cross_id = np.empty(max_new, dtype=np.int64)
    n_cross = 0

    out_plane = np.empty(nf + 1, dtype=np.int64)
    out_start = np.zeros(nf + 2, dtype=np.int64)
    out_verts = np.empty(face_vertices.shape[0] + 2 * nf + max_new, dtype=np.int64)
    n_faces = 0
    n_loop = 0
    for f in range(nf):
        s, e = face_start[f], face_start[f + 1]
        begin = n_loop
        for k in range(s, e):
            u = face_vertices[k]
            w = face_vertices[k + 1 if k + 1 < e else s]
            if side[u] <= tol:
                out_verts[n_loop] = remap[u]
                n_loop += 1
            if (side[u] < -tol and side[w] > tol) or (side[u] > tol and side[w] < -tol):
                lo_v, hi_v = (u, w) if u < w else (w, u)
                found = -1
                for c in range(n_cross):
                    if cross_a[c] == lo_v and cross_b[c] == hi_v:
                        found = cross_id[c]
                        break
                if found < 0:
                    t = side[u] / (side[u] - side[w])
                    for d in range(3):
                        new_pos[count, d] = pos[u, d] + t * (pos[w, d] - pos[u, d])
                    other = _find_face_with_edge(face_start, face_vertices, w, u)
                    new_planes[count, 0] = face_plane[f]
                    new_planes[count, 1] = face_plane[other] if other >= 0 else face_plane[f]
                    new_planes[count, 2] = plane_id
                    cross_a[n_cross] = lo_v
                    cross_b[n_cross] = hi_v
                    cross_id[n_cross] = count
                    n_cross += 1
                    found = count
                    count += 1
                out_verts[n_loop] = found
                n_loop += 1
        if n_loop - begin >= 3:
            out_plane[n_faces] = face_plane[f]
            n_faces += 1
            out_start[n_faces] = n_loop
        else:
            n_loop = begin

    # The cap: half-edges lying in the cutting plane whose twin no kept face has, reversed.
    on_plane = np.zeros(count, dtype=np.bool_)
    for v in range(nv):
        if remap[v] >= 0 and side[v] >= -tol:
            on_plane[remap[v]] = True
    for c in range(n_cross):
        on_plane[cross_id[c]] = True
    cand_a = np.empty(n_loop, dtype=np.int64)
    cand_b = np.empty(n_loop, dtype=np.int64)
    n_cand = 0
    for f in range(n_faces):
        s, e = out_start[f], out_start[f + 1]
        for k in range(s, e):
            a = out_verts[k]
            b = out_verts[k + 1 if k + 1 < e else s]
            if on_plane[a] and on_plane[b]:
                cand_a[n_cand] = a
                cand_b[n_cand] = b
                n_cand += 1
    cap_from = np.empty(n_cand, dtype=np.int64)
    cap_to = np.empty(n_cand, dtype=np.int64)
    n_cap = 0
    for c in range(n_cand):
        twin = False
        for d in range(n_cand):
            if cand_a[d] == cand_b[c] and cand_b[d] == cand_a[c]:
                twin = True
                break
        if not twin:
            cap_from[n_cap] = cand_b[c]
            cap_to[n_cap] = cand_a[c]
            n_cap += 1
    if n_cap < 3:
        return -1, poly
    used = np.zeros(n_cap, dtype=np.bool_)
    begin = n_loop
    current = 0
    for step in range(n_cap):
        used[current] = True
        out_verts[n_loop] = cap_from[current]
        n_loop += 1
        target = cap_to[current]
        if target == cap_from[0]:
            break
        nxt = -1
        for c in range(n_cap):
            if not used[c] and cap_from[c] == target:
                nxt = c
                break
        if nxt < 0:
            return -1, poly
        current = nxt
    if n_loop - begin != n_cap:
        return -1, poly  # more than one cap loop: inconsistent classification
    out_plane[n_faces] = plane_id
    n_faces += 1
    out_start[n_faces] = n_loop

    # drop vertices no face uses any more (on-plane vertices of removed faces)
    used_v = np.zeros(count, dtype=np.bool_)
    for k in range(n_loop):
        used_v[out_verts[k]] = True
    final = -np.ones(count, dtype=np.int64)
    m = 0
    for v in range(count):
        if used_v[v]:
            final[v] = m
            m += 1
    res_pos = np.empty((m, 3))
    res_planes = np.empty((m, 3), dtype=np.int64)
    for v in range(count):
        if final[v] >= 0:
            res_pos[final[v]] = new_pos[v]
            res_planes[final[v]] = new_planes[v]
    res_verts = np.empty(n_loop, dtype=np.int64)
    for k in range(n_loop):
        res_verts[k] = final[out_verts[k]]
    return 1, (res_pos, res_planes, out_plane[:n_faces].copy(),
               out_start[:n_faces + 1].copy(), res_verts)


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
