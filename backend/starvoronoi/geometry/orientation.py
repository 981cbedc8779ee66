"""Consistent winding of triangle soups: each edge-manifold piece oriented one way, outward when closed.

A shell or an infill is a set of walls meeting along non-manifold edges (three or more triangles); the
backend's triangles are wound by the sites they separate, so neighbouring walls across a manifold edge
(one shared by exactly two triangles) can disagree. Viewers and tools (Blender's Face Orientation and
Solidify, exporters, slicers) want every piece wound one way. :func:`orient_pieces` flips whole
triangles (reverses their corner order) so that, within each piece — triangles connected through
manifold edges — both triangles at every manifold edge traverse it in opposite directions; a closed
piece is made outward (positive signed volume), an open one keeps the winding most of its triangles
had. Triangle order and vertex indices are kept, so per-triangle labels stay valid. :func:`outward_hull`
winds a convex hull around the origin outward.

Pure NumPy/SciPy: the parity propagation runs along one breadth-first order of the pieces' graph
(SciPy), then one pass in that order: about 3 s for 400k triangles.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import ConvexHull


def _directed_edges(triangles):
    """``(3t, 2)`` directed edges of the triangles, corner k -> k+1, row ``3 f + k`` for triangle ``f``."""
    return np.stack([triangles, np.roll(triangles, -1, axis=1)], axis=2).reshape(-1, 2)


def _edge_uses(triangles):
    """Directed edges ``(3t, 2)`` and, per directed edge, the index of its undirected edge and how many
    triangle sides use that edge."""
    directed = _directed_edges(triangles)
    keys = directed.min(axis=1) * (int(triangles.max()) + 1) + directed.max(axis=1)  # one int64 per edge
    _, edge, counts = np.unique(keys, return_inverse=True, return_counts=True)
    edge = edge.ravel()
    return directed, edge, counts[edge]


def manifold_edge_pairs(triangles):
    """The triangle pairs across manifold edges (edges of exactly two triangles).

    Returns
    -------
    pairs : (m, 2) int array
        The two triangles of each manifold edge.
    same_direction : (m,) bool array
        Whether both traverse the edge the same way (an inconsistent, "flipped" edge).
    """
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(triangles) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=bool)
    return _pairs(*_edge_uses(triangles))


def _pairs(directed, edge, uses):
    """:func:`manifold_edge_pairs` from :func:`_edge_uses`."""
    order = np.argsort(edge, kind="stable")
    manifold = order[uses[order] == 2]
    first, second = manifold[0::2], manifold[1::2]
    pairs = np.column_stack([first // 3, second // 3])
    return pairs, directed[first, 0] == directed[second, 0]


def flipped_edges(triangles):
    """The number of manifold edges whose two triangles traverse them the same way."""
    return int(manifold_edge_pairs(triangles)[1].sum())


def _flip_parity(n, pairs, same_direction):
    """Per triangle, whether to flip it so that every tree edge of a breadth-first forest of the pieces is
    consistent; and the piece (its first triangle) each triangle belongs to."""
    adjacency = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, component = connected_components(adjacency, directed=False)
    starts = np.unique(component, return_index=True)[1]
    # a virtual node joined to the first triangle of every piece: one traversal covers them all
    root = n
    rows = np.concatenate([pairs[:, 0], np.full(len(starts), root)])
    cols = np.concatenate([pairs[:, 1], starts])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    order, predecessors = breadth_first_order(graph, root, directed=False, return_predecessors=True)
    order = order[1:].astype(np.int64)  # (SciPy gives int32: the pair keys below would overflow)
    parent = predecessors[order].astype(np.int64)
    # conflict of each tree edge (parent, child): look the pair up by its sorted key
    keys = np.minimum(pairs[:, 0], pairs[:, 1]) * (n + 1) + np.maximum(pairs[:, 0], pairs[:, 1])
    sorter = np.argsort(keys)
    tree = parent != root
    tree_keys = np.minimum(parent[tree], order[tree]) * (n + 1) + np.maximum(parent[tree], order[tree])
    conflict = np.zeros(len(order), dtype=bool)
    conflict[tree] = same_direction[sorter[np.searchsorted(keys, tree_keys, sorter=sorter)]]
    # parents come before children in a breadth-first order: one sequential pass
    flip = [False] * (n + 1)
    for child, up, c in zip(order.tolist(), parent.tolist(), conflict.tolist()):
        flip[child] = flip[up] ^ c  # the root's entry stays False
    return np.array(flip[:n], dtype=bool), component


def orient_pieces(vertices, triangles):
    """Triangles wound consistently per edge-manifold piece (module notes).

    Parameters
    ----------
    vertices : (V, 3) array_like
    triangles : (T, 3) array_like of int

    Returns
    -------
    (T, 3) int64 array
        ``triangles`` with some rows reversed; same order, same vertices. Pieces that cannot be oriented
        (a Möbius-like band) keep the best winding the traversal found.
    """
    vertices = np.asarray(vertices, dtype=float)
    triangles = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    n = len(triangles)
    if n == 0:
        return triangles
    uses = _edge_uses(triangles)
    flip, piece = _flip_parity(n, *_pairs(*uses))
    wound = np.where(flip[:, None], triangles[:, ::-1], triangles)
    # which pieces are closed: every edge of their triangles is a manifold edge
    open_triangle = np.any((uses[2] != 2).reshape(-1, 3), axis=1)
    labels, piece_index = np.unique(piece, return_inverse=True)
    is_open = np.zeros(len(labels), dtype=bool)
    np.logical_or.at(is_open, piece_index, open_triangle)
    corners = vertices[wound]
    volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2]))
    piece_volume = np.bincount(piece_index, weights=volume, minlength=len(labels))
    kept = np.bincount(piece_index, weights=(~flip).astype(float), minlength=len(labels))
    size = np.bincount(piece_index, minlength=len(labels))
    # closed: outward; open: the winding most of its triangles came with
    reverse = np.where(is_open, kept < 0.5 * size, piece_volume < 0)
    return np.ascontiguousarray(np.where(reverse[piece_index][:, None], wound[:, ::-1], wound))


def outward_hull(points):
    """Triangles ``(nt, 3)`` of the convex hull of ``points`` around the origin, oriented outward."""
    faces = ConvexHull(points).simplices.copy()
    corners = points[faces]
    inward = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) < 0
    faces[inward] = faces[inward][:, ::-1]
    return faces
