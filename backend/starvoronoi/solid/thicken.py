"""Thickening a triangulated mid-surface into one solid: the union of convex pieces (manifold3d).

The solid is the union of

* a *prism* per triangle: the triangle moved by ``±h/2`` along its normal, so every wall is exactly ``h``
  thick and centred on its interface;
* a *junction piece* per edge that is not flat (three or more walls, a bend, or a free edge): the convex
  hull of the edge's two end points offset by ``±h/2`` times the normals of the edge's triangles and,
  where the walls leave an *opening* (more than 180 + 60 degrees between consecutive walls: a free
  edge, a sharp bend, the skin's inner side at a part's concave edge), by the corners of a polygon
  *circumscribed* about the circle of radius ``h/2`` around the edge (:data:`ARC_STEP`). It fills the
  wedges the prisms leave on the outer side of a bend and at junctions and rounds openings; a piece at
  each vertex of such an edge (the vertex offset along its triangles' normals and edges and, at an
  opening, by the polytope of :data:`BALL_DIRECTIONS` scaled to inradius ``h/2``) fills the vertices.
  Every point of every piece is within ``0.6 h`` of the mid-surface, and every point within
  ``cos 30° h/2 = 0.433 h`` of it is solid (the chord that closes a bend of at most 60 degrees on its
  outer side; elsewhere ``h/2``). Rounding with circumscribed polygons keeps openings at least ``h``
  thick: with inscribed ones, the skin at an L-shaped part's concave edge was ``cos 22.5° = 0.924`` of
  its thickness, which the report's thinnest wall showed;
* with ``chamfer = c > 0``, a *chamfer piece* in each corner between two consecutive walls at a
  junction edge meeting at less than 180 degrees: the triangle with legs ``c`` along both wall surfaces
  from the corner where they meet, swept along the edge (flat, so its volume is exact).

Why a union of convex pieces (measured on the paper's 3-icosahedra cell, module ``benchmarks/solid.py``):
manifold3d's batch union is robust (exact predicates with symbolic perturbation, so the coplanar faces
of neighbouring prisms are merged, never left as internal faces or cracks) and its result is by
construction one closed, oriented, self-intersection-free 2-manifold. Offsetting each wall plane and
intersecting the offsets at junctions by hand is exact only where at most three planes meet and needs
its own repair everywhere else.
"""

import numpy as np
from manifold3d import Error, Manifold, Mesh64, OpType
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

FLAT_TOLERANCE = 1e-12
"""Two triangles at an edge are flat (no junction piece) if their in-plane directions away from the edge
are opposite within this (1 + cos of the angle between them)."""


