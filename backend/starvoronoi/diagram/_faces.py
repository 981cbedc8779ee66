"""Which piece faces are cell surface, found by matching faces (Numba kernels).

The convex pieces of all cells tile the domain. A piece face is therefore covered exactly by the faces of
the pieces across it (coplanar, facing the other way) or by domain triangles (coplanar, facing the same
way). Intersecting each face with those gives convex polygons whose far side is known exactly: the same
cell (internal, dropped), another cell (an interface) or the outside (the boundary). No sampling is
involved, so exact ties between sites, whose regions end at cone separators a face never saw, and domain
leaves that continue past a domain triangle are labelled as correctly as the generic case. Most faces are
cuts between a cell's own pieces; those that the cell covers from the other side are recognised per cell
(``covered_faces``) and never reach the global matching.

A face is a convex polygon ``pts (m, 3)`` with the planes of its vertices ``vpl (m, 3)`` and of its edges
``epl (m,)`` (edge ``k`` runs from vertex ``k`` to ``k + 1``; its plane is the neighbouring face's), lying on
plane ``face_plane``.
"""

import numpy as np
from numba import njit

from ._planes import plane_of
from ._polytope import face_normal, polytope_at

KIND_INTERFACE = 0
KIND_BOUNDARY = 1


@njit(cache=True)
def _face_records(n_rows, n_faces):
    """Empty face records ``(start, pts, vpl, epl, face_plane, face_cone, normal)`` (``start[0] = 0``)."""
    return (np.zeros(n_faces + 1, dtype=np.int64), np.empty((n_rows, 3)), np.empty((n_rows, 3), dtype=np.int64),
            np.empty(n_rows, dtype=np.int64), np.empty(n_faces, dtype=np.int64), np.empty(n_faces, dtype=np.int64),
            np.empty((n_faces, 3)))


@njit(cache=True, nogil=True)
def piece_faces(pieces, n_pieces, tol):
    """Every face of every piece (a polytope stack, see ``_polytope``, tagged by cone) as a face record.

    Returns ``(start, pts, vpl, epl, face_plane, face_cone, normal)``: faces ``start[k]:start[k+1]`` rows
    of ``pts``/``vpl``/``epl``; ``normal`` the outward unit normal. Faces of (numerically) no area are left out.
    """
    n_faces, n_rows = pieces[5][n_pieces, 1], pieces[5][n_pieces, 2]
    start, pts, vpl, epl, face_plane, face_cone, normals = _face_records(n_rows, n_faces)
    row = 0
    nf = 0
    # the face left of each directed edge u -> w of a piece, as a dense table over its vertex pairs
    edge_face = np.empty(0, dtype=np.int64)
    for p in range(n_pieces):
        pos, vplanes, fplane, fstart, fverts = polytope_at(pieces, p)
        nv = pos.shape[0]
        if nv * nv > edge_face.shape[0]:
            edge_face = np.empty(2 * nv * nv, dtype=np.int64)
        for k in range(nv * nv):
            edge_face[k] = -1
        for face in range(fplane.shape[0]):
            s, e = fstart[face], fstart[face + 1]
            for k in range(s, e):
                edge_face[fverts[k] * nv + fverts[k + 1 if k + 1 < e else s]] = face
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
                for d in range(3):
                    pts[row, d] = pos[u, d]
                    vpl[row, d] = vplanes[u, d]
                # the reverse edge belongs to the neighbouring face (a closed polytope has one)
                other = edge_face[w * nv + u]
                epl[row] = fplane[other] if other >= 0 else fplane[face]
                row += 1
            face_plane[nf] = fplane[face]
            face_cone[nf] = pieces[6][p, 0]
            normals[nf] = n / length
            nf += 1
            start[nf] = row
    return (start[:nf + 1].copy(), pts[:row].copy(), vpl[:row].copy(), epl[:row].copy(),
            face_plane[:nf].copy(), face_cone[:nf].copy(), normals[:nf].copy())


# Coverage is decided on at most this many convex fragments of a face, of at most this many vertices
# each; a face needing more is kept (matching it is always correct, only slower).
_MAX_FRAGMENTS = 64
_MAX_FRAGMENT_VERTICES = 64


