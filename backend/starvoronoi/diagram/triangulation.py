"""Triangles of a planar region given by its boundary loops (the general case of ``assemble``)."""

import manifold3d
import numpy as np


def triangulate_region(loops2d):
    """Triangles of a planar region given by its loops (outer counter-clockwise, holes clockwise).

    ``manifold3d.triangulate`` is used because it is robust to collinear and nearly-degenerate input and
    keeps every input vertex, which the conforming mesh needs (the vertices inserted on straight edges).
    """
    if len(loops2d) == 1 and len(loops2d[0]) == 3:
        return np.array([[0, 1, 2]], dtype=np.int64)
    tri = np.asarray(manifold3d.triangulate([np.ascontiguousarray(lp) for lp in loops2d]),
                     dtype=np.int64).reshape(-1, 3)
    return _flip_flat_triangles(np.vstack(loops2d), tri)


def _flip_flat_triangles(pts, tri, max_rounds=100):
    """Remove zero-area triangles (a vertex on the opposite edge, from collinear loop vertices) by flipping
    that edge with the neighbouring triangle."""
    for _ in range(max_rounds):
        a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
        area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        edge2 = np.max([np.sum((b - a) ** 2, axis=1), np.sum((c - b) ** 2, axis=1),
                        np.sum((a - c) ** 2, axis=1)], axis=0)
        flat = np.flatnonzero(np.abs(area2) <= 1e-12 * edge2)
        if len(flat) == 0:
            return tri
        t = flat[0]
        corners = tri[t]
        lengths = [np.sum((pts[corners[(k + 1) % 3]] - pts[corners[k]]) ** 2) for k in range(3)]
        k = int(np.argmax(lengths))
        u, v, w = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]  # w lies on edge u-v
        across = np.flatnonzero(((tri[:, 0] == v) & (tri[:, 1] == u)) | ((tri[:, 1] == v) & (tri[:, 2] == u))
                                | ((tri[:, 2] == v) & (tri[:, 0] == u)))
        if len(across) == 0:
            return tri  # nothing to flip with; leave the triangle for the caller's checks
        n = across[0]
        x = [q for q in tri[n] if q != u and q != v][0]
        tri = tri.copy()
        tri[t] = (w, u, x)
        tri[n] = (v, w, x)
    return tri
