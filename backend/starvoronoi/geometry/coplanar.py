"""Flat regions of a triangle mesh made exactly flat: vertices moved onto the planes they nearly lie on.

Mesh files store float32 coordinates (STL, Blender meshes), so the two triangles of a rotated quad are
coplanar only to about 6e-8 of the part's size. The diagram construction resolves exactly coplanar
triangles (one plane) and clearly distinct ones, but planes a rounding error apart give cells open at
their seams. Triangles whose neighbours lie within a small distance of their plane are therefore grouped
into flat regions, regions on one plane (disjoint, or facing the other way) are merged, and the vertices
and the planes are moved together, as little as possible, until every vertex lies on the planes of all its
regions (``snap_to_planes``: four or more planes meet at every vertex of a quad mesh).
"""

import numpy as np
from scipy.sparse import csr_matrix, identity
from scipy.sparse.linalg import spsolve

from starvoronoi.geometry.clusters import clusters_up_to_sign, components


def triangle_planes(corners):
    """Unit normals ``(F, 3)``, offsets ``(F,)`` (``n . x + b = 0``) and areas ``(F,)`` of triangles
    ``corners (F, 3, 3)``."""
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(cross, axis=1)
    normals = cross / length[:, None]
    return normals, -np.einsum("ij,ij->i", normals, corners[:, 0]), 0.5 * length


def edge_heights(vertices, faces, face_edges, normals, offsets):
    """For every edge, its two faces and how high each one's far vertex lies above the other's plane:
    ``(face_1, face_2, height_1, height_2)``, ``height_1`` of ``face_1``'s far vertex above ``face_2``'s plane.

    ``face_edges (F, 3)`` is the edge index of each half-edge (``ClosedMesh.face_edges``).
    """
    apex = faces[:, [2, 0, 1]].ravel()  # the vertex of face f opposite its half-edge k
    order = np.argsort(face_edges.ravel(), kind="stable")  # the two half-edges of every edge side by side
    half_1, half_2 = order[0::2], order[1::2]
    face_1, face_2 = half_1 // 3, half_2 // 3
    height_1 = np.einsum("ij,ij->i", normals[face_2], vertices[apex[half_1]]) + offsets[face_2]
    height_2 = np.einsum("ij,ij->i", normals[face_1], vertices[apex[half_2]]) + offsets[face_1]
    return face_1, face_2, height_1, height_2


def flat_regions(vertices, faces, face_edges, distance):
    """Region index per triangle: edge neighbours whose far vertices lie within ``distance`` of each other's
    plane (and which face the same way) are joined, transitively."""
    normals, offsets, _ = triangle_planes(vertices[faces])
    face_1, face_2, height_1, height_2 = edge_heights(vertices, faces, face_edges, normals, offsets)
    same_way = np.einsum("ij,ij->i", normals[face_1], normals[face_2]) > 0.0
    flat = same_way & (np.abs(height_1) <= distance) & (np.abs(height_2) <= distance)
    return components(np.column_stack([face_1[flat], face_2[flat]]), len(faces))


def fitted_planes(vertices, faces, region, face_sign=None):
    """Area-weighted plane ``(normals (R, 3), offsets (R,))`` of each region, through its weighted centroid;
    ``face_sign (F,)`` (+-1) turns triangles to one side first (faces of one plane facing opposite ways)."""
    corners = vertices[faces]
    normals, _, areas = triangle_planes(corners)
    if face_sign is not None:
        normals = normals * face_sign[:, None]
    count = region.max() + 1
    weighted = np.stack([np.bincount(region, weights=areas * normals[:, k], minlength=count) for k in range(3)], 1)
    centroid = np.stack([np.bincount(region, weights=areas * corners[:, :, k].mean(axis=1), minlength=count)
                         for k in range(3)], 1) / np.bincount(region, weights=areas, minlength=count)[:, None]
    plane_normals = weighted / np.linalg.norm(weighted, axis=1, keepdims=True)
    return plane_normals, -np.einsum("ij,ij->i", plane_normals, centroid)


def merged_planes(plane_normals, plane_offsets, distance, normal_tolerance=1e-5):
    """``(plane, sign)`` per region: regions whose planes agree up to orientation (unit normals within
    ``normal_tolerance``, offsets within ``distance``) are one plane, so that disjoint faces of one plane,
    and faces of it facing the other way, end up on exactly one plane; ``sign`` is -1 where a region faces
    opposite to its plane's first region."""
    features = np.column_stack([plane_normals, plane_offsets * (normal_tolerance / distance)])
    n = len(plane_offsets)
    plane = clusters_up_to_sign(features, normal_tolerance * np.sqrt(2.0))
    first = np.full(plane.max() + 1, -1, dtype=np.int64)
    first[plane[::-1]] = np.arange(n)[::-1]
    sign = np.where(np.einsum("ij,ij->i", plane_normals, plane_normals[first[plane]]) >= 0.0, 1.0, -1.0)
    return plane, sign