@njit(cache=True, inline="always")
def _cut_fragment(store, src, m, ax, ay, bx, by, orient, tol, keep_left, dst):
    """The part of a 2D convex polygon (first ``m`` vertices of row ``src`` of ``store``) on the left of the
    line ``a -> b`` (``keep_left``) or on its right, the sides swapped if ``orient < 0``, written into row
    ``dst``. Points within ``tol`` of the line count as on it. Returns the vertex count (0 if nothing lies
    beyond ``tol`` on the kept side)."""
    length = np.sqrt((bx - ax) ** 2 + (by - ay) ** 2)
    sign = orient / length if keep_left else -orient / length
    n = 0
    beyond = False
    for k in range(m):
        nxt = k + 1 if k + 1 < m else 0
        sp = sign * ((bx - ax) * (store[src, k, 1] - ay) - (by - ay) * (store[src, k, 0] - ax))
        sq = sign * ((bx - ax) * (store[src, nxt, 1] - ay) - (by - ay) * (store[src, nxt, 0] - ax))
        beyond = beyond or sp > tol
        if sp >= -tol:
            store[dst, n, 0], store[dst, n, 1] = store[src, k, 0], store[src, k, 1]
            n += 1
        if (sp > tol and sq < -tol) or (sp < -tol and sq > tol):
            t = sp / (sp - sq)
            store[dst, n, 0] = store[src, k, 0] + t * (store[src, nxt, 0] - store[src, k, 0])
            store[dst, n, 1] = store[src, k, 1] + t * (store[src, nxt, 1] - store[src, k, 1])
            n += 1
    return n if beyond and n >= 3 else 0


@njit(cache=True, inline="always")
def _reversed_twin(pts, sa, sb, m, tol):
    """Whether the polygons of ``m`` rows at ``sa`` and ``sb`` have the same vertices in reverse order."""
    for shift in range(m):
        if abs(pts[sb + shift, 0] - pts[sa, 0]) <= tol and abs(pts[sb + shift, 1] - pts[sa, 1]) <= tol \
                and abs(pts[sb + shift, 2] - pts[sa, 2]) <= tol:
            for k in range(1, m):
                r = sb + (shift - k) % m
                for d in range(3):
                    if abs(pts[r, d] - pts[sa + k, d]) > tol:
                        return False
            return True
    return False


@njit(cache=True, inline="always")
def _copy_polygon(store, src, dst, m):
    """Copy the first ``m`` vertices of row ``src`` of ``store`` into row ``dst``."""
    for k in range(m):
        store[dst, k, 0], store[dst, k, 1] = store[src, k, 0], store[src, k, 1]


@njit(cache=True, inline="always")
def _project_face(pts, s, m, u, v, store, row):
    """The face of the ``m`` points from row ``s`` of ``pts``, coordinates ``u`` and ``v``, into row ``row``."""
    for k in range(m):
        store[row, k, 0], store[row, k, 1] = pts[s + k, u], pts[s + k, v]


@njit(cache=True, inline="always")
def _orientation_2d(store, p, m):
    """1.0 if the 2D polygon of the first ``m`` vertices of row ``p`` of ``store`` runs counter-clockwise,
    else -1.0."""
    twice_area = 0.0
    for k in range(m):
        nxt = k + 1 if k + 1 < m else 0
        twice_area += store[p, k, 0] * store[p, nxt, 1] - store[p, nxt, 0] * store[p, k, 1]
    return 1.0 if twice_area > 0.0 else -1.0


@njit(cache=True, inline="always")
def _outside_some_edge(store, p, m, q, mq, orient, tol):
    """Whether no point of polygon ``q`` lies more than ``tol`` inside some edge line of polygon ``p`` (rows
    of ``store``; ``orient > 0``: ``p`` counter-clockwise, inside on the left)."""
    for e in range(m):
        nxt = e + 1 if e + 1 < m else 0
        ex, ey = store[p, nxt, 0] - store[p, e, 0], store[p, nxt, 1] - store[p, e, 1]
        length = np.sqrt(ex * ex + ey * ey)
        if length == 0.0:
            continue
        inside = False
        for k in range(mq):
            if orient * (ex * (store[q, k, 1] - store[p, e, 1]) - ey * (store[q, k, 0] - store[p, e, 0])) \
                    > tol * length:
                inside = True
                break
        if not inside:
            return True
    return False


@njit(cache=True, inline="always")
def _separated(store, frag, m, other, mb, orient, tol):
    """Whether two convex polygons (rows of ``store``) overlap by no more than ``tol`` (separating-axis test
    on the edges of both; ``other`` counter-clockwise if ``orient > 0``, ``frag`` of either orientation)."""
    return _outside_some_edge(store, other, mb, frag, m, orient, tol) or \
        _outside_some_edge(store, frag, m, other, mb, _orientation_2d(store, frag, m), tol)