def _unit_rows(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _ball_directions():
    """The 12 vertices of the icosahedron and the 20 of the dodecahedron, unit length (32 points)."""
    phi = (1 + 5**0.5) / 2
    signs = np.array([[s, t] for s in (-1, 1) for t in (-1, 1)], dtype=float)
    ico = np.column_stack([np.zeros(4), signs[:, 0], signs[:, 1] * phi])
    rect = np.column_stack([np.zeros(4), signs[:, 0] / phi, signs[:, 1] * phi])
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    points = [cube] + [np.roll(ico, k, axis=1) for k in range(3)] + [np.roll(rect, k, axis=1) for k in range(3)]
    return _unit_rows(np.vstack(points))


BALL_DIRECTIONS = _ball_directions()
"""Directions of the polytope that rounds vertices at openings: 32 points, 60 facets. Chosen by
measurement among the icosahedron (inradius 0.795), octahedron + cube (0.807), icosahedron + dodecahedron
(0.842) and the once-subdivided icosahedron (0.934, 42 points, 80 facets): scaled to inradius ``h/2``,
its corners stay within ``0.6 h`` of the vertex (the icosahedron's: 0.63 h) with few facets."""

ARC_STEP = np.pi / 3
"""Largest angle between the tangent points of neighbouring sides of the polygon circumscribed about the
circle of radius ``h/2`` that rounds an opening: its corners are then at most ``h / (2 cos 30°) = 0.577 h``
from the edge."""

MIN_CHAMFER_ANGLE = 1e-3
"""Corners between walls within this (radians) of 0 or 180 degrees get no chamfer (nothing to fill)."""

BALL_INRADIUS = 0.8421
"""Inradius of the polytope of :data:`BALL_DIRECTIONS` (its circumradius is 1), rounded down (0.84213)."""


def triangle_normals(vertices, triangles):
    """``(normals (nt, 3), doubled areas (nt,))``; degenerate triangles get a zero normal."""
    t = vertices[triangles]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    normals = np.zeros_like(cross)
    good = area2 > 0
    normals[good] = cross[good] / area2[good, None]
    return normals, area2


def edge_incidence(triangles):
    """``(edges (ne, 2) sorted rows, edge_of (3 nt,) edge index of triangle corner edges)``: edge ``k`` of
    triangle ``t`` runs from corner ``k`` to corner ``k + 1`` and is row ``edge_of[3 t + k]``."""
    half = np.stack([triangles, np.roll(triangles, -1, axis=1)], axis=2).reshape(-1, 2)
    edges, edge_of = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    return edges, edge_of.ravel()


def _edge_walls(vertices, triangles, normals, edge_of):
    """Per edge, the walls (non-degenerate triangles) at it, grouped by edge (``owner`` ascending).

    Returns ``(owner, directions, heights, tri)``: the edge, the unit in-plane direction from the edge
    into the triangle, the triangle's height over the edge, the triangle."""
    nt = len(triangles)
    tri = np.repeat(np.arange(nt), 3)
    corner = np.tile(np.arange(3), nt)
    keep = np.any(normals[tri] != 0, axis=1)
    tri, corner, owner = tri[keep], corner[keep], edge_of[keep]
    p0 = vertices[triangles[tri, corner]]
    p1 = vertices[triangles[tri, (corner + 1) % 3]]
    apex = vertices[triangles[tri, (corner + 2) % 3]]
    u = _unit_rows(p1 - p0)
    w = apex - p0
    across = w - np.sum(w * u, axis=1, keepdims=True) * u
    heights = np.linalg.norm(across, axis=1)
    order = np.argsort(owner, kind="stable")
    return owner[order], across[order] / heights[order, None], heights[order], tri[order]


def _flat_edges(directions, starts):
    """``(ne,)`` bool: the edge has exactly two walls, in one plane on opposite sides of it."""
    count = np.diff(starts)
    flat = np.zeros(len(count), dtype=bool)
    two = np.flatnonzero(count == 2)
    s = starts[two]
    flat[two] = 1 + np.einsum("ij,ij->i", directions[s], directions[s + 1]) <= FLAT_TOLERANCE
    return flat


def _plates(vertices, triangles, normals, edge_of, flat, h, owned):
    """One slab per plate (triangles joined across flat edges: one plane), ``h`` thick, built as a
    mesh: so the Boolean never meets the coincident side faces of neighbouring prisms (which it may
    leave as a crack). A plate the mesh constructor rejects (two fans at a vertex) is made of one
    convex prism per triangle instead. Only the plates whose centroid is ``owned``; with the centroids."""
    good = np.flatnonzero(np.any(normals != 0, axis=1))
    edge_tri = np.repeat(np.arange(len(triangles)), 3)
    flat_corner = flat[edge_of] & np.isin(edge_tri, good)
    order = np.argsort(edge_of[flat_corner], kind="stable")
    pairs = edge_tri[flat_corner][order].reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(triangles),) * 2)
    _, labels = connected_components(graph, directed=False)
    labels = np.unique(labels[good], return_inverse=True)[1]
    sums = np.zeros((labels.max() + 1, 3))
    np.add.at(sums, labels, vertices[triangles[good]].sum(axis=1))
    centroids = sums / (3 * np.bincount(labels))[:, None]
    keep = owned(centroids)
    order = np.argsort(labels, kind="stable")
    groups = np.split(good[order], np.flatnonzero(np.diff(labels[order])) + 1)
    pieces, refs = [], []
    for label in np.flatnonzero(keep):
        tris = groups[label]
        plate = _plate(vertices, triangles[tris], normals[tris], h)
        pieces += plate
        refs += [centroids[label]] * len(plate)
    return pieces, refs


