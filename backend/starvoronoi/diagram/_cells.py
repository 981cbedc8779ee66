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

from ._polytope import box_polytope, clip, face_normal

KIND_INTERFACE = 0
KIND_BOUNDARY = 1


@njit(cache=True)
def _cone_distance(p, site, cone_inverse, first, last, tol):
    """Star distance from ``site`` to ``p`` and the cone it falls in (cones ``first..last-1``)."""
    rel0 = p[0] - site[0]
    rel1 = p[1] - site[1]
    rel2 = p[2] - site[2]
    best_violation = -np.inf
    best_cone = first
    best_dist = 0.0
    for c in range(first, last):
        m = cone_inverse[c]
        w0 = m[0, 0] * rel0 + m[0, 1] * rel1 + m[0, 2] * rel2
        w1 = m[1, 0] * rel0 + m[1, 1] * rel1 + m[1, 2] * rel2
        w2 = m[2, 0] * rel0 + m[2, 1] * rel1 + m[2, 2] * rel2
        lowest = min(w0, min(w1, w2))
        if lowest >= -tol:
            return w0 + w1 + w2, c
        # numerically on no cone: keep the least-violated one
        if lowest > best_violation:
            best_violation = lowest
            best_cone = c
            best_dist = w0 + w1 + w2
    return best_dist, best_cone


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
                    wins = offset > tol * dmax or (abs(offset) <= tol * dmax and k < i)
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


@njit(cache=True)
def _inside_domain(p, leaf_start, leaf_normal, leaf_offset, leaf_lo, leaf_hi):
    for leaf in range(leaf_start.shape[0] - 1):
        if np.any(p < leaf_lo[leaf]) or np.any(p > leaf_hi[leaf]):
            continue
        inside = True
        for q in range(leaf_start[leaf], leaf_start[leaf + 1]):
            n = leaf_normal[q]
            if n[0] * p[0] + n[1] * p[1] + n[2] * p[2] + leaf_offset[q] > 0.0:
                inside = False
                break
        if inside:
            return True
    return False


@njit(cache=True)
def label_faces(i, pieces, piece_cone, sites, cone_offset, cone_inverse, site_rmax, neighbours,
                leaf_start, leaf_normal, leaf_offset, leaf_lo, leaf_hi, probe, tol):
    """Faces of the pieces that lie on the cell's surface, with what lies beyond them.

    A face's label is read off a probe point just beyond an interior point of the face (``probe`` is the
    step, a small length): outside the domain -> boundary; owned by another site ``j`` -> interface with
    ``j`` (kept only for ``j > i``, the lower-index side carries every interface); owned by ``i`` -> internal.

    Returns ``(pos, vertex_planes, poly_start, poly_vertices, labels)`` with ``labels (m, 5)`` rows
    ``(kind, other_site, cone_i, cone_other, plane_id)``.
    """
    n_total_v = 0
    n_total_fv = 0
    n_total_f = 0
    for p in range(len(pieces)):
        n_total_v += pieces[p][0].shape[0]
        n_total_fv += pieces[p][4].shape[0]
        n_total_f += pieces[p][2].shape[0]
    pos_out = np.empty((n_total_v, 3))
    planes_out = np.empty((n_total_v, 3), dtype=np.int64)
    start_out = np.zeros(n_total_f + 1, dtype=np.int64)
    verts_out = np.empty(n_total_fv, dtype=np.int64)
    labels = np.empty((n_total_f, 5), dtype=np.int64)
    nv_out = 0
    nf_out = 0
    nfv_out = 0
    site = sites[i]
    for p in range(len(pieces)):
        pos, vplanes, fplane, fstart, fverts = pieces[p]
        f = piece_cone[p]
        base = nv_out
        for v in range(pos.shape[0]):
            pos_out[nv_out] = pos[v]
            planes_out[nv_out] = vplanes[v]
            nv_out += 1
        for face in range(fplane.shape[0]):
            s, e = fstart[face], fstart[face + 1]
            normal = face_normal(pos, fstart, fverts, face)
            length = np.sqrt(np.sum(normal ** 2))
            if length <= tol * tol:
                continue
            normal /= length
            # an interior point with irregular weights, so that probes avoid symmetric features
            point = np.zeros(3)
            total = 0.0
            for k in range(s, e):
                w = 1.0 + 0.5 * (((k - s) * 0.6180339887498949) % 1.0)
                point += w * pos[fverts[k]]
                total += w
            point /= total
            probe_point = point + probe * normal
            if not _inside_domain(probe_point, leaf_start, leaf_normal, leaf_offset, leaf_lo, leaf_hi):
                kind = KIND_BOUNDARY
                owner = i
                owner_cone = f
            else:
                best, owner_cone = _cone_distance(probe_point, site, cone_inverse, cone_offset[i],
                                                  cone_offset[i + 1], 1e-12)
                owner = i
                for kpos in range(neighbours.shape[0]):
                    k = neighbours[kpos]
                    gap = np.sqrt(np.sum((sites[k] - probe_point) ** 2))
                    if gap > site_rmax[k] * best:
                        continue
                    dist, cone = _cone_distance(probe_point, sites[k], cone_inverse, cone_offset[k],
                                                cone_offset[k + 1], 1e-12)
                    if dist < best or (dist == best and k < owner):
                        best = dist
                        owner = k
                        owner_cone = cone
                if owner <= i:
                    continue  # internal face, or carried by the lower-index neighbour
                kind = KIND_INTERFACE
            labels[nf_out, 0] = kind
            labels[nf_out, 1] = owner
            labels[nf_out, 2] = f
            labels[nf_out, 3] = owner_cone
            labels[nf_out, 4] = fplane[face]
            for k in range(s, e):
                verts_out[nfv_out] = base + fverts[k]
                nfv_out += 1
            nf_out += 1
            start_out[nf_out] = nfv_out
    return (pos_out[:nv_out], planes_out[:nv_out], start_out[:nf_out + 1].copy(), verts_out[:nfv_out].copy(),
            labels[:nf_out].copy())
