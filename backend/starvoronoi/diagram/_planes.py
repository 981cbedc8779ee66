"""The closed-form plane of every plane id (Numba kernels behind ``PlaneTable.coefficients``).

``tables`` is the tuple ``PlaneTable.kernel_tables``: ``(n_boundary, n_separators, n_cones,
box_normal, box_offset, domain_normal, domain_offset, separator_cone, separator_slot, sep_normal, sep_site,
grad, cone_site, sites)``. Ids below ``n_boundary`` are the six box planes and then the domain's planes;
then the cone separators (``separator_cone/slot``: one cone and edge slot holding each); then the bisectors
of global cone pairs ``(a, b)``, numbered ``a * n_cones + b``: ``d_a - d_b``.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def plane_of(p, tables):
    """``(nx, ny, nz, b)``: the plane ``n . x + b = 0`` with id ``p`` (not normalised)."""
    (n_boundary, n_separators, n_cones, box_normal, box_offset, domain_normal, domain_offset, separator_cone,
     separator_slot, sep_normal, sep_site, grad, cone_site, sites) = tables
    if p < n_boundary:
        if p < 6:
            return box_normal[p, 0], box_normal[p, 1], box_normal[p, 2], box_offset[p]
        return domain_normal[p - 6, 0], domain_normal[p - 6, 1], domain_normal[p - 6, 2], domain_offset[p - 6]
    if p < n_boundary + n_separators:
        sep = p - n_boundary
        c, k, s = separator_cone[sep], separator_slot[sep], sep_site[sep]
        # a separator's normal is a x b of its metric edge, in the site's frame
        return sep_normal[c, k, 0], sep_normal[c, k, 1], sep_normal[c, k, 2], \
            -(sep_normal[c, k, 0] * sites[s, 0] + sep_normal[c, k, 1] * sites[s, 1] + sep_normal[c, k, 2] * sites[s, 2])
    local = p - n_boundary - n_separators
    a, b = local // n_cones, local % n_cones
    sa, sb = cone_site[a], cone_site[b]
    return grad[a, 0] - grad[b, 0], grad[a, 1] - grad[b, 1], grad[a, 2] - grad[b, 2], \
        -(grad[a, 0] * sites[sa, 0] + grad[a, 1] * sites[sa, 1] + grad[a, 2] * sites[sa, 2]) \
        + (grad[b, 0] * sites[sb, 0] + grad[b, 1] * sites[sb, 1] + grad[b, 2] * sites[sb, 2])


@njit(cache=True, nogil=True)
def plane_coefficients(plane_ids, tables):
    """``(normals (m, 3), offsets (m,))`` of the planes named by ``plane_ids`` (not normalised). One pass per
    id: this runs over every plane of every piece vertex, millions of ids at thousands of sites."""
    m = plane_ids.shape[0]
    normal = np.empty((m, 3))
    offset = np.empty(m)
    for r in range(m):
        normal[r, 0], normal[r, 1], normal[r, 2], offset[r] = plane_of(plane_ids[r], tables)
    return normal, offset