def _plate(vertices, triangles, normals, h):
    reference = normals[np.argmax(np.abs(normals).max(axis=1))]
    flip = normals @ reference < 0
    triangles = np.where(flip[:, None], triangles[:, ::-1], triangles)
    n = (normals * np.where(flip, -1.0, 1.0)[:, None]).mean(axis=0)
    n /= np.linalg.norm(n)
    used, local = np.unique(triangles, return_inverse=True)
    local = local.reshape(-1, 3)
    m = len(used)
    half = np.stack([local, np.roll(local, -1, axis=1)], axis=2).reshape(-1, 2)
    code = half[:, 0] * m + half[:, 1]
    rim = half[~np.isin(code, half[:, 1] * m + half[:, 0])]
    u, w = rim[:, 0], rim[:, 1]
    sides = np.concatenate([np.column_stack([u, u + m, w + m]), np.column_stack([u, w + m, w])])
    mesh_triangles = np.vstack([local, local[:, ::-1] + m, sides])
    points = np.vstack([vertices[used] + 0.5 * h * n, vertices[used] - 0.5 * h * n])
    try:
        plate = Manifold(Mesh64(points, np.ascontiguousarray(mesh_triangles, dtype=np.uint64)))
        if plate.status() == Error.NoError and not plate.is_empty():
            return [plate]
    except Exception:  # manifold3d raises its own error type for a non-manifold plate
        pass
    return [Manifold.hull_points(np.vstack([p + 0.5 * h * nn, p - 0.5 * h * nn]))
            for p, nn in zip(vertices[triangles], normals)]


def _wall_angles(directions, u):
    """Angles of the wall directions around the edge direction ``u`` and the frame ``(w1, w2)`` they are
    measured in."""
    w1 = directions[0]
    w2 = np.cross(u, w1)
    return np.mod(np.arctan2(directions @ w2, directions @ w1), 2 * np.pi), w1, w2


def _gaps(angles):
    """``(first wall, next wall, angle between them)`` going around the edge (a lone wall: itself, 2 pi)."""
    order = np.argsort(angles)
    nxt = np.roll(order, -1)
    gap = np.mod(angles[nxt] - angles[order], 2 * np.pi)
    if len(order) == 1:
        gap[:] = 2 * np.pi
    return order, nxt, gap


def _section(normals, directions, angles, w1, w2, h):
    """Cross-section points of a junction piece (offsets from the edge): ``±h/2`` times the wall normals,
    ``h/2`` into each wall (so that the piece is never flat, even where the walls are nearly so) and,
    where the arc between a wall's normal and the next wall's exceeds :data:`ARC_STEP`, the corners of
    the polygon circumscribed about the circle of radius ``h/2`` that touches it at both normals and at
    points at most :data:`ARC_STEP` apart in between (module notes). Also whether such an opening exists."""
    points = [0.5 * h * normals, -0.5 * h * normals, 0.5 * h * directions]
    order, _, gap = _gaps(angles)
    opening = False
    for i, g in zip(order, gap):
        arc = g - np.pi  # uncovered arc from this wall's normal to the next wall's
        if arc <= ARC_STEP:
            continue
        opening = True
        steps = int(np.ceil(arc / ARC_STEP))
        step = arc / steps  # corners halfway between the tangent points, at h/2 / cos(step/2)
        phi = angles[i] + np.pi / 2 + step * (np.arange(steps) + 0.5)
        radius = 0.5 * h / np.cos(step / 2)
        points.append(radius * (np.cos(phi)[:, None] * w1 + np.sin(phi)[:, None] * w2))
    return np.vstack(points), opening


