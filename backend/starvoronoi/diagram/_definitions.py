"""Each diagram vertex's defining plane triple, and its position recomputed from the planes (Numba kernel).

A welded vertex gathers the soup points of every piece that had it, each with the triple of plane ids it
was cut by (``vertex_planes``). One pass over the members of each vertex scores their triples, keeps the
best and accumulates the least-squares system of all qualifying planes (see :func:`vertex_definitions`).

Incidence is given as sorted unique keys ``vertex * n_items + item`` (sites, global cones, boundary planes
meeting at each vertex), as ``vertices.vertex_incidence`` builds them.
"""

import numpy as np
from numba import njit

from ._planes import plane_of


@njit(cache=True)
def vertex_keys(vertex, item, n_items, nv):
    """The sorted unique keys ``vertex * n_items + item`` of pairs (``np.unique`` of them): a counting
    sort by vertex, then each vertex's few items sorted and deduplicated (a vertex meets a handful of
    sites or cones, so this is linear where a global sort of a million keys is not)."""
    first, by_vertex = members_by_vertex(vertex, nv)
    keys = np.empty(vertex.shape[0], dtype=np.int64)
    m = 0
    for v in range(nv):
        begin = m
        for r in range(first[v], first[v + 1]):
            key = v * n_items + item[by_vertex[r]]
            # insertion into this vertex's sorted run, unless present
            k = m
            while k > begin and keys[k - 1] > key:
                k -= 1
            if k > begin and keys[k - 1] == key:
                continue
            for j in range(m, k, -1):
                keys[j] = keys[j - 1]
            keys[k] = key
            m += 1
    return keys[:m].copy()


@njit(cache=True)
def key_starts(keys, n_items, nv):
    """``starts (nv + 1,)``: the keys of vertex ``v`` are ``keys[starts[v]:starts[v + 1]]``."""
    starts = np.zeros(nv + 1, dtype=np.int64)
    for k in range(keys.shape[0]):
        starts[keys[k] // n_items + 1] += 1
    for v in range(nv):
        starts[v + 1] += starts[v]
    return starts


@njit(cache=True)
def _has_key(keys, starts, v, key):
    for k in range(starts[v], starts[v + 1]):
        if keys[k] == key:
            return True
    return False


@njit(cache=True)
def _det3(a):
    return a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]) - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0]) \
        + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0])


@njit(cache=True)
def _solve3(a, b, x):
    """``x = a^-1 b`` for a 3 x 3 system by Gaussian elimination with partial pivoting (``a``, ``b``
    are overwritten)."""
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        if p != c:
            for k in range(3):
                a[c, k], a[p, k] = a[p, k], a[c, k]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, 3):
            factor = a[r, c] / a[c, c]
            for k in range(c, 3):
                a[r, k] -= factor * a[c, k]
            b[r] -= factor * b[c]
    for c in range(2, -1, -1):
        s = b[c]
        for k in range(c + 1, 3):
            s -= a[c, k] * x[k]
        x[c] = s / a[c, c]


@njit(cache=True)
def _smallest_eigenvalue(g):
    """Smallest eigenvalue of a symmetric 3 x 3 matrix (closed form, trigonometric)."""
    off = g[0, 1] ** 2 + g[0, 2] ** 2 + g[1, 2] ** 2
    q = (g[0, 0] + g[1, 1] + g[2, 2]) / 3.0
    if off == 0.0:
        return min(g[0, 0], min(g[1, 1], g[2, 2]))
    p = np.sqrt(((g[0, 0] - q) ** 2 + (g[1, 1] - q) ** 2 + (g[2, 2] - q) ** 2 + 2.0 * off) / 6.0)
    b = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            b[r, c] = (g[r, c] - (q if r == c else 0.0)) / p
    half_det = max(-1.0, min(1.0, _det3(b) / 2.0))
    # eigenvalues q + 2 p cos(phi + 2 pi k / 3); the smallest is k = 1
    phi = np.arccos(half_det) / 3.0
    return q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)


@njit(cache=True)
def members_by_vertex(member_vertex, nv):
    """``(first (nv + 1,), by_vertex (m,))``: the members of vertex ``v`` are ``by_vertex[first[v]:first[v + 1]]``,
    in their order (the first of equal scores wins in :func:`vertex_definitions`)."""
    m = member_vertex.shape[0]
    first = np.zeros(nv + 1, dtype=np.int64)
    for r in range(m):
        first[member_vertex[r] + 1] += 1
    for v in range(nv):
        first[v + 1] += first[v]
    fill = first[:-1].copy()
    by_vertex = np.empty(m, dtype=np.int64)
    for r in range(m):
        by_vertex[fill[member_vertex[r]]] = r
        fill[member_vertex[r]] += 1
    return first, by_vertex