@njit(cache=True, inline="always")
def _subtract_polygon(store, counts, src, n_frags, other, mb, orient, tol, dst, scratch):
    """Remove the convex polygon in row ``other`` of ``store`` (``mb`` vertices, counter-clockwise if
    ``orient > 0``) from each of the convex fragments in rows ``src .. src + n_frags - 1``; what is left, cut
    into convex fragments, goes to the rows from ``dst`` (at most ``_MAX_FRAGMENTS``; vertex counts in
    ``counts``). Rows ``scratch`` and ``scratch + 1`` are work space. Returns the number of fragments left,
    or -1 if they would exceed the buffers. (Rows, not array views: views cost reference counting.)"""
    n_out = 0
    for r in range(src, src + n_frags):
        m = counts[r]
        if n_out == _MAX_FRAGMENTS:
            return -1
        if _separated(store, r, m, other, mb, orient, tol):
            # cutting along the other polygon's edges would only split this fragment
            _copy_polygon(store, r, dst + n_out, m)
            counts[dst + n_out] = m
            n_out += 1
            continue
        _copy_polygon(store, r, scratch, m)
        slot = scratch
        for e in range(mb):
            nxt = e + 1 if e + 1 < mb else 0
            ax, ay, bx, by = store[other, e, 0], store[other, e, 1], store[other, nxt, 0], store[other, nxt, 1]
            if ax == bx and ay == by:
                continue  # an edge of no length (in the projection) has no line to cut along
            if n_out == _MAX_FRAGMENTS or m + 1 > _MAX_FRAGMENT_VERTICES + 1:
                return -1
            outside = _cut_fragment(store, slot, m, ax, ay, bx, by, orient, tol, False, dst + n_out)
            if outside > 0:
                counts[dst + n_out] = outside
                n_out += 1
            m = _cut_fragment(store, slot, m, ax, ay, bx, by, orient, tol, True, 2 * scratch + 1 - slot)
            slot = 2 * scratch + 1 - slot
            if m == 0:
                break  # the rest lies outside this edge: it was kept whole as the outside part
        # what is still left lies inside every edge: inside the other polygon, removed
    return n_out


@njit(cache=True, nogil=True)
def covered_faces(start, pts, face_plane, normal, tol):
    """Faces of one cell that its other faces cover from the other side (same plane id, facing the other
    way), as a boolean mask.

    Such a face has the cell on both sides, so no face of another cell or of the domain overlaps it and
    matching it could only give internal polygons: it can be left out of the global matching. Most piece
    faces are of this kind (the cuts between a cell's own pieces), so this shrinks the global data
    severalfold. The covering faces are subtracted from the face, in the plane of its dominant axis, as
    the clipping does in 3D: a remainder within ``tol`` of a cut line (a sliver no clip resolves) is
    empty, a remainder of any other size keeps the face.
    """
    nf = face_plane.shape[0]
    covered = np.zeros(nf, dtype=np.bool_)
    if nf < 2:
        return covered
    max_m = 0
    lo = np.empty((nf, 3))
    hi = np.empty((nf, 3))
    for f in range(nf):
        max_m = max(max_m, start[f + 1] - start[f])
        _face_bounds(start, pts, f, lo, hi)
    if max_m > _MAX_FRAGMENT_VERTICES:
        return covered
    # one store of 2D polygons: two alternating banks of fragments, two scratch rows, the covering polygon
    scratch, other = 2 * _MAX_FRAGMENTS, 2 * _MAX_FRAGMENTS + 2
    store = np.empty((other + 1, _MAX_FRAGMENT_VERTICES + 1, 2))
    counts = np.empty(other + 1, dtype=np.int64)
    order = np.argsort(face_plane)
    r0 = 0
    while r0 < nf:
        r1 = r0 + 1
        while r1 < nf and face_plane[order[r1]] == face_plane[order[r0]]:
            r1 += 1
        for ia in range(r0, r1):
            a = order[ia]
            axis = 0
            for d in range(1, 3):
                if abs(normal[a, d]) > abs(normal[a, axis]):
                    axis = d
            u, v = (axis + 1) % 3, (axis + 2) % 3
            # distances to lines shrink by at most |normal[axis]| in the projection: so does the band
            band = tol * abs(normal[a, axis])
            sa, ma = start[a], start[a + 1] - start[a]
            _project_face(pts, sa, ma, u, v, store, 0)
            counts[0] = ma
            n_frags, bank = 1, 0
            for ib in range(r0, r1):
                b = order[ib]
                if normal[a, 0] * normal[b, 0] + normal[a, 1] * normal[b, 1] + normal[a, 2] * normal[b, 2] >= 0.0:
                    continue
                if not _bbox_overlap(lo, hi, a, b, tol):
                    continue
                sb, mb = start[b], start[b + 1] - start[b]
                if n_frags == 1 and counts[bank] == ma and mb == ma and _reversed_twin(pts, sa, sb, ma, tol):
                    n_frags = 0  # the two sides of one cut, not split further since: the common case
                    break
                _project_face(pts, sb, mb, u, v, store, other)
                n_frags = _subtract_polygon(store, counts, bank, n_frags, other, mb,
                                            _orientation_2d(store, other, mb), band, _MAX_FRAGMENTS - bank,
                                            scratch)
                bank = _MAX_FRAGMENTS - bank
                if n_frags <= 0:
                    break
            covered[a] = n_frags == 0
        r0 = r1
    return covered


