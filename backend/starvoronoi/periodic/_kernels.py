"""Numba kernels of the periodic shell mesh: Delaunay edge flips on the 3-torus (:func:`._quotient.flip_to_delaunay`)."""

import numpy as np
from numba import njit


@njit(cache=True)
def _corner(pos, tc, ts, a, t, j):
    """Position of corner ``j`` of triangle ``t``."""
    c = tc[t, j]
    return np.array([pos[c, 0] + a * ts[t, j, 0], pos[c, 1] + a * ts[t, j, 1], pos[c, 2] + a * ts[t, j, 2]])


@njit(cache=True)
def _edge_key(ca, sa, cb, sb):
    """Lattice-relative key ``(c_lo, c_hi, shift_hi - shift_lo)`` of the edge between corners ``(ca, sa)``
    and ``(cb, sb)``; the low end is the lexicographically smaller ``(class, shift)``."""
    a_low = True
    if ca != cb:
        a_low = ca < cb
    else:
        for k in range(3):
            if sa[k] != sb[k]:
                a_low = sa[k] < sb[k]
                break
    if a_low:
        return (ca, cb, sb[0] - sa[0], sb[1] - sa[1], sb[2] - sa[2])
    return (cb, ca, sa[0] - sb[0], sa[1] - sb[1], sa[2] - sb[2])


# The edges are found by key in an open-addressing hash table of plain arrays, not a ``numba.typed.Dict``
# (whose hashing and dictionary code take seconds to compile): ``slots (size,)`` holds the edge of each
# slot (-1: empty; ``size`` a power of two, at most half full), ``edge_keys (capacity, 5)`` each edge's key.


@njit(cache=True)
def _slot(slots, edge_keys, key):
    """The slot of ``key``: the one holding its edge, or the empty one where it would go."""
    mask = slots.shape[0] - 1
    h = 0
    for k in range(5):
        h = h * 1000003 + key[k]
    s = h & mask
    while slots[s] >= 0:
        e = slots[s]
        if edge_keys[e, 0] == key[0] and edge_keys[e, 1] == key[1] and edge_keys[e, 2] == key[2] \
                and edge_keys[e, 3] == key[3] and edge_keys[e, 4] == key[4]:
            return s
        s = (s + 1) & mask
    return s


@njit(cache=True)
def _edge_of(slots, edge_keys, key):
    """The edge with ``key``, or -1."""
    return slots[_slot(slots, edge_keys, key)]


@njit(cache=True)
def _add_edge(slots, edge_keys, n_edges, key):
    """Record edge ``n_edges`` with ``key`` (absent so far); returns the table, rebuilt twice as large
    when it would be more than half full (``edge_keys`` must have room for the edge)."""
    for k in range(5):
        edge_keys[n_edges, k] = key[k]
    slots[_slot(slots, edge_keys, key)] = n_edges
    if 2 * (n_edges + 1) > slots.shape[0]:
        slots = np.full(2 * slots.shape[0], -1, dtype=np.int64)
        for e in range(n_edges + 1):
            row = edge_keys[e]
            slots[_slot(slots, edge_keys, (row[0], row[1], row[2], row[3], row[4]))] = e
    return slots


@njit(cache=True)
def _angle(p, q, r):
    """Angle at ``p`` of triangle ``p q r`` (pi for a zero-length side)."""
    u = q - p
    v = r - p
    nu = np.sqrt(u @ u)
    nv = np.sqrt(v @ v)
    if nu == 0.0 or nv == 0.0:
        return np.pi
    return np.arccos(max(-1.0, min(1.0, (u @ v) / (nu * nv))))


