"""Which piece faces are cell surface, found by matching faces (Numba kernels).

The convex pieces of all cells tile the domain. A piece face is therefore covered exactly by the faces of
the pieces across it (coplanar, facing the other way) or by domain triangles (coplanar, facing the same
way). Intersecting each face with those gives convex polygons whose far side is known exactly: the same
cell (internal, dropped), another cell (an interface) or the outside (the boundary). No sampling is
involved, so exact ties between sites, whose regions end at cone separators a face never saw, and domain
leaves that continue past a domain triangle are labelled as correctly as the generic case.

A face is a convex polygon ``pts (m, 3)`` with the planes of its vertices ``vpl (m, 3)`` and of its edges
``epl (m,)`` (edge ``k`` runs from vertex ``k`` to ``k + 1``; its plane is the neighbouring face's), lying on
plane ``face_plane``.
"""

import numpy as np
from numba import njit
from numba.typed import List

from ._polytope import _find_face_with_edge, face_normal

KIND_INTERFACE = 0
KIND_BOUNDARY = 1


@njit(cache=True, nogil=True)
def piece_faces(pieces, piece_cone, tol):
    """Every face of every piece as a face record.

    Returns ``(start, pts, vpl, epl, face_plane, face_cone, normal)``: faces ``start[k]:start[k+1]`` rows
    of ``pts``/``vpl``/``epl``; ``normal`` the outward unit normal. Faces of (numerically) no area are left out.
    """
    n_rows = 0
    n_faces = 0
    for p in range(len(pieces)):
        n_rows += pieces[p][4].shape[0]
        n_faces += pieces[p][2].shape[0]
    start = np.zeros(n_faces + 1, dtype=np.int64)
    pts = np.empty((n_rows, 3))
    vpl = np.empty((n_rows, 3), dtype=np.int64)
    epl = np.empty(n_rows, dtype=np.int64)
    face_plane = np.empty(n_faces, dtype=np.int64)
    face_cone = np.empty(n_faces, dtype=np.int64)
    normals = np.empty((n_faces, 3))
    row = 0
    nf = 0
    for p in range(len(pieces)):
        pos, vplanes, fplane, fstart, fverts = pieces[p]
        for face in range(fplane.shape[0]):
            n = face_normal(pos, fstart, fverts, face)
            length = np.sqrt(np.sum(n ** 2))
            if length <= tol * tol:
                continue
            s, e = fstart[face], fstart[face + 1]
            m = e - s
            for k in range(m):
                u = fverts[s + k]
                w = fverts[s + (k + 1) % m]
                pts[row] = pos[u]
                vpl[row] = vplanes[u]
                other = _find_face_with_edge(fstart, fverts, w, u)
                epl[row] = fplane[other] if other >= 0 else fplane[face]
                row += 1
            face_plane[nf] = fplane[face]
            face_cone[nf] = piece_cone[p]
            normals[nf] = n / length
            nf += 1
            start[nf] = row
    return (start[:nf + 1].copy(), pts[:row].copy(), vpl[:row].copy(), epl[:row].copy(),
            face_plane[:nf].copy(), face_cone[:nf].copy(), normals[:nf].copy())


@njit(cache=True)
def _clip_polygon(pts, vpl, epl, normal, offset, plane_id, face_plane, tol):
    """The part of a convex planar polygon where ``normal . x + offset <= 0`` (empty arrays if none
    strictly inside); the new edge along the cut gets ``plane_id``."""
    m = pts.shape[0]
    side = np.empty(m)
    any_out = False
    any_in = False
    for k in range(m):
        side[k] = normal[0] * pts[k, 0] + normal[1] * pts[k, 1] + normal[2] * pts[k, 2] + offset
        any_out = any_out or side[k] > tol
        any_in = any_in or side[k] < -tol
    if not any_out:
        return pts, vpl, epl
    if not any_in:
        return pts[:0], vpl[:0], epl[:0]
    out_p = np.empty((2 * m, 3))
    out_v = np.empty((2 * m, 3), dtype=np.int64)
    out_e = np.empty(2 * m, dtype=np.int64)
    n = 0
    for k in range(m):
        a = side[k]
        b = side[(k + 1) % m]
        if a <= tol:
            out_p[n] = pts[k]
            out_v[n] = vpl[k]
            # the edge leaving a kept vertex runs along edge k, unless the vertex is on the cut and edge k
            # leaves the kept side: then it runs along the cut
            out_e[n] = plane_id if (a >= -tol and b > tol) else epl[k]
            n += 1
        if (a < -tol and b > tol) or (a > tol and b < -tol):
            t = a / (a - b)
            out_p[n] = pts[k] + t * (pts[(k + 1) % m] - pts[k])
            out_v[n, 0] = face_plane
            out_v[n, 1] = epl[k]
            out_v[n, 2] = plane_id
            out_e[n] = epl[k] if a > tol else plane_id
            n += 1
    if n < 3:
        return pts[:0], vpl[:0], epl[:0]
    return out_p[:n].copy(), out_v[:n].copy(), out_e[:n].copy()


