"""Checks of a built diagram's surfaces, and the remedy for inputs near a degenerate configuration.

The construction decides on-plane and same-vertex questions within tolerances
(``config.CLIP_BAND_REL_DIAGONAL``, ``config.VERTEX_MERGE_REL_DIAGONAL``). Exactly degenerate inputs (lattices,
symmetric sites) and generic ones are both handled; sites *within about 1e-6 of the domain size* of a
degenerate configuration (a lattice with jitter, coordinates rounded to a few decimals or to float32, two
sites that close to each other) make features near those tolerances, where the decisions can contradict
one another; so do domain triangles that are nearly but not exactly coplanar (``Domain`` makes them flat up
to its ``coplanar_tolerance``). Every diagram is therefore checked, cheaply and without sampling, and a
defect is reported with a warning, never returned silently. ``snap_sites`` moves such sites onto a grid on
which near-ties become exact ones (and leaves, with a warning, those it would put on the boundary or onto
another site).

What is checked is the surfaces' combinatorics and flatness. A vertex lying within the weld distance of an
edge it does not split, on surfaces that are closed all the same (a T-junction across a sliver), is not
looked for: finding it needs a search of every edge's neighbourhood, several times the cost of the rest.
"""

import warnings

import numpy as np
from scipy.spatial import cKDTree

from starvoronoi import config
from starvoronoi.geometry.mesh_checks import as_point_array

from ._assemble_kernels import flat_triangles, repeated_triangles, unpaired_cell_edges

# a triangle with 2 x area below this x its longest edge squared has no shape (tests/naive.py's criterion)
_FLAT_TRIANGLE = 1e-12


class DiagramDefectWarning(UserWarning):
    """A diagram came out with open cell surfaces, repeated or flat triangles (see :func:`surface_defects`)."""


class DiagramDefectError(ValueError):
    """A diagram with defects that a caller refuses to use (an infill whose mesh would be written): raised
    instead of :class:`DiagramDefectWarning` where a broken mesh must not reach a file or a scene."""


def surface_defects(vertices, interfaces, interface_sites, boundary, boundary_sites):
    """What is wrong with a diagram's surfaces, as a list of short descriptions (empty if nothing).

    Checks that every cell surface is closed and consistently oriented (each edge used as often in one
    direction as in the other by the cell's triangles), that no triangle is stored twice (interfaces and
    boundary together) and that no triangle is flat.
    """
    interfaces, interface_sites, boundary, boundary_sites = (
        np.ascontiguousarray(a, dtype=np.int64) for a in (interfaces, interface_sites, boundary, boundary_sites))
    vertices = np.ascontiguousarray(vertices, dtype=float)
    problems = []
    unpaired = unpaired_cell_edges(interfaces, interface_sites, boundary, boundary_sites, len(vertices))
    if unpaired:
        problems.append(f"{unpaired} open cell edge(s)")
    stored = np.concatenate([interfaces, boundary])
    repeated = int(np.count_nonzero(repeated_triangles(stored)))
    if repeated:
        problems.append(f"{repeated} triangle(s) stored more than once")
    flat = flat_triangles(vertices, stored, _FLAT_TRIANGLE)
    if flat:
        problems.append(f"{flat} flat triangle(s)")
    return problems


def snap_sites(sites, domain, bits=16, periodic=False):
    """Sites moved to the nearest points of a grid over the domain's bounding box.

    The grid divides each side of the box into ``2**bits`` equal steps, so sites that are a small jitter away
    from a lattice aligned with the box land exactly on the lattice's grid points (or a whole step away
    from each other), never in between: near-ties become exact ties, which the construction handles.
    The default moves every site by at most ``2**-17`` of the box size (8e-6; 0.08 um in a 1 cm cell).

    Snapping never makes valid sites invalid: a site whose grid point lies on or outside the domain's
    boundary, or coincides with another site's (within ``voronoi``'s 1e-8 of the domain size), while the
    sites themselves do not, stays where it was, and a ``UserWarning`` says how many and which did.
    A periodic cell's sites are snapped in the cell, before they are repeated, so that the copies stay
    copies: with ``periodic=True`` the box is that cell, a site may land on its faces (``UnitCell`` wraps
    it) and coincidence is periodic.

    Parameters
    ----------
    sites : (n, 3) array_like
        Site positions (length units).
    domain : Box or Domain
        The domain the sites lie in; its bounding box sets the grid.
    bits : int
        Grid resolution, ``2**bits`` steps per side, 4 to 40.
    periodic : bool
        The domain's box is a periodic cell.

    Returns
    -------
    (n, 3) float64 array
    """
    if not isinstance(bits, (int, np.integer)) or not 4 <= bits <= 40:
        raise ValueError(f"bits must be an integer from 4 to 40, got {bits!r}")
    sites = as_point_array(sites, "sites")
    lo, hi = (np.asarray(b, dtype=float) for b in domain.bounds)
    outside = np.any((sites < lo) | (sites > hi), axis=1)
    if np.any(outside):
        k = int(np.flatnonzero(outside)[0])
        raise ValueError(f"site {k} at {sites[k].tolist()} lies outside the domain's bounding box")
    steps = float(2 ** bits)
    snapped = lo + np.round((sites - lo) / (hi - lo) * steps) / steps * (hi - lo)
    gap = config.SITE_GAP_REL_DIAGONAL * float(np.linalg.norm(hi - lo))
    period = (hi - lo) if periodic else None
    left = np.zeros(len(sites), dtype=bool)  # sites left where they were
    while True:  # leaving a site in place may bring it near another's grid point: until nothing changes
        bad = _merged(snapped, sites, gap, period, lo)
        if not periodic:
            bad |= ~_clear_of_boundary(snapped, domain, gap)
        bad &= ~left
        if not np.any(bad):
            break
        snapped[bad], left[bad] = sites[bad], True
    if np.any(left):
        which = np.flatnonzero(left).tolist()
        warnings.warn(f"snap_sites left {len(which)} of {len(sites)} sites where they were (site(s) "
                      f"{', '.join(map(str, which[:10]))}{', ...' if len(which) > 10 else ''}): on the grid they "
                      "would lie on or outside the domain's boundary or coincide with another site", stacklevel=2)
    return snapped


def _clear_of_boundary(points, domain, gap):
    """Whether each point lies inside the domain, farther than ``gap`` from its boundary."""
    lo, hi = domain.bounds
    clear = np.all((points >= lo + gap) & (points <= hi - gap), axis=1)
    if np.any(clear) and not domain.is_box:
        inside = np.flatnonzero(clear)
        clear[inside] = (domain.distance_to_boundary(points[inside]) > gap) & domain.contains(points[inside])
    return clear


def _merged(points, originals, gap, period, lo):
    """Whether each point lies within ``gap`` of another whose original lies farther than ``gap`` from its own
    (periodically with a ``period``)."""
    if period is None:
        tree = cKDTree(points)
    else:
        wrapped = np.mod(points - lo, period)
        wrapped[wrapped >= period] = 0.0  # rounding of mod at the top face
        tree = cKDTree(wrapped, boxsize=period)
    pairs = tree.query_pairs(gap, output_type="ndarray")
    apart = np.abs(originals[pairs[:, 0]] - originals[pairs[:, 1]])
    if period is not None:
        apart = np.minimum(apart, period - apart)
    distinct = pairs[np.linalg.norm(apart, axis=1) > gap]
    merged = np.zeros(len(points), dtype=bool)
    merged[distinct.ravel()] = True
    return merged