@njit(cache=True, nogil=True)
def select_faces(start, pts, vpl, epl, face_plane, face_cone, normal, keep):
    """The face records (as :func:`piece_faces` returns them) of the faces where ``keep`` is true."""
    n_rows = np.int64(0)  # not a literal 0: Numba would compile _face_records once more for it
    for f in range(face_plane.shape[0]):
        if keep[f]:
            n_rows += start[f + 1] - start[f]
    out_start, out_pts, out_vpl, out_epl, out_plane, out_cone, out_normal = _face_records(n_rows, int(keep.sum()))
    row = 0
    nf = 0
    for f in range(face_plane.shape[0]):
        if not keep[f]:
            continue
        for r in range(start[f], start[f + 1]):
            for d in range(3):
                out_pts[row, d] = pts[r, d]
                out_vpl[row, d] = vpl[r, d]
            out_epl[row] = epl[r]
            row += 1
        out_plane[nf] = face_plane[f]
        out_cone[nf] = face_cone[f]
        for d in range(3):
            out_normal[nf, d] = normal[f, d]
        nf += 1
        out_start[nf] = row
    return out_start, out_pts, out_vpl, out_epl, out_plane, out_cone, out_normal


@njit(cache=True)
def _clip_polygon(buf_p, buf_v, buf_e, src, m, nx, ny, nz, offset, plane_id, face_plane, tol):
    """Cut the convex planar polygon in the first ``m`` rows of slot ``src`` of the buffers to its part
    where ``n . x + offset <= 0``, written into the other slot; the new edge along the cut gets ``plane_id``.

    Returns the vertex count written, 0 if nothing lies strictly inside, or -1 if the polygon is unchanged
    (then nothing is written). The buffers hold at least ``m + 1`` rows (a convex cut adds one vertex).
    """
    any_out = False
    any_in = False
    for k in range(m):
        side = nx * buf_p[src, k, 0] + ny * buf_p[src, k, 1] + nz * buf_p[src, k, 2] + offset
        any_out = any_out or side > tol
        any_in = any_in or side < -tol
    if not any_out:
        return -1
    if not any_in:
        return 0
    dst = 1 - src
    n = 0
    for k in range(m):
        nxt = k + 1 if k + 1 < m else 0
        a = nx * buf_p[src, k, 0] + ny * buf_p[src, k, 1] + nz * buf_p[src, k, 2] + offset
        b = nx * buf_p[src, nxt, 0] + ny * buf_p[src, nxt, 1] + nz * buf_p[src, nxt, 2] + offset
        if a <= tol:
            for d in range(3):
                buf_p[dst, n, d] = buf_p[src, k, d]
                buf_v[dst, n, d] = buf_v[src, k, d]
            # the edge leaving a kept vertex runs along edge k, unless the vertex is on the cut and edge k
            # leaves the kept side: then it runs along the cut
            buf_e[dst, n] = plane_id if (a >= -tol and b > tol) else buf_e[src, k]
            n += 1
        if (a < -tol and b > tol) or (a > tol and b < -tol):
            t = a / (a - b)
            for d in range(3):
                buf_p[dst, n, d] = buf_p[src, k, d] + t * (buf_p[src, nxt, d] - buf_p[src, k, d])
            buf_v[dst, n, 0] = face_plane
            buf_v[dst, n, 1] = buf_e[src, k]
            buf_v[dst, n, 2] = plane_id
            buf_e[dst, n] = buf_e[src, k] if a > tol else plane_id
            n += 1
    return n if n >= 3 else 0


