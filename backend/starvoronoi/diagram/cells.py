"""The cells, cut into convex pieces, and their surface faces matched into labelled polygons (a ``FaceSoup``).

Each cell is built on its own (``_bounds`` caps its cones, ``_cells`` cuts it into convex pieces, ``_faces``
keeps the piece faces that its other pieces do not cover), cells one thread per core; then the faces of all
cells and the domain are matched plane by plane (``_faces.match_faces``), ranges of planes in parallel.
"""

import numpy as np

from starvoronoi import config
from starvoronoi.geometry.clusters import clusters_up_to_sign

from . import _bounds, _cells, _faces
from ._status import CellStatus
from ._threads import item_ranges, map_items, map_ranges, whole_run_ranges
from .assemble import FaceSoup
from .face_records import FaceRecords, concatenate_polygons, domain_faces


def build_cells(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, planes, tol):
    """Pieces of every cell, their faces matched into labelled interface and boundary polygons.

    Each stage's input is freed before the next stage's output is copied together: at thousands of sites
    these intermediates are tens of kilobytes per site each, and they set the peak memory.
    """
    faces, face_cell = _surface_records(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, tol)
    parts = _match_ranges(faces, face_cell, planes, tol)
    del faces, face_cell
    poly_start, poly_pts, poly_vpl, labels = concatenate_polygons(parts, 2)
    del parts
    # (kind, cell, other, cone, other_cone, plane) -> FaceSoup's (kind, other, cone, other_cone, plane)
    return FaceSoup(poly_pts, poly_vpl, poly_start, np.arange(len(poly_pts), dtype=np.int64),
                    labels[:, [0, 2, 3, 4, 5]].copy(), labels[:, 1].copy(),
                    np.repeat(labels[:, 1], np.diff(poly_start)))


def _surface_records(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, tol):
    """The surface faces of every cell and the domain's faces as one ``FaceRecords``, and each face's cell
    (-1 for the domain); the cells' own records are freed on return."""
    grid = site_grid(sites, bbox_lo, bbox_hi)
    surface = _cell_surface_faces(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, grid, tol)
    # in the site grid's order, so that everything built from the faces is numbered cell by
    # neighbouring cell (memory locality for the global passes, which matters from thousands of sites)
    faces = map_items(surface, grid[4])
    cells = list(grid[4]) + [-1]
    faces.append(domain_faces(domain))
    face_cell = np.repeat(cells, [len(f) for f in faces]).astype(np.int64)
    return FaceRecords.concatenate(faces), face_cell


def _cell_surface_faces(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, grid, tol):
    """``surface(i)``: the face records of cell ``i``'s surface (its pieces' faces that no other piece of
    the cell covers), clipped to the domain's leaves for a domain that is not a box."""
    rmax_all = float(cones.site_rmax.max())
    max_cones = int(np.diff(cones.cone_offset).max())
    bbox_ids = np.arange(6, dtype=np.int64)
    refine = config.CAP_GRID_REFINEMENT
    upper, nearest = certificate_grid(sites, cones, grid, refine)
    upper_max = float(upper.max())

    def pieces_of(i, caps):
        return _cells.cell_pieces(
            i, sites, cones.site_convex, cones.cone_offset, cones.grad, cones.sep_normal, cones.sep_id,
            cones.site_rmax, rmax_all, *grid, bbox_lo, bbox_hi, bbox_ids, ids.n_boundary, ids.n_separators,
            ids.n_cones, max_cones, tol, config.MAX_PIECES_PER_CELL, caps)

    def surface(i):
        caps = _bounds.cone_caps(i, sites, cones.cone_offset, cones.grad, cones.site_convex, cones.site_rmax,
                                 *grid[:3], refine, upper, nearest, upper_max, config.MAX_CAP_BOXES)
        pieces, n_pieces, status = pieces_of(i, caps)
        if status == CellStatus.CAP_TOUCHED:  # a cap was touched: it did not bound the cell after all (rounding); build it whole
            pieces, n_pieces, status = pieces_of(i, np.full(len(caps), np.inf))
        if status == CellStatus.INCONSISTENT:
            raise ValueError(f"cell {i}: a clip was numerically inconsistent (near-degenerate input)")
        if status == CellStatus.TOO_MANY_PIECES:
            raise ValueError(f"cell {i} needs more than {config.MAX_PIECES_PER_CELL} convex pieces")
        if not domain.is_box:
            pieces, n_pieces = _cells.clip_to_leaves(pieces, n_pieces, leaves.start, leaves.normal,
                                                     leaves.offset, leaves.plane_id, leaves.lo, leaves.hi, tol)
        records = FaceRecords(*_faces.piece_faces(pieces, n_pieces, tol))
        internal = _faces.covered_faces(records.start, records.points, records.plane, records.normal, tol)
        return FaceRecords(*_faces.select_faces(*records.arrays(), ~internal))

    return surface