def _chamfer_pieces(p0, p1, directions, angles, heights, h, c):
    """The chamfer sweeps in the corners (less than 180 degrees) between consecutive walls at an edge."""
    if len(directions) < 2:
        return []
    order, nxt, gap = _gaps(angles)
    pieces = []
    for i, j, g in zip(order, nxt, gap):
        if not MIN_CHAMFER_ANGLE < g < np.pi - MIN_CHAMFER_ANGLE:
            continue
        reach = 0.5 * h / np.tan(g / 2) + c  # how far along each wall the chamfer goes
        if reach > min(heights[i], heights[j]):
            continue  # a wall ends before the chamfer would
        bisector = directions[i] + directions[j]
        corner = 0.5 * h / np.sin(g / 2) * bisector / np.linalg.norm(bisector)
        section = np.array([np.zeros(3), corner + c * directions[i], corner + c * directions[j]])
        pieces.append(Manifold.hull_points(np.vstack([p0 + section, p1 + section])))
    return pieces


def _junction_pieces(vertices, triangles, normals, h, chamfer, edges, walls, flat, owned):
    """Junction pieces of every edge that is not flat, rounding pieces at the vertices of edges with an
    opening, chamfer sweeps (module notes): those whose reference point (edge midpoint, vertex) is
    ``owned``, with the reference points. An edge at an owned vertex is looked at for its opening."""
    owner, directions, heights, tri = walls
    starts = np.searchsorted(owner, np.arange(len(edges) + 1))
    pieces, refs, rounded = [], [], np.zeros(len(vertices), dtype=bool)
    corners = np.unique(edges[~flat])
    corners = corners[owned(vertices[corners])]
    own_edge = owned(0.5 * (vertices[edges[:, 0]] + vertices[edges[:, 1]]))
    near = np.zeros(len(vertices), dtype=bool)
    near[corners] = True
    for e in np.flatnonzero(~flat & (own_edge | near[edges[:, 0]] | near[edges[:, 1]])):
        s, f = starts[e], starts[e + 1]
        if f == s:
            continue
        p0, p1 = vertices[edges[e, 0]], vertices[edges[e, 1]]
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        angles, w1, w2 = _wall_angles(directions[s:f], u)
        section, opening = _section(normals[tri[s:f]], directions[s:f], angles, w1, w2, h)
        piece = Manifold.hull_points(np.vstack([p0 + section, p1 + section]))
        if piece.is_empty():  # an edge too short for a hull: a rounding piece at its ends instead
            opening = True
        rounded[edges[e]] |= opening
        if not own_edge[e]:
            continue
        pieces.append(piece)
        if chamfer > 0:
            pieces += _chamfer_pieces(p0, p1, directions[s:f], angles, heights[s:f], h, chamfer)
        refs += [0.5 * (p0 + p1)] * (len(pieces) - len(refs))
    pieces += _vertex_pieces(vertices, triangles, normals, edges, corners, rounded, h)
    return pieces, refs + list(vertices[corners])


def _vertex_pieces(vertices, triangles, normals, edges, corners, rounded, h):
    """At each vertex of a non-flat edge: the hull of the vertex offset by ``±h/2`` times its triangles'
    normals and by ``h/2`` along its edges (which fills the pocket that plates bent around a vertex
    leave, down to the vertex), and, at the vertices in ``rounded``, by :data:`BALL_DIRECTIONS` scaled
    to the inradius ``h/2``."""
    corner_tri = np.repeat(np.arange(len(triangles)), 3)
    flat_corners = triangles.ravel()
    order = np.argsort(flat_corners, kind="stable")
    starts = np.searchsorted(flat_corners[order], np.arange(len(vertices) + 1))
    ends = np.concatenate([edges, edges[:, ::-1]])
    ends = ends[np.argsort(ends[:, 0], kind="stable")]
    edge_starts = np.searchsorted(ends[:, 0], np.arange(len(vertices) + 1))
    ball = 0.5 * h / BALL_INRADIUS * BALL_DIRECTIONS
    pieces = []
    for v in corners:
        n = normals[corner_tri[order[starts[v]:starts[v + 1]]]]
        along = vertices[ends[edge_starts[v]:edge_starts[v + 1], 1]] - vertices[v]
        along = 0.5 * h * along / np.linalg.norm(along, axis=1, keepdims=True)
        points = [0.5 * h * n, -0.5 * h * n, along] + ([ball] if rounded[v] else [])
        pieces.append(Manifold.hull_points(vertices[v] + np.vstack(points)))
    return pieces