@njit(cache=True, nogil=True)
def vertex_definitions(first, by_vertex, triples, welded, tables, site_keys, site_starts, cone_keys, cone_starts,
                       boundary_keys, boundary_starts, n_sites, n_cones, n_boundary, weld_tol, first_vertex,
                       last_vertex, vertex_planes, vertices):
    """Three independent planes per vertex, and the vertex recomputed from them, for the vertices
    ``first_vertex <= v < last_vertex`` (ranges are independent).

    ``first``/``by_vertex`` group the members (welded soup points) by vertex (:func:`members_by_vertex`),
    ``triples (m, 3)`` their plane ids; ``welded (nv, 3)`` the welded positions; ``tables`` the plane tables
    (``_planes``); ``*_keys``/``*_starts`` what meets at each vertex (:func:`key_starts`).

    A member's triple qualifies if the welded vertex lies within ``weld_tol`` of its three planes. Among
    the qualifying triples, prefer those whose planes belong to what meets at the vertex (not another
    site's cone separator that merely split a piece), then the best conditioned one, then the first. A
    triple repeating one plane (two names of one plane, a domain vertex on fewer than three planes)
    defines no point: it is taken only when nothing else holds the vertex.

    The position: with a well-conditioned best triple (``|det| > 0.1`` of its unit normals) that triple
    alone (least squares would square its conditioning); otherwise least squares over every plane of every
    qualifying triple, which still pins down a vertex whose triples are each ill-conditioned; the welded
    position if even that is singular.

    Writes rows of ``vertex_planes (nv, 3)`` (-1 where no triple qualifies) and ``vertices (nv, 3)``.
    """
    n_b, n_sep, sep_site = tables[0], tables[1], tables[10]
    unit = np.empty((3, 3))
    unit_offset = np.empty(3)
    named = np.empty(3, dtype=np.bool_)
    raw = np.empty((3, 3))
    raw_offset = np.empty(3)
    best_raw = np.empty((3, 3))
    best_offset = np.empty(3)
    gram = np.empty((3, 3))
    rhs = np.empty(3)
    x = np.empty(3)
    for v in range(first_vertex, last_vertex):
        for d in range(3):
            vertex_planes[v, d] = -1
            vertices[v, d] = welded[v, d]
        for r in range(3):
            rhs[r] = 0.0
            for c in range(3):
                gram[r, c] = 0.0
        best_score = -np.inf
        best_det = 0.0
        best_on = False
        any_on = False
        for slot in range(first[v], first[v + 1]):
            member = by_vertex[slot]
            residual = 0.0
            n_relevant = 0
            for k in range(3):
                p = triples[member, k]
                nx, ny, nz, b = plane_of(p, tables)
                raw[k, 0], raw[k, 1], raw[k, 2], raw_offset[k] = nx, ny, nz, b
                length = np.sqrt(nx * nx + ny * ny + nz * nz)
                named[k] = length > 1e-300  # (a plane of no direction adds nothing to least squares)
                length = max(length, 1e-300)
                unit[k, 0], unit[k, 1], unit[k, 2], unit_offset[k] = nx / length, ny / length, nz / length, \
                    b / length
                residual = max(residual, abs(unit[k, 0] * welded[v, 0] + unit[k, 1] * welded[v, 1]
                                             + unit[k, 2] * welded[v, 2] + unit_offset[k]))
                if p < n_b:
                    n_relevant += _has_key(boundary_keys, boundary_starts, v, v * n_boundary + p)
                elif p < n_b + n_sep:
                    n_relevant += _has_key(site_keys, site_starts, v, v * n_sites + sep_site[p - n_b])
                else:
                    local = p - n_b - n_sep
                    n_relevant += _has_key(cone_keys, cone_starts, v, v * n_cones + local // n_cones) \
                        and _has_key(cone_keys, cone_starts, v, v * n_cones + local % n_cones)
            on_planes = residual <= weld_tol
            det = abs(_det3(unit))
            if not on_planes:
                score = -1.0
            elif det > 1e-9:
                score = n_relevant * 10.0 + min(det, 1.0)
            else:
                score = -0.5
            if score > best_score:
                best_score, best_det, best_on = score, det, on_planes
                for k in range(3):
                    vertex_planes[v, k] = triples[member, k]
                    best_offset[k] = raw_offset[k]
                    for c in range(3):
                        best_raw[k, c] = raw[k, c]
            if on_planes:
                any_on = True
                for k in range(3):
                    if not named[k]:
                        continue
                    for r in range(3):
                        rhs[r] -= unit[k, r] * unit_offset[k]
                        for c in range(3):
                            gram[r, c] += unit[k, r] * unit[k, c]
        if best_on and best_det > 0.1:
            for k in range(3):
                best_offset[k] = -best_offset[k]
            _solve3(best_raw, best_offset, x)
            for d in range(3):
                vertices[v, d] = x[d]
        elif any_on and _smallest_eigenvalue(gram) > 1e-8:
            _solve3(gram, rhs, x)
            for d in range(3):
                vertices[v, d] = x[d]
        if not best_on:
            for k in range(3):
                vertex_planes[v, k] = -1
