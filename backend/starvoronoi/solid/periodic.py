"""A periodic cell's solid cut to its cube, with matching cut faces, and blocks glued from its copies.

The solid of the infinite periodic surface inside the cube ``C = [-a/2, a/2]^3`` is built from one
copy of every piece (:func:`owned`: the piece whose reference point lies in the half-open cube): their
union is cut at the lattice planes ``(j + 1/2) a`` it crosses and its parts moved into ``C`` by lattice
vectors (:func:`parts_in_cell`); the union of the parts is the cell solid. A cut splits the solid into
two parts with the same cut vertices (one manifold3d split), one of which lands on the ``-`` side of
``C`` and the other on the ``+`` side: the two cut faces are made of the same polygons by construction.
The union may still triangulate them differently and round their vertices differently (~1e-16 a):
:func:`match_cut_faces` welds each ``+`` side vertex to its ``-`` side partner plus ``a`` (a vertex one
side lacks, on a straight stretch of the outline, is added on the other's outline edge) and gives the
``+`` side the translated ``-`` side triangulation; a vertex without a partner is an error, never a
silent gap. A ``k x k x k`` block is then ``k^3`` translated copies with the coincident cut faces inside
it removed (:func:`glue_copies`): linear in the size, no Boolean.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from manifold3d import triangulate
from scipy.spatial import cKDTree

MATCH_TOLERANCE = 1e-7
"""Cut-face vertices closer than this (x cell size) to a cube plane are on it, and copies' vertices this
close are one when blocks are glued (the split and the union round the cut vertices by ~1e-15 a)."""

CONTACT_LIFT = 1e-6
"""A vertex on a cube plane that no triangle in the plane uses (the solid touches the plane at a point
or along a line: a piece's corner lies on it) is moved this far (x cell size) into the cell. Its image
on the other side lies outside the cell, so nothing could match it; the move changes the volume by far
less than rounding elsewhere."""


OWNER_OFFSET = 1e-6
"""A reference point ``p`` belongs to the cell ``floor(p / a + 1/2 + OWNER_OFFSET)``: translated copies
differ by whole cells, so exactly one is in the cell ``0`` even for points on its faces (SC walls)."""

WELD_TOLERANCE = 1e-5
"""Cut-face vertices closer than this (x cell size, 1e-7 m for a 1 cm cell) are one: the union leaves
such pairs where pieces nearly touch, and a side could not be matched one to one with them."""

MOVE_LIMIT = 0.25
"""Largest in-plane move (x wall thickness) of a cut-face vertex onto the other side's outline."""


def owned(a):
    """``points (n, 3) -> (n,) bool``: the reference point lies in the half-open cube of cell 0."""
    def test(points):
        return np.all(np.floor(np.asarray(points) / a + 0.5 + OWNER_OFFSET) == 0, axis=1)
    return test


def parts_in_cell(pieces, a):
    """The parts of each piece between the lattice planes ``(j + 1/2) a`` (cut in x, then y, then z),
    each moved by the lattice vector that brings it into ``[-a/2, a/2]^3``."""
    moved = []
    for piece in pieces:
        parts = [piece]
        for axis in range(3):
            parts = [p for part in parts for p in _split_at_planes(part, axis, a)]
        for part in parts:
            low, high = _bounds(part)
            cell = np.floor(0.5 * (low + high) / a + 0.5)
            moved.append(part.translate(tuple(-a * cell)) if np.any(cell) else part)
    return moved


def _bounds(manifold):
    box = np.asarray(manifold.bounding_box(), dtype=float)
    return box[:3], box[3:]


def _split_at_planes(piece, axis, a):
    """``piece`` cut at the planes ``x_axis = (j + 1/2) a`` strictly inside its extent; empty parts dropped."""
    low, high = _bounds(piece)
    planes = a * (np.arange(np.floor(low[axis] / a - 0.5) + 1, np.ceil(high[axis] / a - 0.5)) + 0.5)
    normal = tuple(np.eye(3)[axis])
    parts, rest = [], piece
    for c in planes:
        if not low[axis] < c < high[axis]:
            continue
        above, below = rest.split_by_plane(normal, float(c))
        if not below.is_empty():
            parts.append(below)
        rest = above
    if not rest.is_empty():
        parts.append(rest)
    return parts


def match_cut_faces(vertices, triangles, a, limit):
    """Make the cut faces of a cell solid on opposite cube faces identical after translation by ``a``.

    The two sides are the same polygons, but the Boolean may put extra vertices on their edges on one
    side only (on a straight stretch of the outline, from the walls' triangulation). Such a vertex is
    added to the other side's outline edge (both triangles at the edge are split there), until both
    sides have the same vertices; then the ``+`` side gets its partners' coordinates plus ``a`` and the
    ``-`` side's triangulation.

    Parameters
    ----------
    vertices : (nv, 3) float64, triangles : (nt, 3) int64
        The solid cut to ``[-a/2, a/2]^3``.
    a : float

    Returns
    -------
    vertices, triangles
        New arrays.

    Raises
    ------
    RuntimeError
        If a vertex of one side lies on no outline edge of the other (a defect, never written out).
    """
    tol = MATCH_TOLERANCE * a
    vertices = vertices.copy()
    for axis in range(3):
        for value in (-a / 2, a / 2):
            vertices[np.abs(vertices[:, axis] - value) <= tol, axis] = value
    _lift_contacts(vertices, triangles, a)
    weld = WELD_TOLERANCE * a
    vertices, triangles = _weld_on_planes(vertices, triangles, a, weld)
    for axis in range(3):
        for value in (-a / 2, a / 2):
            triangles = _retriangulate_face(vertices, triangles, axis, value)
    vertices, triangles = compact(vertices, triangles)
    vertices = list(vertices)
    for _ in range(8):  # insertions on cube edges show up on the neighbouring faces: repeat until none
        changed = False
        for axis in range(3):
            for sign in (1, -1):
                vertices, triangles, added = _insert_missing(vertices, triangles, axis, sign, a, weld, limit)
                changed |= added
        if not changed:
            break
    vertices = np.array(vertices)
    for axis in range(3):
        vertices, triangles = _copy_side(vertices, triangles, axis, a, limit)
    return vertices, triangles


def _lift_contacts(vertices, triangles, a):
    """Move the vertices on a cube plane that no triangle lying in it uses into the cell (in place,
    :data:`CONTACT_LIFT`)."""
    for axis in range(3):
        for sign in (-1, 1):
            on = vertices[:, axis] == sign * a / 2
            in_plane = np.zeros(len(vertices), dtype=bool)
            in_plane[triangles[np.all(on[triangles], axis=1)]] = True
            vertices[on & ~in_plane, axis] -= sign * CONTACT_LIFT * a


def _weld_on_planes(vertices, triangles, a, tol):
    """Join cut-face vertices closer than ``tol`` (the Boolean leaves a few such pairs; a side could not
    be matched one to one with them); the triangles this collapses are dropped, and so are pairs of
    opposite triangles it makes (a fin thinner than ``tol`` folded flat: it bounds nothing)."""
    on = np.flatnonzero(np.any(np.abs(np.abs(vertices) - a / 2) == 0, axis=1))
    pairs = on[cKDTree(vertices[on]).query_pairs(tol, output_type="ndarray")]
    if len(pairs) == 0:
        return vertices, triangles
    triangles = _representatives(len(vertices), pairs)[triangles]
    keep = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (triangles[:, 0] != triangles[:, 2])
    used, inverse = np.unique(_drop_opposite_pairs(triangles[keep]), return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3)


def _retriangulate_face(vertices, triangles, axis, value):
    """The cut face on ``x_axis = value`` triangulated anew from its outline alone (manifold3d's
    ``triangulate``): the union leaves vertices inside the cut faces (corners of the parts' cut polygons
    it did not merge) that differ between the sides and that no outline edge could take."""
    face = _face_triangles(vertices, triangles, axis, value)
    if len(face) == 0:
        return triangles
    half = np.stack([triangles[face], np.roll(triangles[face], -1, axis=1)], axis=2).reshape(-1, 2)
    inner = set(map(tuple, half))
    rim = [(u, w) for u, w in half.tolist() if (w, u) not in inner]
    loops = _loops(rim)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    if value < 0:  # the face looks along -x_axis: swap the plane axes so its loops run counterclockwise
        i, j = j, i
    ids = np.concatenate(loops)
    new = ids[np.asarray(triangulate([vertices[loop][:, [i, j]] for loop in loops]), dtype=np.int64)]
    keep = np.ones(len(triangles), dtype=bool)
    keep[face] = False
    return np.vstack([triangles[keep], new.reshape(-1, 3)])


def _loops(edges):
    """Closed loops of directed edges (each vertex's outgoing edges used once; at a vertex where loops
    touch, any order keeps the edges' directions, which is all the triangulation needs)."""
    following = {}
    for u, w in edges:
        following.setdefault(u, []).append(w)
    loops = []
    while following:
        start = next(iter(following))
        loop, v = [], start
        while True:
            loop.append(v)
            w = following[v].pop()
            if not following[v]:
                del following[v]
            v = w
            if v == start and start not in following:
                break
            if v not in following:
                raise RuntimeError("a cut face's outline is not closed")
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def compact(vertices, triangles):
    """Drop the vertices no triangle uses."""
    used, inverse = np.unique(triangles, return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3).astype(np.int64)


def _side(vertices, axis, value):
    return np.flatnonzero(vertices[:, axis] == value)


def _insert_missing(vertex_list, triangles, axis, sign, a, tol, limit):
    """Add to the ``-sign`` side every vertex of the ``sign`` side that it lacks (translated), on its
    nearest outline edge; the ``sign`` side vertex is moved onto that point's image (by at most
    ``limit``, within the plane: where the outlines differ that much, the surface meets the plane at a
    grazing angle, so the move changes the surface by far less)."""
    vertices = np.array(vertex_list)
    shift = np.zeros(3)
    shift[axis] = sign * a
    source = _side(vertices, axis, sign * a / 2)
    target = _side(vertices, axis, -sign * a / 2)
    if len(source) == 0:
        return vertex_list, triangles, False
    if len(target):
        distance, _ = cKDTree(vertices[target]).query(vertices[source] - shift)
        source = source[distance > tol]
    if len(source) == 0:
        return vertex_list, triangles, False
    for v in source:
        edge = _partner_edge(vertices, triangles, v, _side(vertices, axis, sign * a / 2), target, shift, tol)
        triangles, point = _split_edge_at(vertices, triangles, target, vertices[v] - shift, limit, edge)
        point[axis] = -sign * a / 2
        vertices = np.vstack([vertices, point])
        vertices[v] = point + shift
        vertices[v, axis] = sign * a / 2
        target = np.append(target, len(vertices) - 1)
    return list(vertices), triangles, True


def _outline(triangles, side, n):
    """Undirected outline edges ``{(u, w), u < w}`` of the cut face whose vertices are ``side``: edges
    of exactly one triangle with all three vertices on the side (never an edge inside the face)."""
    on_side = np.zeros(n, dtype=bool)
    on_side[side] = True
    in_face = np.all(on_side[triangles], axis=1)
    face_edges = np.sort(np.concatenate([triangles[in_face][:, [k, (k + 1) % 3]] for k in range(3)]), axis=1)
    keys, counts = np.unique(face_edges, axis=0, return_counts=True)
    return {tuple(e) for e in keys[counts == 1].tolist()}, on_side, in_face


def _partner_edge(vertices, triangles, v, side, target, shift, tol):
    """The outline edge of the other side between the partners of ``v``'s two outline neighbours, if
    both have partners and they are joined there (where ``v`` belongs, even if another edge is nearer
    to its image); else None."""
    outline, _, _ = _outline(triangles, side, len(vertices))
    neighbours = [w if u == v else u for u, w in outline if v in (u, w)]
    if len(neighbours) != 2 or len(target) == 0:
        return None
    distance, nearest = cKDTree(vertices[target]).query(vertices[neighbours] - shift)
    if np.any(distance > tol):
        return None
    edge = tuple(sorted(target[nearest].tolist()))
    return edge if edge in _outline(triangles, target, len(vertices))[0] else None


PARTNER_SPLIT_MARGIN = 1e-3
"""Where a vertex goes on its partner edge (:func:`_partner_edge`) when its image lies beyond an end: this
fraction of the edge away from that end (the outlines differ there by a notch of about the weld size)."""


def _split_edge_at(vertices, triangles, side, point, limit, edge=None):
    """Split the outline edge (between two vertices of ``side``, with a triangle of the cut face on one
    side only: never an edge inside the face, where the vertex would not reach the outline) nearest to
    ``point``, or ``edge`` if given, at the point of it nearest to ``point`` (new vertex
    ``len(vertices)``), if that is within ``limit``.

    Returns ``(triangles, the new vertex's position)``."""
    outline, on_side, in_face = _outline(triangles, side, len(vertices))
    if edge is not None:
        p, q = vertices[edge[0]], vertices[edge[1]]
        t = np.clip(np.dot(point - p, q - p) / np.dot(q - p, q - p), PARTNER_SPLIT_MARGIN, 1 - PARTNER_SPLIT_MARGIN)
        foot = p + t * (q - p)
        if np.linalg.norm(foot - point) <= limit:
            return _split(triangles, edge[0], edge[1], len(vertices)), foot
    best = (np.inf, None, None, None)
    for k in range(3):
        u, w = triangles[:, k], triangles[:, (k + 1) % 3]
        candidates = np.flatnonzero(on_side[u] & on_side[w] & in_face)
        candidates = candidates[[(min(x, y), max(x, y)) in outline for x, y in zip(u[candidates], w[candidates])]]
        p, q = vertices[u[candidates]], vertices[w[candidates]]
        d = q - p
        t = np.clip(np.einsum("ij,ij->i", point - p, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        foot = p + t[:, None] * d
        gap = np.linalg.norm(foot - point, axis=1)
        gap[(t <= 0) | (t >= 1)] = np.inf  # at an end point: that vertex is the partner, not a split
        if len(gap) and gap.min() < best[0]:
            i = int(np.argmin(gap))
            best = (gap[i], u[candidates[i]], w[candidates[i]], foot[i])
    if best[0] > limit:
        raise RuntimeError(f"the cut faces on opposite sides do not match: no outline edge near {point}")
    return _split(triangles, best[1], best[2], len(vertices)), best[3]


def _split(triangles, e0, e1, new):
    """Split both triangles at the edge ``e0 e1`` at vertex ``new`` (orientation kept)."""
    rows = []
    for k in range(3):
        u, w = triangles[:, k], triangles[:, (k + 1) % 3]
        for t in np.flatnonzero(((u == e0) & (w == e1)) | ((u == e1) & (w == e0))):
            rows.append((t, k))
    if len(rows) != 2:
        raise RuntimeError(f"edge {e0}-{e1} of a cut face has {len(rows)} triangles, not 2")
    added = []
    triangles = triangles.copy()
    for t, k in rows:
        a, b, c = triangles[t, k], triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]
        triangles[t] = (a, new, c)
        added.append((new, b, c))
    return np.vstack([triangles, added])


def _copy_side(vertices, triangles, axis, a, tol):
    """Give the ``+`` side the ``-`` side's vertices (plus ``a``) and triangulation."""
    low = _side(vertices, axis, -a / 2)
    high = _side(vertices, axis, a / 2)
    shift = np.zeros(3)
    shift[axis] = a
    if len(low) != len(high):
        raise RuntimeError(f"cut faces at x{axis} = -a/2 and +a/2 have {len(low)} and {len(high)} vertices")
    if len(low) == 0:
        return vertices, triangles
    distance, nearest = cKDTree(vertices[low] + shift).query(vertices[high])
    if distance.max() > tol or len(np.unique(nearest)) != len(high):
        raise RuntimeError(f"cut faces at x{axis} = -a/2 and +a/2 do not match (a vertex is "
                           f"{distance.max() / a:.3g} a from its image)")
    image = np.arange(len(vertices))
    image[low[nearest]] = high
    vertices[high] = vertices[low[nearest]] + shift
    vertices[high, axis] = a / 2
    low_faces = _face_triangles(vertices, triangles, axis, -a / 2)
    high_faces = _face_triangles(vertices, triangles, axis, a / 2)
    translated = image[triangles[low_faces]][:, ::-1]  # the + side faces out the other way
    keep = np.ones(len(triangles), dtype=bool)
    keep[high_faces] = False
    return vertices, np.vstack([triangles[keep], translated])


def _face_triangles(vertices, triangles, axis, value):
    """Triangles of the cut face on the plane ``x_axis = value``: all three vertices on it, and not all
    on another cube plane too (a flat triangle on a cube edge belongs to the other face)."""
    on = vertices[:, axis] == value
    result = np.all(on[triangles], axis=1)
    corners = vertices[triangles[result]]
    edge_line = np.zeros(np.count_nonzero(result), dtype=bool)
    for other in {0, 1, 2} - {axis}:
        for side in (-abs(value), abs(value)):
            edge_line |= np.all(corners[:, :, other] == side, axis=1)
    result[np.flatnonzero(result)[edge_line]] = False
    return np.flatnonzero(result)


def glue_copies(vertices, triangles, a, k):
    """The ``k x k x k`` block of copies of a matched cell solid, the base copy at the low corner.

    Copies share the vertices of their common cut faces; those faces (two opposite triangles each)
    are removed. Returns ``(vertices, triangles)``.
    """
    offsets = np.array([[x, y, z] for x in range(k) for y in range(k) for z in range(k)], dtype=np.float64)
    nv = len(vertices)
    all_v = (vertices[None] + a * offsets[:, None]).reshape(-1, 3)
    all_t = (triangles[None] + nv * np.arange(len(offsets))[:, None, None]).reshape(-1, 3)
    # only cut-face vertices can coincide; merge them within the matching tolerance
    boundary = np.flatnonzero(np.any(_near_lattice_plane(all_v, a), axis=1))
    pairs = boundary[cKDTree(all_v[boundary]).query_pairs(MATCH_TOLERANCE * a, output_type="ndarray")]
    all_t = _representatives(len(all_v), pairs)[all_t]
    all_t = _drop_opposite_pairs(all_t)
    used, inverse = np.unique(all_t, return_inverse=True)
    return all_v[used], inverse.reshape(-1, 3).astype(np.int64)


def _near_lattice_plane(points, a):
    """``(n, 3)`` bool: the coordinate is on a plane ``(j + 1/2) a``."""
    r = points / a + 0.5
    return np.abs(r - np.round(r)) <= MATCH_TOLERANCE


def _representatives(n, pairs):
    """For each of ``n`` points, the smallest point of the class the pairs join it to."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    smallest = np.full(labels.max() + 1, n, dtype=np.int64)
    np.minimum.at(smallest, labels, np.arange(n))
    return smallest[labels]


def _drop_opposite_pairs(triangles):
    """Remove triangles that occur twice with opposite orientation (faces between glued copies)."""
    key = np.sort(triangles, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return triangles[counts[inverse.ravel()] == 1]