@njit(cache=True)
def _intersect(a_pts, a_vpl, a_epl, a_plane, b_pts, b_epl, b_normal, tol):
    """``A ∩ B`` for coplanar convex polygons; ``b_normal`` is B's own normal (B is counter-clockwise
    around it). Vertices and edges keep their planes."""
    pts, vpl, epl = a_pts, a_vpl, a_epl
    m = b_pts.shape[0]
    for k in range(m):
        q = b_pts[k]
        edge = b_pts[(k + 1) % m] - q
        # inside B is to the left of its edges seen from b_normal: (b_normal x edge) . (x - q) >= 0
        inward = np.cross(b_normal, edge)
        length = np.sqrt(np.sum(inward ** 2))
        if length == 0.0:
            continue
        inward /= length
        pts, vpl, epl = _clip_polygon(pts, vpl, epl, -inward, np.sum(inward * q), b_epl[k], a_plane, tol)
        if pts.shape[0] == 0:
            break
    return pts, vpl, epl


@njit(cache=True)
def _bbox_overlap(lo, hi, a, b, tol):
    for d in range(3):
        if lo[a, d] > hi[b, d] + tol or lo[b, d] > hi[a, d] + tol:
            return False
    return True


@njit(cache=True)
def match_faces(start, pts, vpl, epl, face_plane, face_cone, face_cell, normal, face_cluster, face_sign,
                tol):
    """Interface and boundary polygons from faces grouped by geometric plane.

    Faces are piece faces (``face_cell >= 0``) and domain triangles (``face_cell == -1``); ``face_cluster``
    names the geometric plane a face lies on and ``face_sign`` (+1/-1) its orientation relative to that
    plane. A piece face and an oppositely oriented face of another cell's piece overlap in an interface
    polygon (emitted once, oriented from the lower cell); a piece face and a same-oriented domain triangle
    overlap in a boundary polygon.

    Returns ``(poly_start, poly_pts, poly_vpl, labels)`` with ``labels`` rows
    ``(kind, cell, other_cell, cone, other_cone, plane_id)``.
    """
    nf = face_plane.shape[0]
    lo = np.empty((nf, 3))
    hi = np.empty((nf, 3))
    for f in range(nf):
        for d in range(3):
            lo[f, d] = pts[start[f]:start[f + 1], d].min()
            hi[f, d] = pts[start[f]:start[f + 1], d].max()
    order = np.argsort(face_cluster)
    out_start = List()
    out_start.append(0)
    out_pts = List()
    out_vpl = List()
    out_labels = List()
    n_rows = 0
    c0 = 0
    while c0 < nf:
        c1 = c0
        while c1 < nf and face_cluster[order[c1]] == face_cluster[order[c0]]:
            c1 += 1
        # sweep over the cluster's faces sorted by their low x to find bounding-box overlaps
        members = order[c0:c1]
        sweep = members[np.argsort(lo[members, 0])]
        for ia in range(sweep.shape[0]):
            a = sweep[ia]
            for ib in range(ia + 1, sweep.shape[0]):
                b = sweep[ib]
                if lo[b, 0] > hi[a, 0] + tol:
                    break
                if not _bbox_overlap(lo, hi, a, b, tol):
                    continue
                ca, cb = face_cell[a], face_cell[b]
                if ca < 0 and cb < 0:
                    continue
                if ca >= 0 and cb >= 0:
                    if ca == cb or face_sign[a] == face_sign[b]:
                        continue
                    kind = KIND_INTERFACE
                    lower, upper = (a, b) if ca < cb else (b, a)
                else:
                    if face_sign[a] != face_sign[b]:
                        continue
                    kind = KIND_BOUNDARY
                    lower, upper = (a, b) if ca >= 0 else (b, a)
                s_l, e_l = start[lower], start[lower + 1]
                s_u, e_u = start[upper], start[upper + 1]
                ipts, ivpl, iepl = _intersect(pts[s_l:e_l], vpl[s_l:e_l], epl[s_l:e_l], face_plane[lower],
                                              pts[s_u:e_u], epl[s_u:e_u], normal[upper], tol)
                if ipts.shape[0] < 3:
                    continue
                for k in range(ipts.shape[0]):
                    out_pts.append(ipts[k])
                    out_vpl.append(ivpl[k])
                n_rows += ipts.shape[0]
                out_start.append(n_rows)
                other = face_cell[upper] if kind == KIND_INTERFACE else face_cell[lower]
                other_cone = face_cone[upper] if kind == KIND_INTERFACE else face_cone[lower]
                out_labels.append((kind, face_cell[lower], other, face_cone[lower], other_cone,
                                   face_plane[lower]))
        c0 = c1
    n_poly = len(out_labels)
    poly_pts = np.empty((n_rows, 3))
    poly_vpl = np.empty((n_rows, 3), dtype=np.int64)
    for k in range(n_rows):
        poly_pts[k] = out_pts[k]
        poly_vpl[k] = out_vpl[k]
    poly_start = np.empty(n_poly + 1, dtype=np.int64)
    for k in range(n_poly + 1):
        poly_start[k] = out_start[k]
    labels = np.empty((n_poly, 6), dtype=np.int64)
    for k in range(n_poly):
        for c in range(6):
            labels[k, c] = out_labels[k][c]
    return poly_start, poly_pts, poly_vpl, labels
