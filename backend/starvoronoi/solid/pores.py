"""Would the walls close a cell or a channel? The pore space on a grid.

The pore space of walls of thickness ``h`` is where the distance to the mid-surface exceeds ``h/2``. It
is sampled on a grid of :data:`GRID_POINTS` per box side (the distance is taken to points sampled on the
triangles at half the grid spacing, so it is known to about the spacing). A pore of the thin shell (a
connected region farther than a grid spacing from every wall) *closes* when none of its points is farther
than ``h/2``: its largest empty sphere is at most ``h`` across. A *channel closes* when the pore space at
``h/2`` has more pieces than at one grid spacing. Both are ``ValueError`` naming the feature's size and
place. Pieces that do not reach the box of interest are ignored; the sampled box extends beyond it by
:data:`PADDING` times its size so that pores cut by its sides are seen whole.
"""

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

GRID_POINTS = 48
"""Grid points along each side of the sampled box."""

PADDING = 0.5
"""The sampled box is the box of interest grown by this fraction of its size on each side."""


def surface_points(vertices, triangles, spacing):
    """Points on the triangles such that every point of a triangle is within ``spacing`` of one: per
    triangle, the barycentric lattice of ``n = ceil(longest edge / spacing)`` steps (its small triangles
    have edges at most ``spacing``, so every point is within ``spacing`` of a corner of one)."""
    t = vertices[triangles]
    edge = np.linalg.norm(t - np.roll(t, -1, axis=1), axis=2).max(axis=1)
    steps = np.maximum(np.ceil(edge / spacing), 1).astype(np.int64)
    points = []
    for n in np.unique(steps):
        i, j = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)
        bary = np.column_stack([i, j, n - i - j]) / n
        points.append(np.einsum("pk,tkd->tpd", bary, t[steps == n]).reshape(-1, 3))
    return np.vstack(points)


def check_pores(vertices, triangles, low, high, thickness):
    """``ValueError`` if walls of ``thickness`` close a pore or a channel reaching the box ``[low, high]``
    (module notes)."""
    low, high = np.broadcast_to(low, 3).astype(float), np.broadcast_to(high, 3).astype(float)
    pad = PADDING * (high - low)
    lo, hi = low - pad, high + pad
    spacing = float(np.max(hi - lo)) / GRID_POINTS
    axes = [np.arange(lo[i] + spacing / 2, hi[i], spacing) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    t = vertices[triangles]
    keep = np.all((t.min(axis=1) <= hi + spacing) & (t.max(axis=1) >= lo - spacing), axis=1)
    samples = surface_points(vertices, triangles[keep], spacing / 2)
    cap = 2 * max(thickness, spacing)  # only distances up to h/2 decide; the cap makes the query fast
    distance = cKDTree(samples).query(grid.reshape(-1, 3), distance_upper_bound=cap)[0]
    distance = np.minimum(distance, cap).reshape(grid.shape[:3])
    inside = np.all((grid >= low) & (grid <= high), axis=-1)
    open_labels, n_open = ndimage.label(distance > spacing)
    relevant = np.unique(open_labels[inside & (open_labels > 0)])
    if len(relevant) == 0:
        return
    maxima = ndimage.maximum(distance, open_labels, relevant)
    worst = int(np.argmin(maxima))
    if maxima[worst] <= thickness / 2:
        where = np.argwhere(open_labels == relevant[worst])
        at = grid[tuple(where[np.argmax(distance[tuple(where.T)])])]
        raise ValueError(f"thickness {thickness * 1e3:.4g} mm closes the cell or channel at "
                         f"({', '.join(f'{x * 1e3:.3g}' for x in at)}) mm: its largest empty sphere is about "
                         f"{2 * maxima[worst] * 1e3:.3g} mm across (the smallest feature); the thickness "
                         "must be below it")
    thick_labels, _ = ndimage.label(distance > thickness / 2)
    for label in relevant:
        pieces = np.unique(thick_labels[(open_labels == label) & inside])
        if np.count_nonzero(pieces) > 1:
            width = _channel_width(distance, open_labels == label, spacing, thickness / 2)
            raise ValueError(f"thickness {thickness * 1e3:.4g} mm closes a channel about {width * 1e3:.3g} mm "
                             "wide between cells (the smallest feature); the thickness must be below it")


def _channel_width(distance, region, low, high, steps=8):
    """The opening (twice the distance) at which the region splits, by bisection."""
    for _ in range(steps):
        mid = 0.5 * (low + high)
        _, n = ndimage.label(region & (distance > mid))
        low, high = (mid, high) if n <= 1 else (low, mid)
    return 2 * low