@njit(cache=True, inline="always")
def _unit_plane(p, tables):
    nx, ny, nz, b = plane_of(p, tables)
    length = np.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / length, ny / length, nz / length, b / length


@njit(cache=True)
def _intersect(pts, vpl, epl, a, b, start, face_plane, normal, tol, buf_p, buf_v, buf_e, tables):
    """``A ∩ B`` for the coplanar convex faces ``a`` and ``b``; ``normal[b]`` is B's own normal (B is
    counter-clockwise around it). Vertices and edges keep their planes.

    Each edge of B cuts along its line in the face plane: the line through its end points, or where the
    closed-form plane across the edge meets A's plane, whichever is better conditioned. Through two nearly
    coincident end points the line's direction is badly determined (it would pass far from the plane the
    new vertices are labelled with); a plane across at a grazing angle to the face (nearly coplanar domain
    triangles) places the line badly instead.

    Works in the two ping-pong slots of ``buf_*`` (first axis 2, rows at least ``len(A) + len(B)``), A
    copied into slot 0 first. Returns ``(count, slot)``: the result is the first ``count`` rows of slot
    ``slot``. ``count < 3`` means empty.
    """
    sa, sb = start[a], start[b]
    m = start[a + 1] - sa
    mb = start[b + 1] - sb
    for k in range(m):
        for d in range(3):
            buf_p[0, k, d] = pts[sa + k, d]
            buf_v[0, k, d] = vpl[sa + k, d]
        buf_e[0, k] = epl[sa + k]
    slot = np.int64(0)  # not a literal 0: Numba would compile _clip_polygon once more for it
    a_plane = face_plane[a]
    fx, fy, fz, fb = _unit_plane(a_plane, tables)
    extent2 = 0.0
    for j in range(1, mb):
        extent2 = max(extent2, (pts[sb + j, 0] - pts[sb, 0]) ** 2 + (pts[sb + j, 1] - pts[sb, 1]) ** 2
                      + (pts[sb + j, 2] - pts[sb, 2]) ** 2)
    for k in range(mb):
        q = sb + k
        nxt = sb + (k + 1 if k + 1 < mb else 0)
        ex = pts[nxt, 0] - pts[q, 0]
        ey = pts[nxt, 1] - pts[q, 1]
        ez = pts[nxt, 2] - pts[q, 2]
        edge = np.sqrt(ex * ex + ey * ey + ez * ez)
        px, py, pz, pb = _unit_plane(epl[q], tables)
        # the plane across, projected into the face plane: (p - (p.f) f) . x + pb - (p.f) fb = 0 on the line
        c = px * fx + py * fy + pz * fz
        mx, my, mz = px - c * fx, py - c * fy, pz - c * fz
        length = np.sqrt(mx * mx + my * my + mz * mz)
        # rounding moves the plane line by about eps / length, the end points' line by eps * extent / edge
        if length * np.sqrt(extent2) > edge:
            nx, ny, nz = mx / length, my / length, mz / length
            offset = (pb - c * fb) / length
            # B lies on the non-positive side: orient by its vertex farthest from the line
            far = 0.0
            for j in range(sb, sb + mb):
                side = nx * pts[j, 0] + ny * pts[j, 1] + nz * pts[j, 2] + offset
                if abs(side) > abs(far):
                    far = side
            if far > 0.0:
                nx, ny, nz, offset = -nx, -ny, -nz, -offset
        else:
            # inside B is to the left of its edges seen from its normal: (normal x edge) . (x - q) >= 0
            ix = normal[b, 1] * ez - normal[b, 2] * ey
            iy = normal[b, 2] * ex - normal[b, 0] * ez
            iz = normal[b, 0] * ey - normal[b, 1] * ex
            length = np.sqrt(ix * ix + iy * iy + iz * iz)
            if length == 0.0:
                continue
            nx, ny, nz = -ix / length, -iy / length, -iz / length
            offset = (ix * pts[q, 0] + iy * pts[q, 1] + iz * pts[q, 2]) / length
        n = _clip_polygon(buf_p, buf_v, buf_e, slot, m, nx, ny, nz, offset, epl[q], a_plane, tol)
        if n == 0:
            return 0, slot
        if n > 0:
            m = n
            slot = 1 - slot
    return m, slot


