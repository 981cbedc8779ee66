"""The checked inputs of ``voronoi``: sites strictly inside the domain and apart, one metric per site."""

import numpy as np
from scipy.spatial import cKDTree

from starvoronoi import config
from starvoronoi.geometry.domain import Domain
from starvoronoi.geometry.mesh_checks import as_point_array
from starvoronoi.geometry.metric import metrics_per_site


def checked_inputs(sites, metrics, domain):
    """``(sites (n, 3) contiguous, metrics (list of n), scale)`` with ``scale`` the diagonal of the domain's
    bounding box.

    Raises ``ValueError`` for sites outside the domain or closer to its boundary or to one another than
    ``config.SITE_GAP_REL_DIAGONAL`` of the diagonal, for wrong shapes, counts or types, NaN and inf.
    """
    sites = as_point_array(sites, "sites")
    metrics = metrics_per_site(metrics, len(sites))
    if not isinstance(domain, Domain):
        raise ValueError(f"domain must be a starvoronoi.Box or Domain, got {type(domain).__name__}")
    lo, hi = domain.bounds
    scale = float(np.linalg.norm(hi - lo))
    gap = config.SITE_GAP_REL_DIAGONAL * scale
    # outside the bounding box is outside: tested first, as distances to sites far beyond it can overflow
    inside = np.all((sites >= lo) & (sites <= hi), axis=1)
    if np.all(inside):
        clearance = domain.distance_to_boundary(sites)
        if np.any(clearance <= gap):
            k = int(np.flatnonzero(clearance <= gap)[0])
            raise ValueError(f"site {k} at {sites[k].tolist()} lies on the domain boundary")
        inside = domain.contains(sites)
    if not np.all(inside):
        k = int(np.flatnonzero(~inside)[0])
        raise ValueError(f"site {k} at {sites[k].tolist()} lies outside the domain")
    pairs = cKDTree(sites).query_pairs(gap, output_type="ndarray")
    if len(pairs):
        a, b = pairs[0]
        raise ValueError(f"sites {a} and {b} coincide (closer than {gap:.3g})")
    return np.ascontiguousarray(sites), metrics, scale
