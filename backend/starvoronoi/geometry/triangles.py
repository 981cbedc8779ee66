"""Vectorized primitives on triangles: solid angles, point distances, crossings.

All functions broadcast over leading axes, so ``points[:, None, :]`` against
``a[None, :, :]`` evaluates every point against every triangle.
"""

import numpy as np

from starvoronoi import config

_CHUNK_PAIRS = 2_000_000
"""Point-triangle pairs evaluated at once by the chunked reductions (bounds memory)."""


def signed_solid_angles(a, b, c):
    """Signed solid angle of triangles seen from the origin (Van Oosterom–Strackee).

    Parameters
    ----------
    a, b, c : (..., 3) float arrays
        Triangle corners relative to the viewpoint.

    Returns
    -------
    (...,) float array
        Solid angle in steradians, in (-2 pi, 2 pi]; positive when ``(a, b, c)``
        is counter-clockwise seen from the viewpoint, i.e. ``det[a, b, c] > 0``.
    """
    la = np.linalg.norm(a, axis=-1)
    lb = np.linalg.norm(b, axis=-1)
    lc = np.linalg.norm(c, axis=-1)
    numerator = np.einsum("...i,...i->...", a, np.cross(b, c))
    denominator = (
        la * lb * lc
        + np.einsum("...i,...i->...", a, b) * lc
        + np.einsum("...i,...i->...", a, c) * lb
        + np.einsum("...i,...i->...", b, c) * la
    )
    return 2.0 * np.arctan2(numerator, denominator)


def point_triangle_distances(points, a, b, c):
    """Euclidean distance from points to (filled) triangles.

    Parameters
    ----------
    points : (..., 3) float array
    a, b, c : (..., 3) float arrays
        Triangle corners; broadcast against ``points``. Triangles must not be
        degenerate.

    Returns
    -------
    (...,) float array
        Distance from each point to the closest point of its triangle, in the
        unit of the coordinates.
    """
    ab = b - a
    ac = c - a
    normal = np.cross(ab, ac)
    normal_sq = np.einsum("...i,...i->...", normal, normal)
    ap = points - a
    # Barycentric coordinates of the point's projection onto the triangle plane.
    beta = np.einsum("...i,...i->...", np.cross(ap, ac), normal) / normal_sq
    gamma = np.einsum("...i,...i->...", np.cross(ab, ap), normal) / normal_sq
    inside = (beta >= 0.0) & (gamma >= 0.0) & (beta + gamma <= 1.0)
    plane_distance = np.abs(np.einsum("...i,...i->...", ap, normal)) / np.sqrt(normal_sq)
    edge_distance = np.minimum(
        np.minimum(_point_segment_distances(points, a, b), _point_segment_distances(points, b, c)),
        _point_segment_distances(points, c, a),
    )
    return np.where(inside, plane_distance, edge_distance)


def _point_segment_distances(points, p, q):
    """Euclidean distance from points to segments ``[p, q]`` (broadcast, (...,))."""
    pq = q - p
    t = np.einsum("...i,...i->...", points - p, pq) / np.einsum("...i,...i->...", pq, pq)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(points - p - t[..., None] * pq, axis=-1)


