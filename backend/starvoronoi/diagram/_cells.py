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
from numba.typed import List

from ._polytope import box_polytope, clip

@njit(cache=True)
def _cone_clip(poly, site, sep_normal, sep_id, keep_inside, tol):
    """Clip to the inside (or the outside) of one cone separator of a site."""
    n = sep_normal
    off = n[0] * site[0] + n[1] * site[1] + n[2] * site[2]
    if keep_inside:  # inside: n . (x - c) >= 0
        return clip(poly, -n, off, sep_id, tol)
    return clip(poly, n, -off, sep_id, tol)


@njit(cache=True)
def _piece_extent(pos, site, grad):
    """Largest distance value (cone function ``grad``) and largest Euclidean radius of a piece's vertices."""
    dmax = 0.0
    rmax = 0.0
    for v in range(pos.shape[0]):
        r0 = pos[v, 0] - site[0]
        r1 = pos[v, 1] - site[1]
        r2 = pos[v, 2] - site[2]
        dmax = max(dmax, grad[0] * r0 + grad[1] * r1 + grad[2] * r2)
        rmax = max(rmax, np.sqrt(r0 * r0 + r1 * r1 + r2 * r2))
    return dmax, rmax


@njit(cache=True)
def _bisector_plane(site_i, grad_i, site_k, grad_k):
    """Half-space ``d_i^f(x) - d_k^h(x) <= 0`` as (unit normal, offset, norm before normalising)."""
    normal = grad_i - grad_k
    offset = -(grad_i[0] * site_i[0] + grad_i[1] * site_i[1] + grad_i[2] * site_i[2]) \
        + (grad_k[0] * site_k[0] + grad_k[1] * site_k[1] + grad_k[2] * site_k[2])
    length = np.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
    return normal, offset, length


