"""Outer bounds of the cells, per metric cone, so that a cell's first pieces start small (Numba kernels).

A cell's pieces start as its whole cones cut by the bounding box, and a piece meets every neighbour that could
win somewhere in it: the larger the first pieces, the more neighbours, cuts and fragments (with a box-sized
start, cells of 20k sites in the unit box met 3.7 times the neighbours of cells of 1k sites).

The bound is a certificate on a fine grid of boxes: a box ``G`` lies outside cell ``i`` when another site
``k`` is nearer everywhere on it, ``max_G d_k < min_G d_i``. Each box keeps the smallest upper bound of any
nearby site's distance over it (``upper``) and that site (``nearest``); a box farther from site ``i`` than
``rmax_i * max(upper)`` is then certified without looking at it. The cell lies in the boxes left, and inside
cone ``f`` its distance ``d_i = g_f . (x - s_i)`` is at most the largest value of that linear function at
their corners: the cone's cap. Caps only shorten the first pieces: they never appear in a finished cell
(``_cells`` checks, and the cell is built again without them if one does).
"""

import numpy as np
from numba import njit

CAP_PLANE = -1
"""Plane id of the caps (ids from 0 name the diagram's planes; ``_cells._subtract`` tags with ids <= -2)."""


@njit(cache=True, inline="always")
def _corner(lo, h, a, b, c, v, d):
    """Coordinate ``d`` of corner ``v`` (bits x, y, z) of the fine box ``(a, b, c)``."""
    index = (a, b, c)[d] + ((v >> d) & 1)
    return lo[d] + index * h


@njit(cache=True, inline="always")
def _cone_value(cone_grad, g, sites, k, lo, h, a, b, c, v):
    """Cone function ``g`` of site ``k`` at corner ``v`` of the fine box ``(a, b, c)``."""
    value = 0.0
    for d in range(3):
        value += cone_grad[g, d] * (_corner(lo, h, a, b, c, v, d) - sites[k, d])
    return value


@njit(cache=True)
def _upper_distance(k, sites, cone_offset, cone_grad, site_convex, site_gmax, lo, h, a, b, c):
    """An upper bound of ``d_k`` over the fine box ``(a, b, c)``: a convex distance is largest at a corner;
    any star-shaped one is at most ``max |g| |x - s_k|``."""
    best = 0.0
    for v in range(8):
        if site_convex[k]:
            for f in range(cone_offset[k], cone_offset[k + 1]):
                best = max(best, _cone_value(cone_grad, f, sites, k, lo, h, a, b, c, v))
        else:
            x = _corner(lo, h, a, b, c, v, 0) - sites[k, 0]
            y = _corner(lo, h, a, b, c, v, 1) - sites[k, 1]
            z = _corner(lo, h, a, b, c, v, 2) - sites[k, 2]
            best = max(best, site_gmax[k] * np.sqrt(x * x + y * y + z * z))
    return best