def min_distance_to_triangles(points, corners):
    """Distance from each point to the nearest of a set of triangles (brute force, chunked).

    Parameters
    ----------
    points : (n, 3) float array
    corners : (F, 3, 3) float array
        ``corners[f, k]`` is corner ``k`` of triangle ``f``.

    Returns
    -------
    (n,) float array
    """
    out = np.empty(len(points))
    step = max(1, _CHUNK_PAIRS // max(1, len(corners)))
    a, b, c = (corners[None, :, k] for k in range(3))
    for start in range(0, len(points), step):
        chunk = points[start : start + step, None, :]
        out[start : start + step] = point_triangle_distances(chunk, a, b, c).min(axis=1)
    return out


def winding_numbers(points, corners):
    """Generalized winding number of a closed triangle surface around points (chunked).

    Parameters
    ----------
    points : (n, 3) float array
    corners : (F, 3, 3) float array
        Outward-oriented triangles, ``corners[f, k]`` corner ``k`` of triangle ``f``.

    Returns
    -------
    (n,) float array
        Sum of signed solid angles over ``4 pi``: 1 inside, 0 outside a closed,
        outward-oriented, embedded surface.
    """
    out = np.empty(len(points))
    step = max(1, _CHUNK_PAIRS // max(1, len(corners)))
    for start in range(0, len(points), step):
        relative = corners[None, :, :, :] - points[start : start + step, None, None, :]
        angles = signed_solid_angles(relative[:, :, 0], relative[:, :, 1], relative[:, :, 2])
        out[start : start + step] = angles.sum(axis=1) / (4.0 * np.pi)
    return out


def candidate_triangle_pairs(corners):
    """Pairs of triangles whose axis-aligned bounding boxes overlap, via a uniform grid.

    Parameters
    ----------
    corners : (F, 3, 3) float array

    Returns
    -------
    (k, 2) int64 array
        Unique pairs ``(i, j)`` with ``i < j``.
    """
    box_lo = corners.min(axis=1)
    box_hi = corners.max(axis=1)
    scene_lo = box_lo.min(axis=0)
    # Grid cells the size of a typical triangle keep both the number of cells a
    # triangle touches and the number of triangles per cell small.
    cell = np.median((box_hi - box_lo).max(axis=1))
    cell_lo = np.floor((box_lo - scene_lo) / cell).astype(np.int64)
    cell_hi = np.floor((box_hi - scene_lo) / cell).astype(np.int64)
    extent = cell_hi - cell_lo + 1
    counts = extent.prod(axis=1)
    triangle = np.repeat(np.arange(len(corners)), counts)
    # Enumerate each triangle's cells: local linear index -> (i, j, k) offsets.
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ex = extent[triangle]
    offset = np.stack([local % ex[:, 0], (local // ex[:, 0]) % ex[:, 1], local // (ex[:, 0] * ex[:, 1])], axis=1)
    ijk = cell_lo[triangle] + offset
    grid_shape = cell_hi.max(axis=0) + 1
    cell_id = (ijk[:, 0] * grid_shape[1] + ijk[:, 1]) * grid_shape[2] + ijk[:, 2]
    order = np.argsort(cell_id, kind="stable")
    cell_id, triangle = cell_id[order], triangle[order]
    starts = np.flatnonzero(np.r_[True, cell_id[1:] != cell_id[:-1]])
    sizes = np.diff(np.r_[starts, len(cell_id)])
    # All ordered pairs within each cell, keeping i < j.
    pair_counts = sizes * sizes
    first = np.repeat(starts, pair_counts)
    local = np.arange(pair_counts.sum()) - np.repeat(np.cumsum(pair_counts) - pair_counts, pair_counts)
    size_rep = np.repeat(sizes, pair_counts)
    i = triangle[first + local // size_rep]
    j = triangle[first + local % size_rep]
    keep = i < j
    # One int64 key per pair: a 1-D unique is much faster than a row-wise one.
    keys = np.unique(i[keep] * len(corners) + j[keep])
    pairs = np.stack([keys // len(corners), keys % len(corners)], axis=1)
    overlap = np.all(box_lo[pairs[:, 0]] <= box_hi[pairs[:, 1]], axis=1) & np.all(
        box_lo[pairs[:, 1]] <= box_hi[pairs[:, 0]], axis=1
    )
    return pairs[overlap]


def segments_cross_triangles(p, q, a, b, c, tolerance):
    """Whether segments pass through triangles, from one side of the plane to the other.

    The crossing point may lie on the triangle's border (so a segment crossing
    an edge shared by two coplanar triangles is caught), but the endpoints must
    lie strictly on opposite sides of the plane: segments that end on the
    triangle or run in its plane do not count.

    Parameters
    ----------
    p, q : (k, 3) float arrays
        Segment endpoints.
    a, b, c : (k, 3) float arrays
        Triangle corners.
    tolerance : float
        Absolute distance below which an endpoint counts as on the triangle's
        plane. The crossing may lie outside the triangle by a barycentric margin
        of ``config.DEGENERATE_REL_SIZE``.

    Returns
    -------
    (k,) bool array
    """
    normal = np.cross(b - a, c - a)
    unit = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    height_p = np.einsum("ij,ij->i", p - a, unit)
    height_q = np.einsum("ij,ij->i", q - a, unit)
    straddles = ((height_p > tolerance) & (height_q < -tolerance)) | (
        (height_p < -tolerance) & (height_q > tolerance)
    )
    result = np.zeros(len(p), dtype=bool)
    s = np.flatnonzero(straddles)
    t = height_p[s] / (height_p[s] - height_q[s])
    crossing = p[s] + t[:, None] * (q[s] - p[s])
    normal_sq = np.einsum("ij,ij->i", normal[s], normal[s])
    ax = crossing - a[s]
    beta = np.einsum("ij,ij->i", np.cross(ax, c[s] - a[s]), normal[s]) / normal_sq
    gamma = np.einsum("ij,ij->i", np.cross(b[s] - a[s], ax), normal[s]) / normal_sq
    margin = config.DEGENERATE_REL_SIZE
    result[s] = (beta >= -margin) & (gamma >= -margin) & (beta + gamma <= 1.0 + margin)
    return result


def find_self_intersections(vertices, faces, tolerance):
    """Pairs of triangles with no common vertex that cross each other.

    Two such triangles intersect transversally exactly when an edge of one passes
    through the other (:func:`segments_cross_triangles`). Coplanar overlaps and
    triangles that share a vertex are not examined.

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    tolerance : float
        Absolute distance, see :func:`segments_cross_triangles`.

    Returns
    -------
    (k, 2) int64 array
        Crossing pairs ``(i, j)``, ``i < j``.
    """
    corners = vertices[faces]
    pairs = candidate_triangle_pairs(corners)
    fi, fj = faces[pairs[:, 0]], faces[pairs[:, 1]]
    shares_vertex = (fi[:, :, None] == fj[:, None, :]).any(axis=(1, 2))
    pairs = pairs[~shares_vertex]
    crossing = np.zeros(len(pairs), dtype=bool)
    for edge_of, other in ((0, 1), (1, 0)):
        edge_tri = corners[pairs[:, edge_of]]
        tri = corners[pairs[:, other]]
        for k in range(3):
            crossing |= segments_cross_triangles(
                edge_tri[:, k], edge_tri[:, (k + 1) % 3], tri[:, 0], tri[:, 1], tri[:, 2], tolerance
            )
    return pairs[crossing]