def _incidence_jacobian(x, n, incidence_vertex, incidence_plane, coordinate_column, plane_column, plane_weight):
    """Sparse derivative of the residuals ``n_p . x_v + b_p`` (one row per incidence) by the free vertex
    coordinates (``coordinate_column (V, 3)``) and the moving planes' ``(n, b) / plane_weight`` (columns
    ``plane_column + k``); fixed coordinates and planes (column -1) have none."""
    rows = np.arange(len(incidence_vertex))
    row, column, value = [], [], []
    on_plane = plane_column[incidence_plane] >= 0
    for k in range(3):
        on_vertex = coordinate_column[incidence_vertex, k] >= 0
        row += [rows[on_vertex], rows[on_plane]]
        column += [coordinate_column[incidence_vertex[on_vertex], k], plane_column[incidence_plane[on_plane]] + k]
        value += [n[incidence_plane[on_vertex], k], plane_weight * x[incidence_vertex[on_plane], k]]
    row.append(rows[on_plane])
    column.append(plane_column[incidence_plane[on_plane]] + 3)
    value.append(np.full(np.count_nonzero(on_plane), plane_weight))
    n_columns = np.count_nonzero(coordinate_column >= 0) + 4 * np.count_nonzero(plane_column >= 0)
    return csr_matrix((np.concatenate(value), (np.concatenate(row), np.concatenate(column))),
                      shape=(len(rows), n_columns))


def snap_to_planes(vertices, faces, region, region_plane, plane_normals, plane_offsets, moved_regions, flat,
                   rounding, held, max_steps=8):
    """``(vertices, converged)``: the vertices of the regions flagged in ``moved_regions`` and the planes of
    those regions moved together, by Gauss-Newton steps of least norm, until every vertex lies on the plane
    of every ``flat`` region it touches within ``rounding``.

    Moving the vertices alone onto fixed fitted planes is not enough: where four or more flat faces meet
    at a vertex (every vertex of a quad mesh) their fitted planes do not pass through one point, and the
    least-squares vertex leaves each face bent by about the input's rounding (4e-9 of a torus's size, above
    ``config.PLANE_TOLERANCE``). The planes (``n . x + b = 0`` per row of ``region_plane``'s values) are
    therefore unknowns too, made cheap to move by a weight, and the constraints ``n_p . x_v + b_p = 0``
    bilinear: from residuals of float32 rounding two or three steps reach float64 rounding. Planes of
    regions already flat to rounding (not in ``moved_regions``) and vertices of no moved region stay, and
    so do the coordinates flagged in ``held (V, 3)``.
    """
    n_planes = len(plane_offsets)
    pair = np.unique(faces.ravel() * n_planes + np.repeat(region_plane[region], 3))
    # a plane of a single triangle passes through its vertices wherever they go: it constrains nothing
    # (kept, the 16 triangles around a UV sphere's pole would pin their vertices, and no flat mesh is near)
    constraining = np.zeros(n_planes, dtype=bool)
    constraining[region_plane[flat]] = True
    constraining &= np.bincount(region_plane[region], minlength=n_planes) >= 2
    moving_plane = np.zeros(n_planes, dtype=bool)
    moving_plane[region_plane[moved_regions]] = True
    moving = np.zeros(len(vertices), dtype=bool)
    moving[faces[moved_regions[region]].ravel()] = True
    incidence_vertex, incidence_plane = pair // n_planes, pair % n_planes
    keep = constraining[incidence_plane] & (moving[incidence_vertex] | moving_plane[incidence_plane])
    incidence_vertex, incidence_plane = incidence_vertex[keep], incidence_plane[keep]
    free = moving[:, None] & ~held
    n_free = int(np.count_nonzero(free))
    coordinate_column = np.full(vertices.shape, -1, dtype=np.int64)
    coordinate_column[free] = np.arange(n_free)
    plane_column = np.full(n_planes, -1, dtype=np.int64)
    plane_column[moving_plane] = n_free + 4 * np.arange(np.count_nonzero(moving_plane))
    # planes move 100 times more cheaply than vertices (per unit of their coefficients)
    plane_weight = 10.0 * max(1.0, float(np.abs(vertices).max()))
    x, n, b = vertices.copy(), plane_normals.copy(), plane_offsets.copy()
    for _ in range(max_steps):
        residual = np.einsum("ij,ij->i", n[incidence_plane], x[incidence_vertex]) + b[incidence_plane]
        if len(residual) == 0 or np.abs(residual).max() <= rounding:
            return x, True
        jac = _incidence_jacobian(x, n, incidence_vertex, incidence_plane, coordinate_column, plane_column,
                                  plane_weight)
        # least-norm step J^T (J J^T + eps)^-1 (-r): constraints of a closed surface are dependent, and the
        # tiny regularisation keeps the system solvable without changing a consistent step
        normal_matrix = (jac @ jac.T).tocsc()
        eps = 1e-12 * float(normal_matrix.diagonal().mean())
        step = jac.T @ spsolve(normal_matrix + eps * identity(normal_matrix.shape[0], format="csc"), -residual)
        x[free] += step[:n_free]
        n[moving_plane] += plane_weight * step[n_free:].reshape(-1, 4)[:, :3]
        b[moving_plane] += plane_weight * step[n_free:].reshape(-1, 4)[:, 3]
        length = np.linalg.norm(n, axis=1)
        n, b = n / length[:, None], b / length
    return x, False