@njit(cache=True, nogil=True)
def certificate_grid(sites, cone_offset, cone_grad, site_convex, site_rmax, site_gmax, grid_origin, grid_spacing,
                     grid_dims, grid_start, grid_sites, refine, a_first, a_last, upper, nearest):
    """Fill ``upper`` and ``nearest`` for the fine boxes ``(a, b, c)`` with ``a_first <= a < a_last``.

    The fine grid splits the site grid's cells ``refine`` times per axis; box ``(a, b, c)`` is entry
    ``(a * fy + b) * fz + c``. ``upper`` is the smallest upper bound of a site's distance over the box among
    the sites of the surrounding 3x3x3 site-grid cells, ``nearest`` that site (``inf`` and -1 where there is
    none). Sites are tried nearest to the box first; one whose lower bound ``max |x - s_k| / rmax_k`` already
    exceeds the best upper bound cannot improve it.
    """
    fy, fz = grid_dims[1] * refine, grid_dims[2] * refine
    h = grid_spacing / refine
    candidates = np.empty(64, dtype=np.int64)
    far = np.empty(64)
    for a in range(a_first, a_last):
        for b in range(fy):
            for c in range(fz):
                n_cand = 0
                cell = (a // refine, b // refine, c // refine)
                for x in range(max(0, cell[0] - 1), min(grid_dims[0], cell[0] + 2)):
                    for y in range(max(0, cell[1] - 1), min(grid_dims[1], cell[1] + 2)):
                        for z in range(max(0, cell[2] - 1), min(grid_dims[2], cell[2] + 2)):
                            g = (x * grid_dims[1] + y) * grid_dims[2] + z
                            for r in range(grid_start[g], grid_start[g + 1]):
                                if n_cand == candidates.shape[0]:
                                    candidates = np.concatenate((candidates, np.empty(n_cand, dtype=np.int64)))
                                    far = np.concatenate((far, np.empty(n_cand)))
                                k = grid_sites[r]
                                # the farthest corner from the site
                                dist2 = 0.0
                                for d in range(3):
                                    low = grid_origin[d] + (a, b, c)[d] * h - sites[k, d]
                                    dist2 += max(low * low, (low + h) * (low + h))
                                candidates[n_cand] = k
                                far[n_cand] = np.sqrt(dist2)
                                n_cand += 1
                box = (a * fy + b) * fz + c
                upper[box] = np.inf
                nearest[box] = -1
                for j in np.argsort(far[:n_cand]):
                    k = candidates[j]
                    if far[j] / site_rmax[k] >= upper[box]:
                        break
                    bound = _upper_distance(k, sites, cone_offset, cone_grad, site_convex, site_gmax,
                                            grid_origin, h, a, b, c)
                    if bound < upper[box]:
                        upper[box] = bound
                        nearest[box] = k


@njit(cache=True, nogil=True)
def cone_caps(i, sites, cone_offset, cone_grad, site_convex, site_rmax, grid_origin, grid_spacing, grid_dims,
              refine, upper, nearest, upper_max, max_boxes):
    """Cap of each cone of site ``i`` (distance values, ``inf`` = none): no point of the cell in cone ``f``
    has ``d_i`` above it. ``upper_max`` is ``upper.max()``; no caps when more than ``max_boxes`` boxes would
    have to be looked at (a sparse region)."""
    m = cone_offset[i + 1] - cone_offset[i]
    caps = np.full(m, np.inf)
    fdims = (grid_dims[0] * refine, grid_dims[1] * refine, grid_dims[2] * refine)
    h = grid_spacing / refine
    reach = site_rmax[i] * upper_max  # boxes farther than this from the site are certified
    if not np.isfinite(reach):
        return caps
    first = np.empty(3, dtype=np.int64)
    last = np.empty(3, dtype=np.int64)
    n_boxes = 1
    for d in range(3):
        first[d] = max(0, int(np.floor((sites[i, d] - reach - grid_origin[d]) / h)))
        last[d] = min(fdims[d] - 1, int(np.floor((sites[i, d] + reach - grid_origin[d]) / h)))
        n_boxes *= max(0, last[d] - first[d] + 1)
    if n_boxes > max_boxes:
        return caps
    top = np.full(m, -np.inf)
    for a in range(first[0], last[0] + 1):
        for b in range(first[1], last[1] + 1):
            for c in range(first[2], last[2] + 1):
                box = (a * fdims[1] + b) * fdims[2] + c
                gap2 = 0.0
                for d in range(3):
                    low = grid_origin[d] + (a, b, c)[d] * h - sites[i, d]
                    if low > 0.0:
                        gap2 += low * low
                    elif low + h < 0.0:
                        gap2 += (low + h) * (low + h)
                gap = np.sqrt(gap2)
                if gap > reach:
                    continue
                lower = gap / site_rmax[i]
                if site_convex[i] and nearest[box] != i and upper[box] >= lower:
                    # a convex distance is at least any one cone function; the one largest at the centre
                    best_f = cone_offset[i]
                    best = -np.inf
                    for f in range(cone_offset[i], cone_offset[i + 1]):
                        value = 0.0
                        for d in range(3):
                            value += cone_grad[f, d] * (grid_origin[d] + ((a, b, c)[d] + 0.5) * h - sites[i, d])
                        if value > best:
                            best, best_f = value, f
                    low_f = np.inf
                    for v in range(8):
                        low_f = min(low_f, _cone_value(cone_grad, best_f, sites, i, grid_origin, h, a, b, c, v))
                    lower = max(lower, low_f)
                if nearest[box] != i and upper[box] * (1.0 + 1e-9) < lower * (1.0 - 1e-9):
                    continue  # certified: another site is nearer on the whole box
                for f in range(m):
                    for v in range(8):
                        top[f] = max(top[f], _cone_value(cone_grad, cone_offset[i] + f, sites, i, grid_origin, h,
                                                         a, b, c, v))
    for f in range(m):
        g = cone_offset[i] + f
        # a margin far above the clipping tolerance, so that a cap never touches the cell
        norm = np.sqrt(cone_grad[g, 0] ** 2 + cone_grad[g, 1] ** 2 + cone_grad[g, 2] ** 2)
        caps[f] = top[f] + 1e-2 * h * norm
    return caps