@njit(cache=True)
def cell_pieces(i, sites, cone_offset, cone_grad, cone_sep_normal, cone_sep_id, site_rmax, rmax_all,
                neighbours, next_distance, bbox_lo, bbox_hi, bbox_ids, n_boundary, n_separators, n_cones,
                tol, max_pieces):
    """Convex pieces of cell ``i`` inside the bounding box.

    Returns ``(pieces, cones, status)``: the pieces, the cone of ``i`` each lies in, and status 0 = done,
    1 = the neighbour list was too short to be sure, 2 = a clip was numerically inconsistent,
    3 = more than ``max_pieces`` pieces.
    """
    site = sites[i]
    pieces = List()
    piece_cone = List()
    work = List()
    work_cone = List()
    work_next = List()
    work_cone_start = List()
    for f in range(cone_offset[i], cone_offset[i + 1]):
        poly = box_polytope(bbox_lo, bbox_hi, bbox_ids)
        empty = False
        for e in range(3):
            status, poly = _cone_clip(poly, site, cone_sep_normal[f, e], n_boundary + cone_sep_id[f, e],
                                      True, tol)
            if status == 2:
                empty = True
                break
            if status < 0:
                return pieces, piece_cone, 2
        if not empty:
            work.append(poly)
            work_cone.append(f)
            work_next.append(0)
            work_cone_start.append(0)

    n_bisector_base = n_boundary + n_separators
    n_neighbours = neighbours.shape[0]
    while len(work) > 0:
        if len(work) + len(pieces) > max_pieces:
            return pieces, piece_cone, 3
        poly = work.pop()
        f = work_cone.pop()
        kpos = work_next.pop()
        h_start = work_cone_start.pop()
        grad_i = cone_grad[f]
        consumed = False
        while kpos < n_neighbours and not consumed:
            dmax, radius = _piece_extent(poly[0], site, grad_i)
            k = neighbours[kpos]
            gap = np.sqrt(np.sum((sites[k] - site) ** 2))
            if gap > radius + rmax_all * dmax * (1.0 + 1e-9) + tol:
                break  # neighbours are sorted by distance: no later one can come nearer
            if gap - radius > site_rmax[k] * dmax * (1.0 + 1e-9) + tol:
                kpos += 1
                h_start = 0
                continue
            for h in range(cone_offset[k] + h_start, cone_offset[k + 1]):
                normal, offset, length = _bisector_plane(site, grad_i, sites[k], cone_grad[h])
                pos = poly[0]
                # cheap test on the piece's own vertices: does k (in cone h, extended) win anywhere?
                wins = False
                if length > 1e-12:
                    inv = 1.0 / length
                    for v in range(pos.shape[0]):
                        s = (normal[0] * pos[v, 0] + normal[1] * pos[v, 1] + normal[2] * pos[v, 2]
                             + offset) * inv
                        if s > tol:
                            wins = True
                            break
                else:
                    # parallel cone functions: the difference is a constant; exact ties go to the lower index
                    wins = offset > tol or (abs(offset) <= tol and k < i)
                if not wins:
                    continue
                # the piece's part inside cone h of k
                inner1_status, inner1 = _cone_clip(poly, sites[k], cone_sep_normal[h, 0],
                                                   n_boundary + cone_sep_id[h, 0], True, tol)
                if inner1_status == 2:
                    continue
                inner2_status, inner2 = _cone_clip(inner1, sites[k], cone_sep_normal[h, 1],
                                                   n_boundary + cone_sep_id[h, 1], True, tol)
                if inner2_status == 2:
                    continue
                inner3_status, inner3 = _cone_clip(inner2, sites[k], cone_sep_normal[h, 2],
                                                   n_boundary + cone_sep_id[h, 2], True, tol)
                if inner3_status == 2:
                    continue
                if inner1_status < 0 or inner2_status < 0 or inner3_status < 0:
                    return pieces, piece_cone, 2
                lo_cone = min(f, h)
                hi_cone = max(f, h)
                bis_id = n_bisector_base + lo_cone * n_cones + hi_cone
                if length > 1e-12:
                    kept_status, kept = clip(inner3, normal / length, offset / length, bis_id, tol)
                else:
                    kept_status, kept = 2, inner3
                if kept_status == 0:
                    continue  # k wins only outside this cone: nothing to cut
                if kept_status < 0:
                    return pieces, piece_cone, 2
                consumed = True
                if kept_status == 1:
                    work.append(kept)
                    work_cone.append(f)
                    work_next.append(kpos + 1)
                    work_cone_start.append(0)
                # the rest of the piece, outside cone h, in up to three convex parts
                outer = List()
                st, part = _cone_clip(poly, sites[k], cone_sep_normal[h, 0], n_boundary + cone_sep_id[h, 0],
                                      False, tol)
                if st >= 0 and st != 2:
                    outer.append(part)
                elif st < 0:
                    return pieces, piece_cone, 2
                st, part = _cone_clip(inner1, sites[k], cone_sep_normal[h, 1],
                                      n_boundary + cone_sep_id[h, 1], False, tol)
                if st >= 0 and st != 2:
                    outer.append(part)
                elif st < 0:
                    return pieces, piece_cone, 2
                st, part = _cone_clip(inner2, sites[k], cone_sep_normal[h, 2],
                                      n_boundary + cone_sep_id[h, 2], False, tol)
                if st >= 0 and st != 2:
                    outer.append(part)
                elif st < 0:
                    return pieces, piece_cone, 2
                next_cone = h - cone_offset[k] + 1
                for part in outer:
                    work.append(part)
                    work_cone.append(f)
                    work_next.append(kpos)
                    work_cone_start.append(next_cone)
                break
            if not consumed:
                kpos += 1
                h_start = 0
        if consumed:
            continue
        if kpos >= n_neighbours:
            dmax, radius = _piece_extent(poly[0], site, grad_i)
            if next_distance <= radius + rmax_all * dmax * (1.0 + 1e-9) + tol:
                return pieces, piece_cone, 1
        pieces.append(poly)
        piece_cone.append(f)
    return pieces, piece_cone, 0


@njit(cache=True)
def clip_to_leaves(pieces, piece_cone, leaf_start, leaf_normal, leaf_offset, leaf_id, leaf_lo, leaf_hi, tol):
    """Intersect every piece with every convex leaf of the domain it overlaps."""
    out = List()
    out_cone = List()
    for p in range(len(pieces)):
        poly = pieces[p]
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
                st, part = clip(part, leaf_normal[q], leaf_offset[q], leaf_id[q], tol)
                if st == 2 or st < 0:
                    alive = False
                    break
            if alive:
                out.append(part)
                out_cone.append(piece_cone[p])
    return out, out_cone
