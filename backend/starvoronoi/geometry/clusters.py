"""Points closer than a radius, and the clusters they join: for planes that coincide (up to orientation)."""

import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def components(pairs, n):
    """Connected component of each of ``n`` items joined by ``pairs (k, 2)``."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1].astype(np.int64)


@njit(cache=True)
def close_pairs(points, order, projection, radius):
    """Pairs of rows of ``points`` closer than ``radius`` (Euclidean), found along ``projection`` (each row's
    dot product with one unit vector) sorted by ``order``: only rows whose projections lie within ``radius``
    of each other are compared, a handful when the radius is far below the rows' spacing."""
    n, dims = points.shape
    found = np.empty((16, 2), dtype=np.int64)
    n_found = 0
    radius2 = radius * radius
    for k in range(n):
        a = order[k]
        for j in range(k + 1, n):
            b = order[j]
            if projection[b] - projection[a] > radius:
                break
            distance2 = 0.0
            for d in range(dims):
                distance2 += (points[a, d] - points[b, d]) ** 2
            if distance2 <= radius2:
                if n_found == found.shape[0]:
                    found = np.concatenate((found, np.empty_like(found)))
                found[n_found, 0], found[n_found, 1] = a, b
                n_found += 1
    return found[:n_found].copy()


# a fixed direction with unrelated components: distinct rows (plane coefficients) project apart
_DIRECTION = np.array([0.6153, 0.2838, 0.4914, 0.5470, 0.3197, 0.4431])


def clusters_up_to_sign(features, radius):
    """Cluster of each row of ``features (n, d)``, d <= 6: rows closer than ``radius`` to a row of the
    cluster, or to its negation (a plane facing the other way), transitively."""
    n, d = features.shape
    both = np.vstack([features, -features])
    projection = both @ (_DIRECTION[:d] / np.linalg.norm(_DIRECTION[:d]))
    # a pair (p, q + n) means row q is row p negated
    pairs = close_pairs(both, np.argsort(projection, kind="stable"), projection, radius) % n
    return components(pairs, n)