@njit(cache=True, inline="always")
def _face_bounds(start, pts, f, lo, hi):
    """Write face ``f``'s bounding box into ``lo[f]``, ``hi[f]``."""
    for d in range(3):
        lo[f, d] = pts[start[f], d]
        hi[f, d] = pts[start[f], d]
        for k in range(start[f] + 1, start[f + 1]):
            lo[f, d] = min(lo[f, d], pts[k, d])
            hi[f, d] = max(hi[f, d], pts[k, d])


@njit(cache=True)
def _bbox_overlap(lo, hi, a, b, tol):
    for d in range(3):
        if lo[a, d] > hi[b, d] + tol or lo[b, d] > hi[a, d] + tol:
            return False
    return True


@njit(cache=True, nogil=True)
def match_faces(start, pts, vpl, epl, face_plane, face_cone, face_cell, normal, face_cluster, face_sign,
                order, first, last, tol, tables):
    """Interface and boundary polygons from faces grouped by geometric plane (``tables``: the plane
    tables, see ``_planes``).

    Faces are piece faces (``face_cell >= 0``) and domain triangles (``face_cell == -1``); ``face_cluster``
    names the geometric plane a face lies on and ``face_sign`` (+1/-1) its orientation relative to that
    plane. A piece face and an oppositely oriented face of another cell's piece overlap in an interface
    polygon (emitted once, oriented from the lower cell); a piece face and a same-oriented domain triangle
    overlap in a boundary polygon.

    Only the faces ``order[first:last]`` are matched: ``order`` sorts the faces by cluster and the range
    must hold whole clusters (so that independent ranges can be matched in parallel).

    Returns ``(poly_start, poly_pts, poly_vpl, labels)`` with ``labels`` rows
    ``(kind, cell, other_cell, cone, other_cone, plane_id)``.
    """
    nf = face_plane.shape[0]
    lo = np.empty((nf, 3))
    hi = np.empty((nf, 3))
    max_m = 0
    range_rows = 0
    for r in range(first, last):
        f = order[r]
        max_m = max(max_m, start[f + 1] - start[f])
        range_rows += start[f + 1] - start[f]
        _face_bounds(start, pts, f, lo, hi)
    buf_p = np.empty((2, 2 * max_m + 2, 3))
    buf_v = np.empty((2, 2 * max_m + 2, 3), dtype=np.int64)
    buf_e = np.empty((2, 2 * max_m + 2), dtype=np.int64)
    # outputs grow by doubling
    poly_pts = np.empty((max(16, range_rows // 2), 3))  # this range's share; grows if needed
    poly_vpl = np.empty((poly_pts.shape[0], 3), dtype=np.int64)
    poly_start = np.zeros(max(16, (last - first) // 2), dtype=np.int64)
    labels = np.empty((poly_start.shape[0], 6), dtype=np.int64)
    n_rows = 0
    n_poly = 0
    c0 = first
    while c0 < last:
        c1 = c0
        while c1 < last and face_cluster[order[c1]] == face_cluster[order[c0]]:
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
                count, slot = _intersect(pts, vpl, epl, lower, upper, start, face_plane, normal, tol,
                                         buf_p, buf_v, buf_e, tables)
                if count < 3:
                    continue
                if n_rows + count > poly_pts.shape[0]:
                    poly_pts = np.concatenate((poly_pts, np.empty_like(poly_pts)))
                    poly_vpl = np.concatenate((poly_vpl, np.empty_like(poly_vpl)))
                if n_poly + 2 > poly_start.shape[0]:
                    poly_start = np.concatenate((poly_start, np.empty_like(poly_start)))
                    labels = np.concatenate((labels, np.empty_like(labels)))
                for k in range(count):
                    for d in range(3):
                        poly_pts[n_rows + k, d] = buf_p[slot, k, d]
                        poly_vpl[n_rows + k, d] = buf_v[slot, k, d]
                n_rows += count
                other = face_cell[upper] if kind == KIND_INTERFACE else face_cell[lower]
                other_cone = face_cone[upper] if kind == KIND_INTERFACE else face_cone[lower]
                labels[n_poly, 0] = kind
                labels[n_poly, 1] = face_cell[lower]
                labels[n_poly, 2] = other
                labels[n_poly, 3] = face_cone[lower]
                labels[n_poly, 4] = other_cone
                labels[n_poly, 5] = face_plane[lower]
                n_poly += 1
                poly_start[n_poly] = n_rows
        c0 = c1
    poly_pts = poly_pts[:n_rows].copy()
    poly_vpl = poly_vpl[:n_rows].copy()
    poly_start = poly_start[:n_poly + 1].copy()
    labels = labels[:n_poly].copy()
    return poly_start, poly_pts, poly_vpl, labels
