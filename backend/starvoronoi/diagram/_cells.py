"""One Voronoi cell as a union of convex pieces, and the labelled faces of those pieces (Numba kernels).

The cell of site ``i`` is cut cone by cone: inside the cone ``K_if`` of metric face ``f`` the distance ``d_i`` is
linear, so the part of that cone where ``i`` beats a neighbour ``k`` inside one cone ``K_kh`` of ``k`` is a
half-space (the bisector, math.md §2). A piece that a bisector really cuts is split along ``k``'s cone separators
first, so every piece stays convex and every cut is an exact half-space clip. Pieces are finally clipped to the
convex leaves of the domain, and each face of a piece is labelled by what lies just beyond it: the same cell
(an internal face, dropped), another cell (an interface), or the outside (the domain boundary).

Plane ids (one integer per closed-form plane, see ``voronoi.PlaneIds``):
``[0, n_boundary)`` box / domain planes, then cone separators ``n_boundary + separator``, then bisectors
``n_boundary + n_separators + min(cone_a, cone_b) * n_cones + max(cone_a, cone_b)`` for global cone indices.
"""

import numpy as np
from numba import njit

from starvoronoi.diagram._status import (CELL_CAP_TOUCHED, CELL_DONE, CELL_INCONSISTENT, CELL_TOO_MANY_PIECES,
                                        CLIP_EMPTY, CLIP_INCONSISTENT)

from ._bounds import CAP_PLANE
from ._polytope import box_polytope, clip, clip_workspace, polytope_at, polytope_stack, push_polytope

@njit(cache=True)
def _cone_clip(poly, site, sep_normal, sep_id, keep_inside, tol, workspace):
    """Clip to the inside (or the outside) of one cone separator of a site."""
    n = sep_normal
    off = n[0] * site[0] + n[1] * site[1] + n[2] * site[2]
    if keep_inside:  # inside: n . (x - c) >= 0
        return clip(poly, -n, off, sep_id, tol, workspace)
    return clip(poly, n, -off, sep_id, tol, workspace)


@njit(cache=True)
def _piece_extent(pos, site, grad):
    """Bounds of a piece: the largest distance value (cone function ``grad``) and its bounding sphere
    (centre x, y, z, radius)."""
    dmax = 0.0
    cx = cy = cz = 0.0
    for v in range(pos.shape[0]):
        dmax = max(dmax, grad[0] * (pos[v, 0] - site[0]) + grad[1] * (pos[v, 1] - site[1])
                   + grad[2] * (pos[v, 2] - site[2]))
        cx += pos[v, 0]
        cy += pos[v, 1]
        cz += pos[v, 2]
    cx /= pos.shape[0]
    cy /= pos.shape[0]
    cz /= pos.shape[0]
    radius2 = 0.0
    for v in range(pos.shape[0]):
        radius2 = max(radius2, (pos[v, 0] - cx) ** 2 + (pos[v, 1] - cy) ** 2 + (pos[v, 2] - cz) ** 2)
    return dmax, cx, cy, cz, np.sqrt(radius2)


@njit(cache=True)
def _outside_cone(pos, sites, k, cone_sep_normal, h, tol):
    """Whether a piece misses cone ``h`` of site ``k``: all its vertices lie outside or on one separator.

    A piece lying entirely within the separator's band (flat, left by a clip at a grazing angle) would
    miss both cones of that separator; it is given to the side its centroid lies on, so exactly one of
    the two cones meets it and the neighbour's cut still removes it where the neighbour wins.
    """
    nv = pos.shape[0]
    for e in range(3):
        outside = True
        in_band = True
        centroid_side = 0.0
        for v in range(nv):
            side = cone_sep_normal[h, e, 0] * (pos[v, 0] - sites[k, 0]) \
                + cone_sep_normal[h, e, 1] * (pos[v, 1] - sites[k, 1]) \
                + cone_sep_normal[h, e, 2] * (pos[v, 2] - sites[k, 2])
            if side > tol:
                outside = False
                break
            in_band = in_band and side >= -tol
            centroid_side += side
        if outside and not (in_band and centroid_side >= 0.0):
            return True
    return False


