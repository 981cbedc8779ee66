"""The closed-form plane of every plane id (Numba kernel behind ``PlaneTable.coefficients``)."""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def plane_coefficients(plane_ids, n_boundary, n_separators, n_cones, box_normal, box_offset, domain_normal,
                       domain_offset, separator_cone, separator_slot, sep_normal, sep_site, grad, cone_site,
                       sites):
    """``(normals (m, 3), offsets (m,))`` of the planes ``n . x + b = 0`` named by ``plane_ids``.

    Ids below ``n_boundary`` are the six box planes and then the domain's planes; then the cone
    separators (``separator_cone/slot``: one cone and edge slot holding each); then the bisectors of
    global cone pairs ``(a, b)``, numbered ``a * n_cones + b``: ``d_a - d_b``. One pass per id: this
    runs over every plane of every piece vertex, millions of ids at thousands of sites.
    """
    m = plane_ids.shape[0]
    normal = np.zeros((m, 3))
    offset = np.zeros(m)
    for r in range(m):
        p = plane_ids[r]
        if p < n_boundary:
            if p < 6:
                for d in range(3):
                    normal[r, d] = box_normal[p, d]
                offset[r] = box_offset[p]
            else:
                for d in range(3):
                    normal[r, d] = domain_normal[p - 6, d]
                offset[r] = domain_offset[p - 6]
        elif p < n_boundary + n_separators:
            sep = p - n_boundary
            c, k = separator_cone[sep], separator_slot[sep]
            s = sep_site[sep]
            # a separator's normal is a x b of its metric edge, in the site's frame
            for d in range(3):
                normal[r, d] = sep_normal[c, k, d]
            offset[r] = -(sep_normal[c, k, 0] * sites[s, 0] + sep_normal[c, k, 1] * sites[s, 1]
                          + sep_normal[c, k, 2] * sites[s, 2])
        else:
            local = p - n_boundary - n_separators
            a, b = local // n_cones, local % n_cones
            sa, sb = cone_site[a], cone_site[b]
            for d in range(3):
                normal[r, d] = grad[a, d] - grad[b, d]
            offset[r] = -(grad[a, 0] * sites[sa, 0] + grad[a, 1] * sites[sa, 1] + grad[a, 2] * sites[sa, 2]) \
                + (grad[b, 0] * sites[sb, 0] + grad[b, 1] * sites[sb, 1] + grad[b, 2] * sites[sb, 2])
    return normal, offset
