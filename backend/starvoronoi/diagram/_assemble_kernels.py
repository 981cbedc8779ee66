"""Numba kernels of the face assembly: edge splitting, loop chaining, loop simplification."""

import numpy as np
from numba import njit


@njit(cache=True)
def _grid_keys(cells, dims):
    return (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]


@njit(cache=True)
def split_edges_at_vertices(pos, he_from, he_to, he_tag, vertex_mask, tol):
    """Split every half-edge at the masked vertices lying strictly inside it (within ``tol``).

    Sub-edges come out in input order, each edge's pieces from its start to its end, carrying the tag.
    """
    n_edges = he_from.shape[0]
    candidates = np.nonzero(vertex_mask)[0]
    if n_edges == 0 or candidates.shape[0] == 0:
        return he_from.astype(np.int64), he_to.astype(np.int64), he_tag.astype(np.int64)
    # grid spacing: twice the mean edge length
    total = 0.0
    for e in range(n_edges):
        total += np.sqrt(np.sum((pos[he_to[e]] - pos[he_from[e]]) ** 2))
    spacing = max(2.0 * total / n_edges, 10.0 * tol)
    cpos = pos[candidates]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = cpos[:, d].min() - tol
        hi[d] = cpos[:, d].max() + tol
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = max(1, min(int((hi[d] - lo[d]) / spacing) + 1, 2048))
    cells = np.empty((candidates.shape[0], 3), dtype=np.int64)
    for c in range(candidates.shape[0]):
        for d in range(3):
            cells[c, d] = min(dims[d] - 1, max(0, int((cpos[c, d] - lo[d]) / spacing)))
    keys = _grid_keys(cells, dims)
    order = np.argsort(keys)
    sorted_keys = keys[order]

    out_from = []
    out_to = []
    out_tag = []
    found_v = np.empty(64, dtype=np.int64)
    found_t = np.empty(64)
    for e in range(n_edges):
        a = pos[he_from[e]]
        b = pos[he_to[e]]
        ab = b - a
        length2 = np.sum(ab * ab)
        n_found = 0
        if length2 > 0.0:
            c_lo = np.empty(3, dtype=np.int64)
            c_hi = np.empty(3, dtype=np.int64)
            for d in range(3):
                c_lo[d] = min(dims[d] - 1, max(0, int((min(a[d], b[d]) - tol - lo[d]) / spacing)))
                c_hi[d] = min(dims[d] - 1, max(0, int((max(a[d], b[d]) + tol - lo[d]) / spacing)))
            for x in range(c_lo[0], c_hi[0] + 1):
                for y in range(c_lo[1], c_hi[1] + 1):
                    for z in range(c_lo[2], c_hi[2] + 1):
                        key = (x * dims[1] + y) * dims[2] + z
                        k = np.searchsorted(sorted_keys, key)
                        while k < sorted_keys.shape[0] and sorted_keys[k] == key:
                            v = candidates[order[k]]
                            k += 1
                            if v == he_from[e] or v == he_to[e]:
                                continue
                            av = pos[v] - a
                            t = np.sum(av * ab) / length2
                            if t <= 0.0 or t >= 1.0:
                                continue
                            off = av - t * ab
                            if np.sum(off * off) > tol * tol:
                                continue
                            if n_found == found_v.shape[0]:
                                found_v = np.concatenate((found_v, np.empty(64, dtype=np.int64)))
                                found_t = np.concatenate((found_t, np.empty(64)))
                            found_v[n_found] = v
                            found_t[n_found] = t
                            n_found += 1
        if n_found == 0:
            out_from.append(he_from[e])
            out_to.append(he_to[e])
            out_tag.append(he_tag[e])
            continue
        idx = np.argsort(found_t[:n_found])
        prev = he_from[e]
        for j in range(n_found):
            v = found_v[idx[j]]
            out_from.append(prev)
            out_to.append(v)
            out_tag.append(he_tag[e])
            prev = v
        out_from.append(prev)
        out_to.append(he_to[e])
        out_tag.append(he_tag[e])
    return np.array(out_from, dtype=np.int64), np.array(out_to, dtype=np.int64), \
        np.array(out_tag, dtype=np.int64)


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
        normal = group_normal[g]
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
            incoming = pos[v] - pos[he_from[e]]
            while k < n and sorted_key[k] == key:
                cand = order[k]
                k += 1
                if used[cand] and cand != start:
                    continue
                outgoing = pos[he_to[cand]] - pos[v]
                cross = np.cross(incoming, outgoing)
                turn = np.arctan2(np.sum(cross * normal), np.sum(incoming * outgoing))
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
def _straight(pos, a, v, b, tol):
    """Whether ``v`` lies on the segment from ``a`` to ``b`` (within ``tol``)."""
    ab = pos[b] - pos[a]
    length2 = np.sum(ab * ab)
    if length2 == 0.0:
        return True
    av = pos[v] - pos[a]
    t = np.sum(av * ab) / length2
    if t <= 0.0 or t >= 1.0:
        return False
    off = av - t * ab
    return np.sum(off * off) <= tol * tol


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
def triangulate_convex_loops(pos, loops_start, loops_vertex, loops_group, group_normal, n_groups, tol):
    """Triangulate every group that is one convex loop (collinear vertices allowed) by clipping strictly
    convex corners, which never makes a zero-area triangle; among them the fattest corner goes first.

    Returns ``(triangles, triangle_group, handled)``; groups not ``handled`` (several loops, or a reflex
    corner) are left to a general triangulator.
    """
    loops_per_group = np.zeros(n_groups, dtype=np.int64)
    for loop in range(loops_start.shape[0] - 1):
        if loops_start[loop + 1] - loops_start[loop] >= 3:
            loops_per_group[loops_group[loop]] += 1
    handled = np.zeros(n_groups, dtype=np.bool_)
    tris = []
    tri_group = []
    for loop in range(loops_start.shape[0] - 1):
        s, e = loops_start[loop], loops_start[loop + 1]
        m = e - s
        g = loops_group[loop]
        if m < 3 or loops_per_group[g] != 1:
            continue
        ring = loops_vertex[s:e]
        n = group_normal[g]
        convex = True
        for k in range(m):
            a = pos[ring[(k - 1) % m]]
            b = pos[ring[k]]
            c = pos[ring[(k + 1) % m]]
            turn = np.sum(np.cross(b - a, c - b) * n)
            # reflex beyond rounding: not convex (flat corners are fine)
            if turn < -1e-12 * np.sqrt(np.sum((b - a) ** 2) * np.sum((c - b) ** 2)):
                convex = False
                break
        if not convex:
            continue
        prev = np.empty(m, dtype=np.int64)
        nxt = np.empty(m, dtype=np.int64)
        for k in range(m):
            prev[k] = (k - 1) % m
            nxt[k] = (k + 1) % m
        alive = m
        start = len(tris)
        ok = True
        while alive > 3:
            best = -1
            best_quality = 0.0
            for k in range(m):
                if prev[k] < 0:
                    continue
                a = pos[ring[prev[k]]]
                b = pos[ring[k]]
                c = pos[ring[nxt[k]]]
                area2 = np.sum(np.cross(b - a, c - b) * n)
                longest = max(np.sum((b - a) ** 2), max(np.sum((c - b) ** 2), np.sum((a - c) ** 2)))
                if area2 <= 1e-12 * longest:
                    continue  # flat corner: clipping it would make a zero-area triangle
                quality = area2 / longest
                if quality > best_quality:
                    best_quality = quality
                    best = k
            if best < 0:
                ok = False
                break
            tris.append((ring[prev[best]], ring[best], ring[nxt[best]]))
            tri_group.append(g)
            p, q = prev[best], nxt[best]
            nxt[p] = q
            prev[q] = p
            prev[best] = -1
            alive -= 1
        if ok:
            for k in range(m):
                if prev[k] >= 0:
                    a, b, c = pos[ring[prev[k]]], pos[ring[k]], pos[ring[nxt[k]]]
                    longest = max(np.sum((b - a) ** 2), max(np.sum((c - b) ** 2), np.sum((a - c) ** 2)))
                    if np.sum(np.cross(b - a, c - b) * n) <= 1e-12 * longest:
                        ok = False
                    else:
                        tris.append((ring[prev[k]], ring[k], ring[nxt[k]]))
                        tri_group.append(g)
                    break
        if ok:
            handled[g] = True
        else:
            while len(tris) > start:
                tris.pop()
                tri_group.pop()
    out = np.empty((len(tris), 3), dtype=np.int64)
    out_group = np.empty(len(tris), dtype=np.int64)
    for t in range(len(tris)):
        out[t, 0], out[t, 1], out[t, 2] = tris[t]
        out_group[t] = tri_group[t]
    return out, out_group, handled