def _everything(points):
    return np.ones(len(points), dtype=bool)


def pieces(vertices, triangles, thickness, chamfer=0.0, owned=_everything):
    """The convex (and plate) pieces of the module notes whose union is the solid of a mid-surface, and
    a reference point of each (its plate's centroid, edge midpoint or vertex: translated copies of a
    periodic surface give translated references, so each piece can be owned by one cell).

    Parameters
    ----------
    vertices : (nv, 3) float64
    triangles : (nt, 3) int64
        A conforming triangulation (neighbouring triangles share vertex indices), any orientation.
    thickness, chamfer : float
        Wall thickness ``h`` and chamfer leg ``c`` (same unit as ``vertices``), already checked.
    owned : callable
        ``(n, 3)`` reference points -> ``(n,)`` bool: which pieces to build (all by default).

    Returns
    -------
    list of Manifold, (n, 3) float64
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    normals, _ = triangle_normals(vertices, triangles)
    edges, edge_of = edge_incidence(triangles)
    walls = _edge_walls(vertices, triangles, normals, edge_of)
    flat = _flat_edges(walls[1], np.searchsorted(walls[0], np.arange(len(edges) + 1)))
    plates, plate_refs = _plates(vertices, triangles, normals, edge_of, flat, thickness, owned)
    junctions, junction_refs = _junction_pieces(vertices, triangles, normals, thickness, chamfer, edges, walls,
                                                flat, owned)
    return plates + junctions, np.array(plate_refs + junction_refs).reshape(-1, 3)


def thicken(vertices, triangles, thickness, chamfer=0.0):
    """The solid of a mid-surface: the union of its :func:`pieces`, as a ``Manifold``."""
    return union(pieces(vertices, triangles, thickness, chamfer)[0])


UNION_GROUP = 8
"""Pieces joined per Boolean in :func:`union`."""


def union(solids):
    """The union of many small solids, joined level by level in groups of :data:`UNION_GROUP` neighbours
    (Morton order of their centres): neighbours are joined while they are small. Measured on the
    paper's cell (2168 parts): 2.3 s CPU against 3.3 s for one ``batch_boolean`` of all (groups of 4
    and 16: 2.4 s)."""
    level = list(solids)
    if not level:
        return Manifold()
    centres = np.array([np.reshape(s.bounding_box(), (2, 3)).mean(axis=0) for s in level])
    while len(level) > 1:
        order = _morton_order(centres)
        groups = [order[i:i + UNION_GROUP] for i in range(0, len(order), UNION_GROUP)]
        level = [Manifold.batch_boolean([level[i] for i in g], OpType.Add) for g in groups]
        for solid in level:
            solid.num_tri()  # evaluate now: left lazy, manifold3d flattens the nested unions into one
        centres = np.array([centres[g].mean(axis=0) for g in groups])
    return level[0]


def _morton_order(points, bits=10):
    """Indices of ``points`` along the Z-order curve of their bounding box."""
    low, span = points.min(axis=0), np.ptp(points, axis=0)
    cells = np.floor((points - low) / np.where(span > 0, span, 1) * (2**bits - 1)).astype(np.int64)
    code = np.zeros(len(points), dtype=np.int64)
    for b in range(bits):
        for axis in range(3):
            code |= ((cells[:, axis] >> b) & 1) << (3 * b + axis)
    return np.argsort(code, kind="stable")
