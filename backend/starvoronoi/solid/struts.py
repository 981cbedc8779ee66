"""Printable strut solids: a strut network's cylinders joined at its nodes as one watertight body (issue 24).

The solid of struts of radius ``r`` is the union (manifold3d, :func:`.thicken.union`) of

* a *rod* per strut: the prism over a regular :data:`SEGMENTS`-gon from one node to the other, of
  circumradius ``R = r sqrt(2 pi / (n sin(2 pi / n)))``, so its cross-section has the circle's area
  ``pi r^2`` (the frame model's ``A``; its second moment is ``1.0026 pi r^4 / 4`` for n = 16) and every point
  within ``R cos(pi / n) = 0.994 r`` of the axis is solid;
* a *ball* per node: manifold3d's sphere whose inradius is the largest ``R`` of the node's struts times
  :data:`BALL_MARGIN`, so it holds every rod's end cap (the rods end at the node centre) and the Boolean
  never meets a cap grazing a ball face.

A periodic network's cell solid takes one copy of every rod (the one whose midpoint lies in the
half-open cell) and every ball (its free node), cut and moved into ``[-a/2, a/2]^3`` and matched across
opposite cube faces exactly as a shell's cell solid (:mod:`.periodic`); blocks are glued copies
(:func:`.build.block_solid`). A bounded network's solid is the union cut to its part, with the part's
skin (:func:`.thicken.thicken` of the boundary, as :func:`.build.part_solid` makes it). The
:class:`~.solid.Solid` records the strut *diameter* ``2 r`` as its ``thickness`` (the report's thinnest
wall is measured against it) and ``pi r^2 L / V`` as its density estimate (the slender-strut volume,
which counts the joints' overlaps twice and leaves out the balls).

Why rods and balls rather than hulls of the struts' end rings at each node: a ball is one convex piece
per node whatever the node's degree and the angles of its struts, holds every cap by construction, and
adds only the joint material a printed lattice has anyway; the extra volume is what makes the solid
stiffer than the frame model (the node-stiffening error measured in ``benchmarks/strut_solid_fe.py``).
"""

import numpy as np
from manifold3d import Manifold

from starvoronoi._checks import real_array

from . import periodic, pores
from .mesh import checked, from_manifold, to_manifold
from .periodic import compact
from .solid import Solid
from .thicken import thicken, union

SEGMENTS = 16
"""Sides of a rod's cross-section polygon (and circular segments of a ball)."""

EQUAL_AREA = np.sqrt(2 * np.pi / (SEGMENTS * np.sin(2 * np.pi / SEGMENTS)))
"""Circumradius of the rod polygon per unit strut radius: the polygon's area is ``pi r^2``."""

BALL_INRADIUS = 0.9542
"""Inradius of manifold3d's sphere of :data:`SEGMENTS` circular segments per unit radius (measured)."""

BALL_MARGIN = 1.02
"""A ball's inradius is this times the largest rod circumradius at its node."""


def strut_radii(radius, count):
    """``radius`` (one, or one per strut) as a ``(count,)`` float array; ``ValueError`` for NaN, infinite,
    zero or negative radii or the wrong count."""
    r = real_array(radius, "strut radius (m)", "one number or one per strut")
    if r.ndim > 1 or (r.ndim == 1 and len(r) != count):
        raise ValueError(f"strut radius must be one number or one per strut ({count}), got shape {r.shape}")
    r = np.broadcast_to(r, (count,)).astype(float)
    if not np.all(np.isfinite(r)):
        raise ValueError(f"strut radius must be a finite number (m), got {radius!r}")
    if not np.all(r > 0):
        raise ValueError(f"strut radius must be positive (m), got {r[np.argmin(r)]!r}")
    return r


def rod(p0, p1, radius):
    """The prism of the module notes from ``p0`` to ``p1`` (a convex hull of two polygon rings)."""
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    phi = 2 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    ring = EQUAL_AREA * radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return Manifold.hull_points(np.vstack([p0 + ring, p1 + ring]))