def _match_ranges(faces, face_cell, planes, tol):
    """The labelled polygons where faces of different cells (interfaces) or a cell and the domain (boundary)
    overlap, as a list of ``(poly_start, poly_pts, poly_vpl, labels)`` parts, one per range of planes:
    ``faces`` the surface faces of every cell and the domain's faces, ``face_cell`` each face's cell (-1 for
    the domain)."""
    cluster, sign = plane_clusters(planes, faces.plane, faces.normal)
    # planes are matched independently: the clusters in ranges, one per thread
    order = np.argsort(cluster, kind="stable").astype(np.int64)
    tables = planes.kernel_tables

    def match(first, last):
        return _faces.match_faces(faces.start, faces.points, faces.vertex_planes, faces.edge_planes, faces.plane,
                                  faces.cone, face_cell, faces.normal, cluster, sign, order, first, last, tol,
                                  tables)

    return map_ranges(match, whole_run_ranges(cluster[order], 10_000))


def plane_clusters(planes, face_plane, normal):
    """Geometric plane of each face (planes with different ids can coincide) and its orientation sign.

    Plane ids are clustered by their closed-form coefficients, not by the faces' vertices, so that small
    faces are put on the right plane.
    """
    uniq, inverse = np.unique(face_plane, return_inverse=True)
    n, b = planes.coefficients(uniq)
    length = np.linalg.norm(n, axis=1)
    n = n / length[:, None]
    b = b / length
    coeff = np.column_stack([n, b / planes.scale])
    # Distinct ids name the same plane only through exact geometric coincidence (lattices), so a tolerance
    # well below the clipping tolerance suffices; a looser one would merge a sliver piece's two faces.
    same = 0.1 * config.CLIP_BAND_REL_DIAGONAL
    cluster = clusters_up_to_sign(coeff, same)
    representative = np.zeros(cluster.max() + 1, dtype=np.int64)
    representative[cluster[::-1]] = np.arange(len(uniq))[::-1]
    reference = n[representative[cluster]]
    face_reference = reference[inverse.ravel()]
    sign = np.where(np.einsum("ij,ij->i", normal, face_reference) > 0, 1, -1).astype(np.int64)
    return cluster[inverse.ravel()].astype(np.int64), sign


def certificate_grid(sites, cones, grid, refine):
    """``(upper, nearest)`` of ``_bounds.certificate_grid`` over the whole fine grid, in slabs, one per thread."""
    dims = grid[2] * refine
    upper = np.empty(int(np.prod(dims)))
    nearest = np.empty(len(upper), dtype=np.int64)

    def fill(first, last):
        _bounds.certificate_grid(sites, cones.cone_offset, cones.grad, cones.site_convex, cones.site_rmax,
                                 cones.site_gmax, *grid, refine, first, last, upper, nearest)

    map_ranges(fill, item_ranges(dims[0], 8))
    return upper, nearest


def site_grid(sites, lo, hi):
    """Sites bucketed in a uniform grid of about ``config.SITES_PER_GRID_CELL`` sites per cell:
    ``(origin, spacing, dims, cell_start, cell_sites)``."""
    extent = np.maximum(hi - lo, 1e-300)
    spacing = float(np.cbrt(np.prod(extent) * config.SITES_PER_GRID_CELL / len(sites)))
    dims = np.maximum(1, np.ceil(extent / spacing).astype(np.int64))
    cell = np.clip(((sites - lo) / spacing).astype(np.int64), 0, dims - 1)
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable").astype(np.int64)
    start = np.searchsorted(key[order], np.arange(np.prod(dims) + 1)).astype(np.int64)
    return lo.astype(float), spacing, dims, start, order
