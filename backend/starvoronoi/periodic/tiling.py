"""The ``k x k x k`` block of a periodic shell with the bookkeeping a deformation or a colouring needs: per
block vertex its free vertex and lattice shift, per triangle its lower site and the block's cell it bounds."""

import numpy as np

from starvoronoi.geometry.orientation import orient_pieces


def tiling(shell, k):
    """The ``k x k x k`` block of a shell with, per block vertex, its free vertex and lattice shift.

    Returns
    -------
    vertices : (nv, 3) float array
    triangles : (nt, 3) int array
        Wound consistently per edge-manifold piece (:func:`~starvoronoi.geometry.orientation.orient_pieces`).
    sources : (nv,) int array
        Free vertex (index into ``shell.vertices``) each block vertex repeats.
    shifts : (nv, 3) int array
        ``vertices = shell.vertices[sources] + shell.size * shifts``; a deformation with gradient ``F``
        and free positions ``x`` puts block vertex ``v`` at ``x[sources[v]] + F size shifts[v]``.
    labels : (nt,) int array
        The lower of the two sites each triangle separates.
    cells : (nt,) int array
        The Voronoi cell of the block each triangle bounds (:func:`block_cells`).
    """
    vertices, triangles, sources = shell.tiled(k, return_sources=True)
    shifts = np.rint((vertices - shell.vertices[sources]) / shell.size).astype(np.int64)
    face_sites = np.tile(shell.face_sites, (k**3, 1))
    cells = block_cells(vertices[triangles].mean(axis=1), face_sites[:, 0], shell.cell.sites, shell.size)
    return vertices, orient_pieces(vertices, triangles), sources, shifts, face_sites.min(axis=1), cells


def block_cells(centroids, sites_of, sites, size):
    """An id per triangle of the Voronoi cell (a site and its lattice copy) it bounds on the side of its
    site ``sites_of``: the copy of that site nearest the triangle's centroid. Colouring by it tells the cells
    of a lattice apart (a BCC shell's walls all separate site 0 from site 1)."""
    copies = np.rint((centroids - sites[sites_of]) / size).astype(np.int64)
    return np.unique(np.column_stack([sites_of, copies]), axis=0, return_inverse=True)[1].ravel()