def ball(centre, radius):
    """The node ball of the module notes for struts of largest radius ``radius``."""
    size = BALL_MARGIN * EQUAL_AREA * radius / BALL_INRADIUS
    return Manifold.sphere(size, SEGMENTS).translate(tuple(centre))


def node_radii(edges, radii, n_nodes):
    """``(n_nodes,)`` the largest radius of the struts at each node (0 where none)."""
    largest = np.zeros(n_nodes)
    np.maximum.at(largest, edges[:, 0], radii)
    np.maximum.at(largest, edges[:, 1], radii)
    return largest


def check_open(nodes, edges, radius, low, high, walls=None):
    """``ValueError`` if struts of that (largest) radius fill a pore or a channel reaching the box
    ``[low, high]`` (the shells' grid test, :func:`.pores.check_pores`, on the struts as segments: the
    pore space is where the distance to every axis, and to the ``walls`` triangles of ``nodes`` (a
    part's boundary, so the space outside it is no pore), exceeds ``r``)."""
    segments = np.column_stack([edges, edges[:, 1]])  # degenerate triangles: sampled along the strut
    if walls is not None:
        segments = np.vstack([segments, walls])
    try:
        pores.check_pores(nodes, segments, low, high, 2 * radius)
    except ValueError as problem:
        raise ValueError(f"strut radius {radius * 1e3:.4g} mm is too large, the struts swallow the space "
                         f"between them (as walls of thickness 2 r): {problem}") from None


def cell_solid(nodes, edges, periodic_source, size, radius, density_estimate=None):
    """The solid of one cell of a periodic strut network, cut to ``[-a/2, a/2]^3`` with matching cut faces.

    Parameters
    ----------
    nodes : (n, 3) float, edges : (m, 2) int
        The network's struts (``StrutNetwork.nodes`` / ``edges``: free nodes and the images struts reach).
    periodic_source : (n,) int
        The free node each node is an image of.
    size : float
        Cell size ``a`` (m).
    radius : float or (m,) array_like
        Strut radius (m), one or per strut.
    density_estimate : float, optional
        ``pi r^2 L / a^3`` for the report.
    """
    r = strut_radii(radius, len(edges))
    half = size / 2
    if 2 * r.max() >= size:
        raise ValueError(f"strut radius {r.max() * 1e3:.4g} mm is not below half the cell size "
                         f"{size * 1e3:.4g} mm: the struts would fill the cell")
    shifts = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)], dtype=float)
    tiled = (nodes[None] + size * shifts[:, None]).reshape(-1, 3)
    tiled_edges = (edges[None] + len(nodes) * np.arange(len(shifts))[:, None, None]).reshape(-1, 2)
    check_open(tiled, tiled_edges, float(r.max()), -half, half)
    pieces = []
    for (u, w), ru in zip(edges, r):
        middle = 0.5 * (nodes[u] + nodes[w])
        shift = size * np.floor(middle / size + 0.5 + periodic.OWNER_OFFSET)
        pieces.append(rod(nodes[u] - shift, nodes[w] - shift, ru))
    free = np.flatnonzero(periodic_source == np.arange(len(nodes)))
    at_node = node_radii(periodic_source[edges], r, len(nodes))
    for v in free:
        shift = size * np.floor(nodes[v] / size + 0.5 + periodic.OWNER_OFFSET)
        pieces.append(ball(nodes[v] - shift, at_node[v]))
    parts = periodic.parts_in_cell(pieces, size)
    # as in the shell's cell solid: one relation lets manifold3d merge the parts' coplanar cut faces
    v, t = from_manifold(union(parts).as_original().simplify())
    v, t = compact(*periodic.match_cut_faces(v, t, size, periodic.MOVE_LIMIT * 2 * float(r.min())))
    v, t = checked(v, t)
    return Solid(v, t, size, 2 * float(r.max()), 0.0, size**3, density_estimate,
                 bounds=(np.full(3, -half), np.full(3, half)))