def snap_to_mirror_planes(vertices, distance):
    """The vertices with every coordinate within ``distance`` of 0 made 0, and coordinates whose magnitudes
    lie within ``distance`` of each other made equal in magnitude (each keeping its sign).

    Parts are modelled about the origin, mirror-symmetric in its coordinate planes and, cube-like parts, in
    its diagonal planes (``x = +-y``, ``y = +-z``, ``z = +-x``), and float32 rounds the points computed on
    them: ``sin(pi)`` gives -8.7e-8 of the radius on Blender's torus, and a subdivided cube's vertex on
    ``y = -z`` comes out 3e-8 off it. Lattices centred on such a part have bisectors on those planes, and a
    vertex that close to one gives a near-tie the diagram does not resolve (a T-junction; on a subdivided
    cube, whose neighbouring triangles meet at 1e-4, cells open along a sliver 2e-8 wide between the
    bisector and the vertex). On the plane, the tie is exact.
    """
    snapped = np.where(np.abs(vertices) <= distance, 0.0, vertices)
    magnitude = np.abs(snapped)
    order = np.argsort(magnitude, axis=1, kind="stable")
    ranked = np.take_along_axis(magnitude, order, axis=1)
    # runs of sorted magnitudes, each within ``distance`` of the next, share their mean
    run = np.concatenate([np.zeros((len(ranked), 1), dtype=np.int64),
                          np.cumsum(np.diff(ranked, axis=1) > distance, axis=1)], axis=1)
    total = np.zeros(ranked.shape)
    count = np.zeros(ranked.shape)
    rows = np.repeat(np.arange(len(ranked)), 3)
    np.add.at(total, (rows, run.ravel()), ranked.ravel())
    np.add.at(count, (rows, run.ravel()), 1.0)
    mean = np.take_along_axis(total / np.maximum(count, 1.0), run, axis=1)
    shared = np.take_along_axis(count, run, axis=1) > 1.0
    ranked = np.where(shared, mean, ranked)
    np.put_along_axis(magnitude, order, ranked, axis=1)
    return np.copysign(magnitude, snapped)


def snap_coplanar(vertices, faces, face_edges, distance):
    """The mesh's vertices with every nearly flat region made flat (module notes).

    Regions already flat to rounding (every vertex within 1e-12 of the mesh's size or coordinates of the
    region's plane) keep their vertices, and so do regions that turn out not to be flat (a vertex beyond
    ``distance`` from the fitted plane: a gentle curve joined step by step). Should a triangle turn over
    (a sliver thinner than ``distance``), no vertex is moved.
    """
    reference = max(float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))), float(np.abs(vertices).max()))
    rounding = 1e-12 * reference
    region = flat_regions(vertices, faces, face_edges, distance)
    plane, sign = merged_planes(*fitted_planes(vertices, faces, region), distance)
    # one plane per merged group, each region on it facing its own way
    normals, offsets = fitted_planes(vertices, faces, plane[region], sign[region])
    plane_normals, plane_offsets = normals[plane] * sign[:, None], offsets[plane] * sign
    corner_region = np.repeat(region, 3)
    deviation = np.abs(np.einsum("ij,ij->i", plane_normals[corner_region], vertices[faces.ravel()])
                       + plane_offsets[corner_region])
    worst = np.zeros(len(plane_offsets))
    np.maximum.at(worst, corner_region, deviation)
    flat = worst <= distance
    moved_regions = flat & (worst > rounding)
    exact = 1e-14 * reference
    for _ in range(4):
        if not moved_regions.any():
            return vertices
        # coordinates exactly 0 held first: a part built about the origin has its mirror planes there, where
        # the bisectors of a lattice centred on it lie too, and a vertex moved 1e-9 off such a plane makes a
        # near-tie that the diagram does not resolve (Blender's torus and UV sphere); all free if that fails
        for held in (vertices == 0.0, np.zeros(vertices.shape, dtype=bool)):
            snapped, converged = snap_to_planes(vertices, faces, region, plane, normals, offsets, moved_regions,
                                                flat, exact, held)
            if converged:
                break
        # where two flat regions meet at a small angle their planes cross far away: leave those regions
        too_far = np.linalg.norm(snapped - vertices, axis=1) > 2.0 * distance
        if not too_far.any():
            if not converged:
                return vertices  # no flat solution near the mesh: leave it as it is (the diagram warns)
            break
        moved_regions[np.unique(region[too_far[faces].any(axis=1)])] = False
    else:
        return vertices
    before = np.cross(*(vertices[faces[:, 1:]] - vertices[faces[:, :1]]).transpose(1, 0, 2))
    after = np.cross(*(snapped[faces[:, 1:]] - snapped[faces[:, :1]]).transpose(1, 0, 2))
    if np.any(np.einsum("ij,ij->i", before, after) <= 0.0):
        return vertices  # a sliver thinner than the tolerance would turn over: leave the mesh as it is
    return snapped