@njit(cache=True)
def cut_workspace(rows):
    """Scratch rows for one neighbour's region ``R`` (at least as many as any site has cones, and 4):
    ``(normals, offsets, plane_ids, inward, outside, order, bounding)``. Reused for every piece and
    neighbour: a cell meets thousands of them, and fresh temporaries each time would cost more than the
    tests themselves."""
    return (np.empty((rows, 3)), np.empty(rows), np.empty(rows, dtype=np.int64), np.empty((rows, 3)),
            np.empty(rows, dtype=np.int64), np.empty(rows, dtype=np.int64), np.empty(rows, dtype=np.bool_))


@njit(cache=True)
def _subtract(poly, f, n, tol, resume_q, resume_h, out, n_out, workspace, cut):
    """Remove from a piece the convex region ``R = {normals[s] . x + offsets[s] >= 0 for s < n}`` (the
    first ``n`` rows of ``cut``, see :func:`cut_workspace`).

    What remains is cut into convex parts, one per face of ``R`` that lies inside the piece (faces of
    ``R`` that do not bound it inside the piece would only add cuts). The parts are pushed on the polytope
    stack ``out`` (``n_out`` entries), tagged ``(f, resume_q, resume_h)``. Returns ``(status, out, n_out)``,
    the status 0 if ``R`` misses the piece, 1 if something was removed, -1 on a numerically inconsistent
    clip. A single plane (``n == 1``) must have vertices of the piece farther than ``tol`` beyond it on
    both sides.
    """
    normals, offsets, plane_ids, inward, outside, order, bounding = cut
    # clip first by the planes that leave most of the piece outside R: emptiness shows up soonest
    pos = poly[0]
    for c in range(n):
        outside[c] = 0
        for v in range(pos.shape[0]):
            if normals[c, 0] * pos[v, 0] + normals[c, 1] * pos[v, 1] + normals[c, 2] * pos[v, 2] \
                    + offsets[c] < -tol:
                outside[c] += 1
        for d in range(3):
            inward[c, d] = -normals[c, d]
        bounding[c] = False
    # (stable insertion sort, most outside first: n is at most the number of a site's cones)
    for c in range(n):
        order[c] = c
        j = c
        while j > 0 and outside[order[j - 1]] < outside[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    if n == 1:
        # a single plane with vertices of the piece beyond it on both sides (callers add no other) bounds R
        bounding[0] = True
    else:
        region = poly
        for j in range(n):
            c = order[j]
            # tag R's planes with negative ids to recognise them among the region's faces
            st, region = clip(region, inward[c], -offsets[c], -(c + 2), tol, workspace)
            if st == CLIP_EMPTY:
                return 0, out, n_out
            if st == CLIP_INCONSISTENT:
                return -1, out, n_out
        for face_plane in region[2]:
            if face_plane <= -2:
                bounding[-face_plane - 2] = True
    last = -1
    for c in range(n):
        if bounding[c]:
            last = c
    rest = poly
    for c in range(last + 1):
        if not bounding[c]:
            continue
        st, part = clip(rest, normals[c], offsets[c], plane_ids[c], tol, workspace)
        if st == CLIP_INCONSISTENT:
            return -1, out, n_out
        if st != CLIP_EMPTY:
            out = push_polytope(out, n_out, part, f, resume_q, resume_h)
            n_out += 1
        if c == last:
            break  # what is left is R's part of the piece: removed
        st, rest = clip(rest, inward[c], -offsets[c], plane_ids[c], tol, workspace)
        if st == CLIP_INCONSISTENT:
            return -1, out, n_out
        if st == CLIP_EMPTY:
            break
    return 1, out, n_out


@njit(cache=True)
def _bisector(sites, i, f, k, h, cone_grad, normals, row):
    """``d_i^f(x) - d_k^h(x) = normal . x + offset`` (not normalised): writes the normal into
    ``normals[row]``, returns the offset and the normal's length.

    Hot loops here index arrays by integers instead of taking row views: every view of a shared array
    costs an atomic reference-count update, and with one thread per core those updates contend.
    """
    normals[row, 0] = cone_grad[f, 0] - cone_grad[h, 0]
    normals[row, 1] = cone_grad[f, 1] - cone_grad[h, 1]
    normals[row, 2] = cone_grad[f, 2] - cone_grad[h, 2]
    offset = -(cone_grad[f, 0] * sites[i, 0] + cone_grad[f, 1] * sites[i, 1] + cone_grad[f, 2] * sites[i, 2]) \
        + (cone_grad[h, 0] * sites[k, 0] + cone_grad[h, 1] * sites[k, 1] + cone_grad[h, 2] * sites[k, 2])
    return offset, np.sqrt(normals[row, 0] ** 2 + normals[row, 1] ** 2 + normals[row, 2] ** 2)


@njit(cache=True)
def _k_wins_somewhere(pos, normals, row, offset, length, k, i, tol):
    """Whether ``d_i^f > d_k^h`` (k wins, cone function ``h`` extended) at some vertex of a piece; the
    bisector is ``normals[row] . x + offset``."""
    if length <= 1e-12:
        # parallel cone functions differ by a constant; exact ties go to the lower index
        return offset > tol or (abs(offset) <= tol and k < i)
    bound = tol * length
    for v in range(pos.shape[0]):
        if normals[row, 0] * pos[v, 0] + normals[row, 1] * pos[v, 1] + normals[row, 2] * pos[v, 2] \
                + offset > bound:
            return True
    return False


@njit(cache=True)
def _i_wins_somewhere(pos, normals, row, offset, length, tol):
    """Whether ``d_i^f < d_k^h`` at some vertex of a piece (non-parallel cone functions)."""
    bound = -tol * length
    for v in range(pos.shape[0]):
        if normals[row, 0] * pos[v, 0] + normals[row, 1] * pos[v, 1] + normals[row, 2] * pos[v, 2] \
                + offset < bound:
            return True
    return False


@njit(cache=True)
def _split_by_neighbour(poly, i, f, k, h_start, q, sites, site_convex, cone_offset, cone_grad,
                        cone_sep_normal, cone_sep_id, n_boundary, bisector_base, n_cones, tol, out, n_out,
                        workspace, cut):
    """Cut a piece of cell ``i`` (cone ``f``) where neighbour ``k`` (at list position ``q``) wins.

    For a convex metric, ``k`` wins exactly on the convex set ``{d_i^f > d_k^h for every h}`` (its distance
    is the largest cone function), removed in one go; only the cones of ``k`` that meet the piece constrain it
    there (elsewhere ``d_k`` is another cone function, which is at least ``d_k^h``). Otherwise each cone ``h``
    of ``k`` (from ``h_start``) is tried: ``k`` wins on the convex part of the cone beyond the bisector; the
    parts left after removing it still have ``k``'s later cones to meet.

    Returns ``(status, out, n_out)`` as :func:`_subtract`: 0 if ``k`` wins nowhere in the piece, 1 if it
    cut (remaining parts pushed on ``out``), -1 on a numerically inconsistent clip.
    """
    pos = poly[0]
    h0 = cone_offset[k]
    m = cone_offset[k + 1] - h0
    normals, offsets, ids = cut[0], cut[1], cut[2]
    if site_convex[k]:
        n = np.int64(0)  # np.int64, not a literal: Numba would compile the kernels below once more for it
        for c in range(m):
            offset, length = _bisector(sites, i, f, k, h0 + c, cone_grad, normals, n)
            if not _k_wins_somewhere(pos, normals, n, offset, length, k, i, tol):
                return 0, out, n_out  # the piece lies where i beats this cone function, hence k
            if length <= 1e-12 or not _i_wins_somewhere(pos, normals, n, offset, length, tol):
                continue  # k beats this cone function on the whole piece: no constraint here
            if _outside_cone(pos, sites, k, cone_sep_normal, h0 + c, tol):
                continue  # d_k is another cone function all over the piece, and at least this one
            for d in range(3):
                normals[n, d] /= length
            offsets[n] = offset / length
            ids[n] = bisector_base + min(f, h0 + c) * n_cones + max(f, h0 + c)
            n += 1
        if n == 0:
            return 1, out, n_out  # k wins in the whole piece
        return _subtract(poly, f, n, tol, q + 1, np.int64(0), out, n_out, workspace, cut)
    for h in range(h0 + h_start, h0 + m):
        # the bisector goes to row 3, after R's three cone separators
        offset, length = _bisector(sites, i, f, k, h, cone_grad, normals, np.int64(3))
        if not _k_wins_somewhere(pos, normals, np.int64(3), offset, length, k, i, tol) \
                or _outside_cone(pos, sites, k, cone_sep_normal, h, tol):
            continue
        # R = cone h of k, beyond the bisector
        for e in range(3):
            for d in range(3):
                normals[e, d] = cone_sep_normal[h, e, d]
            offsets[e] = -(cone_sep_normal[h, e, 0] * sites[k, 0] + cone_sep_normal[h, e, 1] * sites[k, 1]
                           + cone_sep_normal[h, e, 2] * sites[k, 2])
            ids[e] = n_boundary + cone_sep_id[h, e]
        n = np.int64(3)
        if length > 1e-12:
            for d in range(3):
                normals[3, d] /= length
            offsets[3] = offset / length
            ids[3] = bisector_base + min(f, h) * n_cones + max(f, h)
            n = 4
        status, out, n_out = _subtract(poly, f, n, tol, q, h - h0 + 1, out, n_out, workspace, cut)
        if status != 0:
            return status, out, n_out
    return 0, out, n_out


@njit(cache=True)
def _extend_neighbours(i, sites, shell, centre_cell, grid_dims, grid_start, grid_sites, nb, nb_dist, n_nb,
                       n_done):
    """Append the sites of grid shell ``shell`` around cell ``i``'s grid cell to the neighbour list and sort
    the list's unconsumed tail (from ``n_done``) by distance from the site."""
    for dx in range(-shell, shell + 1):
        x = centre_cell[0] + dx
        if x < 0 or x >= grid_dims[0]:
            continue
        for dy in range(-shell, shell + 1):
            y = centre_cell[1] + dy
            if y < 0 or y >= grid_dims[1]:
                continue
            on_ring = abs(dx) == shell or abs(dy) == shell
            step = 1 if on_ring or shell == 0 else 2 * shell
            for dz in range(-shell, shell + 1, step):
                z = centre_cell[2] + dz
                if z < 0 or z >= grid_dims[2]:
                    continue
                c = (x * grid_dims[1] + y) * grid_dims[2] + z
                for r in range(grid_start[c], grid_start[c + 1]):
                    k = grid_sites[r]
                    if k == i:
                        continue
                    if n_nb == nb.shape[0]:
                        nb = np.concatenate((nb, np.empty(n_nb, dtype=np.int64)))
                        nb_dist = np.concatenate((nb_dist, np.empty(n_nb)))
                    nb[n_nb] = k
                    nb_dist[n_nb] = np.sqrt((sites[k, 0] - sites[i, 0]) ** 2 + (sites[k, 1] - sites[i, 1]) ** 2
                                            + (sites[k, 2] - sites[i, 2]) ** 2)
                    n_nb += 1
    order = np.argsort(nb_dist[n_done:n_nb]) + n_done
    sorted_nb = nb[order]
    sorted_dist = nb_dist[order]
    for r in range(n_nb - n_done):  # (element by element: a slice assignment compiles a shape-mismatch message)
        nb[n_done + r] = sorted_nb[r]
        nb_dist[n_done + r] = sorted_dist[r]
    return nb, nb_dist, n_nb


@njit(cache=True, nogil=True)
def cell_pieces(i, sites, site_convex, cone_offset, cone_grad, cone_sep_normal, cone_sep_id, site_rmax,
                rmax_all, grid_origin, grid_spacing, grid_dims, grid_start, grid_sites, bbox_lo, bbox_hi, bbox_ids,
                n_boundary, n_separators, n_cones, max_cones, tol, max_pieces, caps):
    """Convex pieces of cell ``i`` inside the bounding box; ``max_cones`` is the most cones any site has.

    Each cone first is cut at its cap ``d_i <= caps[f]`` (``inf``: none; see ``_bounds``), a bound the cell
    stays inside; should a finished piece still touch a cap, the status says so (the cell is then to be built
    again without caps).

    Neighbours are met nearest to the site first (the ones that shape the cell cut big pieces early), from
    a list grown shell by shell of the site grid. A piece is done once the next neighbour is too far to win
    anywhere in it: ``d_k(p) >= |p - c_k| / R_k``, and ``i``'s distance in the piece is at most ``dmax``.

    Returns ``(pieces, n_pieces, status)``: the pieces as a polytope stack (``_polytope``), each tagged
    with the cone of ``i`` it lies in, and a ``_status.CellStatus``: done, inconsistent (a clip was), too
    many pieces (more than ``max_pieces``), or cap touched.

    Pieces still to cut wait on a second stack, tagged ``(cone, neighbour position, first cone of that
    neighbour)`` to resume from.
    """
    site = sites[i]
    workspace = clip_workspace(np.int64(256))
    cut = cut_workspace(max(4, max_cones))
    pieces = polytope_stack(np.int64(64))
    n_pieces = np.int64(0)
    work = polytope_stack(np.int64(64))
    n_work = np.int64(0)
    zero = np.int64(0)  # (not a literal: Numba would compile push_polytope once more for it)
    for f in range(cone_offset[i], cone_offset[i + 1]):
        poly = box_polytope(bbox_lo, bbox_hi, bbox_ids)
        empty = False
        for e in range(3):
            status, poly = _cone_clip(poly, site, cone_sep_normal[f, e], n_boundary + cone_sep_id[f, e],
                                      True, tol, workspace)
            if status == CLIP_EMPTY:
                empty = True
                break
            if status == CLIP_INCONSISTENT:
                return pieces, n_pieces, CELL_INCONSISTENT
        cap = caps[f - cone_offset[i]]
        if not empty and cap < np.inf:
            grad = cone_grad[f].copy()
            status, poly = clip(poly, grad, -(grad[0] * site[0] + grad[1] * site[1] + grad[2] * site[2]) - cap,
                                np.int64(CAP_PLANE), tol, workspace)
            empty = status == CLIP_EMPTY
            if status == CLIP_INCONSISTENT:
                return pieces, n_pieces, CELL_INCONSISTENT
        if not empty:
            work = push_polytope(work, n_work, poly, f, zero, zero)
            n_work += 1

    bisector_base = n_boundary + n_separators
    centre_cell = np.empty(3, dtype=np.int64)
    for d in range(3):
        centre_cell[d] = min(grid_dims[d] - 1, max(0, int((site[d] - grid_origin[d]) / grid_spacing)))
    max_shell = max(grid_dims[0], max(grid_dims[1], grid_dims[2]))
    # neighbour list: entries [0, n_sorted) hold, in order, every site nearer than complete_radius
    nb = np.empty(64, dtype=np.int64)
    nb_dist = np.empty(64)
    n_nb = np.int64(0)
    shell = -1
    complete_radius = 0.0
    n_sorted = np.int64(0)
    # A piece taken from the stack stays in place, marked done (cone -1), and is read there, so it is never
    # copied: the parts it is cut into are pushed above it, and it is dropped once they are all done.
    n_live = n_work
    while n_work > 0:
        top = n_work - 1
        if work[6][top, 0] < 0:
            n_work -= 1
            continue
        if n_live + n_pieces > max_pieces:
            return pieces, n_pieces, CELL_TOO_MANY_PIECES
        poly = polytope_at(work, top)
        f, q, h_start = work[6][top, 0], work[6][top, 1], work[6][top, 2]
        work[6][top, 0] = -1
        n_live -= 1
        dmax, cx, cy, cz, radius = _piece_extent(poly[0], site, cone_grad[f])
        offset = np.sqrt((cx - site[0]) ** 2 + (cy - site[1]) ** 2 + (cz - site[2]) ** 2)
        # no site farther than this from the site can win in the piece
        horizon = offset + radius + rmax_all * dmax * (1.0 + 1e-9) + tol
        consumed = False
        while True:
            if q >= n_sorted:
                if complete_radius > horizon or shell >= max_shell:
                    break
                shell += 1
                nb, nb_dist, n_nb = _extend_neighbours(i, sites, shell, centre_cell, grid_dims, grid_start,
                                                       grid_sites, nb, nb_dist, n_nb, n_sorted)
                complete_radius = shell * grid_spacing
                n_sorted = np.searchsorted(nb_dist[:n_nb], complete_radius)
                if shell >= max_shell:
                    n_sorted = n_nb
                    complete_radius = np.inf
                continue
            if nb_dist[q] > horizon:
                break
            k = nb[q]
            reach = np.sqrt((sites[k, 0] - cx) ** 2 + (sites[k, 1] - cy) ** 2 + (sites[k, 2] - cz) ** 2) - radius
            if reach <= site_rmax[k] * dmax * (1.0 + 1e-9) + tol:
                status, work, n_parts = _split_by_neighbour(poly, i, f, k, h_start, q, sites, site_convex,
                                                            cone_offset, cone_grad, cone_sep_normal, cone_sep_id,
                                                            n_boundary, bisector_base, n_cones, tol, work, n_work,
                                                            workspace, cut)
                n_live += n_parts - n_work
                n_work = n_parts
                if status < 0:
                    return pieces, n_pieces, CELL_INCONSISTENT
                if status == 1:
                    consumed = True
                    break
            q += 1
            h_start = 0
        if not consumed:
            pieces = push_polytope(pieces, n_pieces, poly, f, zero, zero)
            n_pieces += 1
    # (the planes of all pieces' faces and vertices, end to end in the stack's arrays)
    face_plane, vertex_planes, start = pieces[2], pieces[1], pieces[5]
    for r in range(start[n_pieces, 1]):
        if face_plane[r] == CAP_PLANE:
            return pieces, n_pieces, CELL_CAP_TOUCHED
    for r in range(start[n_pieces, 0]):
        for d in range(3):
            if vertex_planes[r, d] == CAP_PLANE:
                return pieces, n_pieces, CELL_CAP_TOUCHED
    return pieces, n_pieces, CELL_DONE


@njit(cache=True, nogil=True)
def clip_to_leaves(pieces, n_pieces, leaf_start, leaf_normal, leaf_offset, leaf_id, leaf_lo, leaf_hi, tol):
    """Intersect every piece (of a polytope stack, tagged by cone) with every convex leaf of the domain it
    overlaps; returns the parts as a new stack and their count."""
    out = polytope_stack(np.int64(2 * n_pieces + 1))
    n_out = np.int64(0)
    zero = np.int64(0)
    workspace = clip_workspace(np.int64(256))
    for p in range(n_pieces):
        poly = polytope_at(pieces, p)
        pos = poly[0]
        lo = np.empty(3)
        hi = np.empty(3)
        for d in range(3):
            lo[d] = pos[:, d].min()
            hi[d] = pos[:, d].max()
        for leaf in range(leaf_start.shape[0] - 1):
            if np.any(leaf_lo[leaf] > hi + tol) or np.any(leaf_hi[leaf] < lo - tol):
                continue
            part = poly
            alive = True
            for q in range(leaf_start[leaf], leaf_start[leaf + 1]):
                st, part = clip(part, leaf_normal[q], leaf_offset[q], leaf_id[q], tol, workspace)
                if st == CLIP_EMPTY or st == CLIP_INCONSISTENT:
                    alive = False
                    break
            if alive:
                out = push_polytope(out, n_out, part, pieces[6][p, 0], zero, zero)
                n_out += 1
    return out, n_out