def part_solid(nodes, edges, radius, part_vertices, part_faces, skin_triangles=None, skin_thickness=None,
               density_estimate=None):
    """Struts cut to a part, with the part's skin (inside the part) as one body.

    Parameters
    ----------
    nodes : (n, 3) float, edges : (m, 2) int
        The struts (m).
    radius : float or (m,) array_like
    part_vertices, part_faces
        The part: a closed outward-oriented mesh.
    skin_triangles : (ns, 3) int, optional
        Triangles of ``part_vertices`` on the boundary; thickened by ``2 skin_thickness`` and cut to the
        part they give a skin ``skin_thickness`` (default the strut diameter) thick inside it.
    density_estimate : float, optional
        ``pi r^2 L / V`` for the report.
    """
    r = strut_radii(radius, len(edges))
    lo, hi = part_vertices.min(axis=0), part_vertices.max(axis=0)
    if 2 * r.max() >= float(np.min(hi - lo)):
        raise ValueError(f"strut radius {r.max() * 1e3:.4g} mm is not below half the part's smallest extent "
                         f"{np.min(hi - lo) * 1e3:.4g} mm: the struts would fill the part")
    offset = len(nodes)
    check_open(np.vstack([nodes, part_vertices]), edges, float(r.max()), lo, hi, part_faces + offset)
    pieces = [rod(nodes[u], nodes[w], ru) for (u, w), ru in zip(edges, r)]
    at_node = node_radii(edges, r, len(nodes))
    pieces += [ball(p, rv) for p, rv in zip(nodes, at_node) if rv > 0]
    body = union(pieces)
    if skin_triangles is not None and len(skin_triangles):
        s = 2 * float(r.max()) if skin_thickness is None else float(real_array(skin_thickness, "skin thickness (m)",
                                                                                 "a number"))
        if not (np.isfinite(s) and 0 < s < float(np.min(hi - lo)) / 2):
            raise ValueError(f"skin thickness {s:.4g} m (by default the strut diameter) must be positive and "
                             f"below half the part's smallest extent {np.min(hi - lo):.4g} m")
        body = body + thicken(part_vertices, skin_triangles, 2 * s)
    part = to_manifold(part_vertices, part_faces)
    v, t = checked(*from_manifold(body ^ part))
    return Solid(v, t, None, 2 * float(r.max()), 0.0, float(part.volume()), density_estimate, bounds=(lo, hi))


def nearest_struts(points, p0, p1, chunk=256):
    """For each point, the nearest segment ``p0[s] -> p1[s]`` and the parameter ``t`` in ``[0, 1]`` of the
    point's foot on it: ``(s (n,) int, t (n,) float)``."""
    d = p1 - p0
    dd = np.einsum("si,si->s", d, d)
    best = np.full(len(points), np.inf)
    which = np.zeros(len(points), dtype=np.int64)
    where = np.zeros(len(points))
    for start in range(0, len(points), chunk):
        rel = points[start:start + chunk, None, :] - p0[None]
        t = np.clip(np.einsum("nsi,si->ns", rel, d) / dd, 0, 1)
        gap = np.sum((rel - t[..., None] * d[None]) ** 2, axis=2)
        k = np.argmin(gap, axis=1)
        rows = np.arange(len(k))
        best[start:start + chunk], which[start:start + chunk] = gap[rows, k], k
        where[start:start + chunk] = t[rows, k]
    return which, where


def follow_struts(vertices, p0, p1, q0, q1, F):
    """A strut solid's ``vertices`` carried along by its struts moving from ``p0 -> p1`` to ``q0 -> q1``
    under the mean deformation ``F`` (for display): each vertex keeps its foot's place on the nearest
    strut's chord and its offset from the axis, turned by ``F`` (the beams' bending between the nodes is
    not drawn)."""
    s, t = nearest_struts(vertices, p0, p1)
    foot = p0[s] + t[:, None] * (p1[s] - p0[s])
    moved = q0[s] + t[:, None] * (q1[s] - q0[s])
    return moved + (vertices - foot) @ np.asarray(F).T