@njit(cache=True)
def _cross(u, v):
    return np.array([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


@njit(cache=True)
def _replace_half(e_half, e, old, new):
    for k in range(2):
        if e_half[e, k] == old:
            e_half[e, k] = new


@njit(cache=True)
def flip_kernel(tc, ts, tg, pos, a, max_length, max_iterations):
    """Flip edges to local Delaunay in place (``tc (nt, 3)`` classes, ``ts (nt, 3, 3)`` shifts, ``tg``
    groups, ``pos (nc, 3)``, cell size ``a``); returns the number of flips.

    An edge is flipped when exactly two triangles use it (counted periodically), both of one group, in
    one lattice frame and opposite directions, the angles across it sum to more than pi, the new
    diagonal joins two different classes, is not an edge yet (else a new triangle could repeat another
    wall's), is at most ``max_length`` long and both new triangles keep the pair's orientation.
    Flipped pairs push their four outer edges for another look.
    """
    nt = tc.shape[0]
    capacity = 4 * nt + 16  # edges; each flip may add one (grown by doubling)
    slots = np.full(1 << int(np.ceil(np.log2(2 * capacity))), -1, dtype=np.int64)
    edge_keys = np.empty((capacity, 5), dtype=np.int64)
    e_count = np.zeros(capacity, dtype=np.int64)
    e_half = np.full((capacity, 2), -1, dtype=np.int64)  # the half-edges 3 t + j, exact while count <= 2
    n_edges = np.int64(0)  # not a literal: Numba would compile _add_edge once more for it
    for t in range(nt):
        for j in range(3):
            key = _edge_key(tc[t, j], ts[t, j], tc[t, (j + 1) % 3], ts[t, (j + 1) % 3])
            e = _edge_of(slots, edge_keys, key)
            if e < 0:
                e = n_edges
                slots = _add_edge(slots, edge_keys, n_edges, key)
                n_edges += 1
            if e_count[e] < 2:
                e_half[e, e_count[e]] = 3 * t + j
            e_count[e] += 1
    stack = np.empty(2 * capacity, dtype=np.int64)  # grown by doubling
    n_stack = 0
    for e in range(n_edges):
        stack[n_stack] = e
        n_stack += 1
    flips = 0
    iterations = 0
    while n_stack > 0 and iterations < max_iterations:
        iterations += 1
        n_stack -= 1
        e = stack[n_stack]
        if e_count[e] != 2:
            continue
        t1, j1 = e_half[e, 0] // 3, e_half[e, 0] % 3
        t2, j2 = e_half[e, 1] // 3, e_half[e, 1] % 3
        if tg[t1] != tg[t2]:
            continue
        k1, k2 = (j1 + 1) % 3, (j2 + 1) % 3
        # t1 runs P -> Q, t2 must run Q -> P in the same frame
        if tc[t1, j1] != tc[t2, k2] or tc[t1, k1] != tc[t2, j2]:
            continue
        same_frame = True
        for k in range(3):
            if ts[t1, j1, k] != ts[t2, k2, k] or ts[t1, k1, k] != ts[t2, j2, k]:
                same_frame = False
        if not same_frame:
            continue
        r1, s2 = (j1 + 2) % 3, (j2 + 2) % 3
        if tc[t1, r1] == tc[t2, s2]:
            continue  # the new edge would join a vertex to its own image
        P, Q = _corner(pos, tc, ts, a, t1, j1), _corner(pos, tc, ts, a, t1, k1)
        R, S = _corner(pos, tc, ts, a, t1, r1), _corner(pos, tc, ts, a, t2, s2)
        if _angle(R, P, Q) + _angle(S, Q, P) <= np.pi * (1.0 + 1e-9):
            continue
        d = R - S
        if d @ d > max_length * max_length:
            continue
        n = _cross(Q - P, R - P) + _cross(P - Q, S - Q)
        if _cross(S - P, R - P) @ n <= 0.0 or _cross(Q - S, R - S) @ n <= 0.0:
            continue
        diagonal = _edge_key(tc[t1, r1], ts[t1, r1], tc[t2, s2], ts[t2, s2])
        f = _edge_of(slots, edge_keys, diagonal)  # (-1: none; else an edge flipped away earlier, or a wall's)
        if f >= 0 and e_count[f] > 0:
            continue  # R S is already an edge (of another wall): the flip would stack triangles on it
        # the outer edges (Q R, R P of t1; P S, S Q of t2) before relabelling
        e_qr = _edge_of(slots, edge_keys, _edge_key(tc[t1, k1], ts[t1, k1], tc[t1, r1], ts[t1, r1]))
        e_rp = _edge_of(slots, edge_keys, _edge_key(tc[t1, r1], ts[t1, r1], tc[t1, j1], ts[t1, j1]))
        e_ps = _edge_of(slots, edge_keys, _edge_key(tc[t2, k2], ts[t2, k2], tc[t2, s2], ts[t2, s2]))
        e_sq = _edge_of(slots, edge_keys, _edge_key(tc[t2, s2], ts[t2, s2], tc[t2, j2], ts[t2, j2]))
        pc, qc, rc, sc = tc[t1, j1], tc[t1, k1], tc[t1, r1], tc[t2, s2]
        ps, qs, rs, ss = ts[t1, j1].copy(), ts[t1, k1].copy(), ts[t1, r1].copy(), ts[t2, s2].copy()
        # t1 = (P, S, R), t2 = (S, Q, R)
        tc[t1, 0], tc[t1, 1], tc[t1, 2] = pc, sc, rc
        tc[t2, 0], tc[t2, 1], tc[t2, 2] = sc, qc, rc
        for k in range(3):  # (element by element: a row assignment compiles Numba's shape-mismatch message)
            ts[t1, 0, k], ts[t1, 1, k], ts[t1, 2, k] = ps[k], ss[k], rs[k]
            ts[t2, 0, k], ts[t2, 1, k], ts[t2, 2, k] = ss[k], qs[k], rs[k]
        _replace_half(e_half, e_qr, 3 * t1 + k1, 3 * t2 + 1)
        _replace_half(e_half, e_rp, 3 * t1 + r1, 3 * t1 + 2)
        _replace_half(e_half, e_ps, 3 * t2 + k2, 3 * t1 + 0)
        _replace_half(e_half, e_sq, 3 * t2 + s2, 3 * t2 + 0)
        e_count[e] = 0
        e_half[e, 0], e_half[e, 1] = -1, -1
        if f < 0:
            if n_edges == e_count.shape[0]:
                e_count = np.concatenate((e_count, np.zeros(n_edges, dtype=np.int64)))
                e_half = np.concatenate((e_half, np.full((n_edges, 2), -1, dtype=np.int64)))
                edge_keys = np.concatenate((edge_keys, np.empty((n_edges, 5), dtype=np.int64)))
            f = n_edges
            slots = _add_edge(slots, edge_keys, n_edges, diagonal)
            n_edges += 1
        e_half[f, 0], e_half[f, 1] = 3 * t1 + 1, 3 * t2 + 2
        e_count[f] = 2
        flips += 1
        if n_stack + 4 > stack.shape[0]:
            stack = np.concatenate((stack, np.empty(stack.shape[0], dtype=np.int64)))
        for g in (e_qr, e_rp, e_ps, e_sq):
            stack[n_stack] = g
            n_stack += 1
    return flips
