"""Every site's metric cones as flat tables: the closed-form pieces the construction cuts cells into."""

from dataclasses import dataclass

import numpy as np


@dataclass
class ConeTables:
    """Every site's metric cones, flattened (cone ``c`` of site ``i`` is ``cone_offset[i] <= c < ...[i+1]``).

    ``corners (C, 3, 3)`` the metric face's vertices (rows a, b, c, relative to the site);
    ``inverse (C, 3, 3)`` maps ``p - site`` to cone coordinates; ``grad (C, 3)`` the gradient of the
    distance inside the cone; ``sep_normal (C, 3, 3)`` unit normals ``a x b`` of the cone's three separators
    (pointing into the cone); ``sep_id (C, 3)`` each separator's index; ``sep_site``/``sep_edge`` the site and
    metric-edge vertex pair of every separator.
    """

    cone_offset: np.ndarray
    corners: np.ndarray
    inverse: np.ndarray
    grad: np.ndarray
    sep_normal: np.ndarray
    sep_id: np.ndarray
    sep_site: np.ndarray
    sep_edge: np.ndarray
    cone_site: np.ndarray
    cone_face: np.ndarray
    site_rmax: np.ndarray
    site_gmax: np.ndarray  # (n,) the largest cone gradient norm: d_i(x) <= site_gmax[i] |x - s_i|
    site_convex: np.ndarray  # (n,) bool: the site's metric is convex (its distance is a max of cone functions)


def cone_tables(metrics):
    """Cone tables for one metric per site (shared metrics are processed once, all in one batch: a site
    each with its own rotated metric is the common case, and per-metric array calls would dominate)."""
    unique = list({id(m): m for m in metrics}.values())
    which = {id(m): k for k, m in enumerate(unique)}
    site_metric = np.array([which[id(m)] for m in metrics], dtype=np.int64)
    corners = np.concatenate([m.vertices[m.faces] for m in unique])  # (cones of all metrics, 3 corners, 3)
    inverse = np.linalg.inv(corners.transpose(0, 2, 1))
    grad = inverse.sum(axis=1)
    sep = np.cross(corners, np.roll(corners, -1, axis=1))
    sep /= np.linalg.norm(sep, axis=2, keepdims=True)
    face_start = np.concatenate([[0], np.cumsum([len(m.faces) for m in unique])]).astype(np.int64)
    edge_start = np.concatenate([[0], np.cumsum([len(m.edges) for m in unique])]).astype(np.int64)
    # convex iff every vertex lies on or behind every face plane (distance <= 1 by every cone function)
    convex = np.array([np.all(m.vertices @ grad[face_start[k]:face_start[k + 1]].T <= 1.0 + 1e-12)
                       for k, m in enumerate(unique)], dtype=np.bool_)
    face_edges = np.concatenate([m.face_edges for m in unique]).astype(np.int64)
    edges = np.concatenate([m.edges for m in unique]).astype(np.int64)
    gmax = np.array([np.linalg.norm(grad[face_start[k]:face_start[k + 1]], axis=1).max()
                     for k in range(len(unique))])

    def rows_per_site(start):
        """Each site's rows of a per-metric table (``start``: the metrics' first rows), concatenated."""
        counts = np.diff(start)[site_metric]
        first = np.repeat(start[site_metric] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        return first + np.arange(counts.sum(), dtype=np.int64), counts

    cone_rows, counts = rows_per_site(face_start)
    edge_rows, edge_counts = rows_per_site(edge_start)
    cone_offset = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    sep_offset = np.concatenate([[0], np.cumsum(edge_counts)]).astype(np.int64)
    n_sites = len(metrics)
    cone_site = np.repeat(np.arange(n_sites), counts).astype(np.int64)
    # a separator's index: its metric edge, counted from the site's first separator
    sep_id = face_edges[cone_rows] + sep_offset[cone_site][:, None]
    return ConeTables(
        cone_offset=cone_offset,
        corners=np.ascontiguousarray(corners[cone_rows]),
        inverse=np.ascontiguousarray(inverse[cone_rows]),
        grad=np.ascontiguousarray(grad[cone_rows]),
        sep_normal=np.ascontiguousarray(sep[cone_rows]),
        sep_id=np.ascontiguousarray(sep_id),
        sep_site=np.repeat(np.arange(n_sites), edge_counts).astype(np.int64),
        sep_edge=np.ascontiguousarray(edges[edge_rows]),
        cone_site=cone_site,
        cone_face=(np.arange(len(cone_rows)) - cone_offset[cone_site]).astype(np.int64),
        site_rmax=np.array([unique[k].r_max for k in site_metric], dtype=float),
        site_gmax=gmax[site_metric],
        site_convex=convex[site_metric],
    )
