"""Convex leaves of a domain: a binary space partition by the domain's own face planes.

Every leaf is a convex polytope that lies entirely inside or entirely outside the domain; the inside
leaves tile the domain, so clipping a convex cell piece to each leaf keeps every clip an exact half-space
cut, for convex and non-convex domains alike. A convex domain gives one inside leaf.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from starvoronoi import config

from ._bsp_kernels import crossing_triangles
from ._polytope import box_polytope, clip, clip_workspace
from ._status import ClipStatus


@dataclass
class Leaves:
    """Inside leaves as oriented planes: leaf ``k`` is ``normal . x + offset <= 0`` for rows
    ``start[k]:start[k+1]``; ``plane_id`` names each plane, ``lo``/``hi`` bound each leaf."""

    start: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    plane_id: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def box_leaves(lo, hi):
    """The box itself as the only leaf, with plane ids 0..5 (-x, +x, -y, +y, -z, +z)."""
    normal = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=float)
    offset = np.array([lo[0], -hi[0], lo[1], -hi[1], lo[2], -hi[2]], dtype=float)
    return Leaves(np.array([0, 6]), normal, offset, np.arange(6), lo[None, :].copy(), hi[None, :].copy())


def opposite_planes(domain):
    """For each domain plane, the domain plane that is the same plane facing the other way, or itself.

    Two faces of a non-convex domain can lie in one plane with opposite normals (a step of a staircase).
    """
    lo, hi = domain.bounds
    coeff = np.column_stack([domain.plane_normals, domain.plane_offsets / np.linalg.norm(hi - lo)])
    opposite = np.arange(len(coeff), dtype=np.int64)
    dist, nearest = cKDTree(coeff).query(-coeff)
    close = dist <= 3.0 * config.PLANE_TOLERANCE
    opposite[close] = nearest[close]
    return opposite


def domain_leaves(domain, lo, hi, first_plane_id, tol, max_leaves=100_000):
    """Inside leaves of ``domain`` within the box ``[lo, hi]`` (which must contain the domain strictly).

    Domain plane ``p`` gets the id ``first_plane_id + p``; the box planes have ids 0..5. A leaf face on a
    split plane carries the id of the domain plane facing out of that leaf (the split plane's opposite on
    its front side, when the domain has one), so that boundary faces are named by the domain face they lie on.
    """
    if domain.is_convex:  # its own planes bound it: splitting the box around it would find just that
        n_planes = len(domain.plane_offsets)
        return Leaves(np.array([0, n_planes]), domain.plane_normals.copy(), domain.plane_offsets.copy(),
                      first_plane_id + np.arange(n_planes), domain.bounds[0][None, :].copy(),
                      domain.bounds[1][None, :].copy())
    opposite = opposite_planes(domain)
    normals = domain.plane_normals
    offsets = domain.plane_offsets
    corners = domain.vertices[domain.faces]
    plane_table_n = np.vstack([box_leaves(lo, hi).normal, normals])
    plane_table_b = np.concatenate([box_leaves(lo, hi).offset, offsets])
    start_poly = box_polytope(lo, hi, np.arange(6, dtype=np.int64))
    stack = [(start_poly, np.zeros((0, 3)), np.zeros(0), np.arange(len(domain.faces)))]
    workspace = clip_workspace(256)
    leaves = []
    n_leaves = 0
    while stack:
        poly, hs_n, hs_b, candidates = stack.pop()  # the half-spaces of the splits down to this node
        n_leaves += 1
        if n_leaves > max_leaves:
            raise ValueError(f"the domain needs more than {max_leaves} convex pieces; simplify its mesh")
        box = box_leaves(poly[0].min(axis=0), poly[0].max(axis=0))
        all_n = np.vstack([hs_n, box.normal])
        all_b = np.concatenate([hs_b, box.offset])
        crossing = candidates[crossing_triangles(corners, candidates, all_n, all_b, tol)]
        if len(crossing) == 0:
            leaves.append(poly)  # inside or outside: decided for all leaves at once below
            continue
        plane = _fewest_cuts_plane(corners[crossing], domain.face_plane[crossing], normals, offsets, tol)
        n, b = normals[plane], offsets[plane]
        rest = crossing[domain.face_plane[crossing] != plane]
        for sign in (1.0, -1.0):
            pid = first_plane_id + (plane if sign > 0 else opposite[plane])
            status, part = clip(poly, sign * n, sign * b, pid, tol, workspace)
            if status == ClipStatus.EMPTY:
                continue
            if status == ClipStatus.INCONSISTENT:
                raise ValueError("the domain mesh is numerically degenerate (a convex split failed)")
            stack.append((part, np.vstack([hs_n, sign * n]), np.append(hs_b, sign * b), rest))
    inside = domain.contains(np.array([poly[0].mean(axis=0) for poly in leaves]))
    return _leaves_from_polytopes([poly for poly, keep in zip(leaves, inside) if keep], plane_table_n,
                                  plane_table_b, first_plane_id)


def _fewest_cuts_plane(corners, face_plane, normals, offsets, tol, max_candidates=32):
    """The plane, among those of the triangles ``corners (m, 3, 3)`` (planes ``face_plane``), that cuts
    the fewest of them (corners strictly on both sides); ties go to the plane met first. At most
    ``max_candidates`` planes, evenly spread over the triangles, are tried."""
    _, first = np.unique(face_plane, return_index=True)
    candidates = face_plane[np.sort(first)]  # in order of first appearance
    if len(candidates) > max_candidates:
        candidates = candidates[np.linspace(0, len(candidates) - 1, max_candidates).astype(np.int64)]
    n = normals[candidates]
    # (elementwise, not a matrix product: BLAS threads for these thin products cost more than they save)
    side = corners[..., 0, None] * n[:, 0] + corners[..., 1, None] * n[:, 1] + corners[..., 2, None] * n[:, 2] \
        + offsets[candidates]
    cuts = np.count_nonzero((side > tol).any(axis=1) & (side < -tol).any(axis=1), axis=0)
    return int(candidates[np.argmin(cuts)])


def _leaves_from_polytopes(polys, table_n, table_b, first_plane_id):
    start = [0]
    normal, offset, plane_id, lo, hi = [], [], [], [], []
    for pos, _, face_plane, face_start, face_vertices in polys:
        for f, pid in enumerate(face_plane):
            table_row = pid if pid < 6 else 6 + (pid - first_plane_id)
            n, b = table_n[table_row], table_b[table_row]
            # orient outward from this leaf: the leaf's vertices lie behind the plane
            centre = pos.mean(axis=0)
            if centre @ n + b > 0:
                n, b = -n, -b
            normal.append(n)
            offset.append(b)
            plane_id.append(pid)
        start.append(len(normal))
        lo.append(pos.min(axis=0))
        hi.append(pos.max(axis=0))
    return Leaves(np.array(start, dtype=np.int64), np.array(normal).reshape(-1, 3), np.array(offset),
                  np.array(plane_id, dtype=np.int64), np.array(lo).reshape(-1, 3), np.array(hi).reshape(-1, 3))
