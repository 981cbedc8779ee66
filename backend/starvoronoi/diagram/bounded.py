"""The bounded star-shaped Voronoi diagram: ``voronoi(sites, metrics, domain)``."""

import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import cached_property

import manifold3d
import numpy as np
from scipy.spatial import cKDTree

from starvoronoi import config
from starvoronoi.geometry.clusters import clusters_up_to_sign
from starvoronoi.geometry.domain import Domain
from starvoronoi.geometry.mesh_checks import as_point_array
from starvoronoi.geometry.metric import metrics_per_site

from . import _bounds, _cells, _faces
from ._definitions import key_starts, members_by_vertex, vertex_definitions, vertex_keys
from ._planes import plane_coefficients
from ._status import CellStatus
from ._threads import item_ranges, map_ranges, whole_run_ranges
from .assemble import FaceSoup, assemble
from .bsp import box_leaves, domain_leaves
from .defects import DiagramDefectWarning, surface_defects

VERTEX_TYPES = ("3B", "2B1M", "2B1V", "1B1M1V", "1B2V", "2M1V", "MM1V", "1M2V", "3V")
"""Vertex types of the paper's Table 1 (math.md §3), the codes of ``Diagram.vertex_types``."""

PLANE_BOUNDARY, PLANE_SEPARATOR, PLANE_BISECTOR = 0, 1, 2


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


def _cone_tables(metrics):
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


@dataclass
class PlaneIds:
    """The integer naming of every closed-form plane (see ``_cells``); ``plane_kind``/``coefficients``
    turn ids back into planes."""

    n_boundary: int
    n_separators: int
    n_cones: int

    def kind(self, ids):
        ids = np.asarray(ids)
        return np.where(ids < self.n_boundary, PLANE_BOUNDARY,
                        np.where(ids < self.n_boundary + self.n_separators, PLANE_SEPARATOR, PLANE_BISECTOR))

    def separator(self, ids):
        return np.asarray(ids) - self.n_boundary

    def bisector_cones(self, ids):
        local = np.asarray(ids) - self.n_boundary - self.n_separators
        return local // self.n_cones, local % self.n_cones


@dataclass
class Diagram:
    """A bounded star-shaped Voronoi diagram (api.md).

    Attributes
    ----------
    vertices : (nv, 3) float64
        Voronoi vertices, each stored once.
    interfaces : (ni, 3) int64
        Triangles covering the faces between two cells.
    interface_sites : (ni, 2) int64
        ``(i, j)``: the triangle separates cell ``i`` from ``j``; its normal points from ``i`` into ``j``.
    interface_cones : (ni, 2) int64
        The metric face of site ``i`` and of site ``j`` whose cones hold the triangle (the bisector piece).
    boundary : (nb, 3) int64
        Triangles covering the domain boundary, normal pointing out of the domain.
    boundary_sites : (nb,) int64
        The cell each boundary triangle belongs to.
    vertex_planes : (nv, 3) int64
        Ids of three independent closed-form planes through each vertex (its definition; see ``planes``);
        -1 where no recorded triple holds the vertex (not expected; tests check it never happens).
    vertex_types : (nv,) int64
        Index into ``VERTEX_TYPES`` (the paper's Table 1), or -1 for a vertex of no listed type.
    """

    vertices: np.ndarray
    interfaces: np.ndarray
    interface_sites: np.ndarray
    interface_cones: np.ndarray
    boundary: np.ndarray
    boundary_sites: np.ndarray
    vertex_planes: np.ndarray
    vertex_types: np.ndarray
    sites: np.ndarray
    metrics: list
    domain: Domain
    planes: "PlaneTable" = field(repr=False)

    def cell_surface(self, i):
        """Closed, outward-oriented triangles of cell ``i`` (interfaces flipped where ``i`` is second)."""
        first = self.interfaces[self.interface_sites[:, 0] == i]
        second = self.interfaces[self.interface_sites[:, 1] == i][:, ::-1]
        return np.vstack([first, second, self.boundary[self.boundary_sites == i]])

    def save(self, path):
        """Write the diagram to ``.obj``, ``.ply`` or ``.stl``.

        Every cell's closed surface is written as its own labelled part (an OBJ group ``cell_<i>``, the PLY
        face property ``cell``); STL has no labels. Interface triangles therefore appear once per cell.
        """
        from starvoronoi.io import write_mesh

        tris, labels = [], []
        for i in range(len(self.sites)):
            surface = self.cell_surface(i)
            tris.append(surface)
            labels.append(np.full(len(surface), i, dtype=np.int64))
        write_mesh(path, self.vertices, np.vstack(tris), np.concatenate(labels))

    def jacobian(self):
        """Sparse ``(3 nv, 3 n + sum_i 3 V_i)`` d(vertices)/d(sites, metric vertices) (api.md; ``jacobian.py``)."""
        from .jacobian import jacobian

        return jacobian(self)

    def domain_jacobian(self):
        """Sparse ``(3 nv, 3 D)`` d(vertices)/d(domain vertices) (``jacobian.domain_jacobian``): each
        vertex follows the plane of the domain triangle it lies in, as for a domain built with
        ``coplanar_tolerance=0`` (moves smaller than the tolerance would otherwise be flattened away)."""
        from .jacobian import domain_jacobian

        return domain_jacobian(self)

    def parameter_jacobian(self, base_metrics, euler, radii=None):
        """Sparse ``(3 nv, 6 n + sum_i V_i)`` d(vertices)/d(sites, Euler angles, radii) for metrics
        ``base_i.with_radii(radii_i).rotated(euler_i)`` (``jacobian.parameter_jacobian``)."""
        from .jacobian import parameter_jacobian

        return parameter_jacobian(self, base_metrics, euler, radii)


@dataclass
class PlaneTable:
    """Closed-form planes ``n . x + b = 0`` from their ids and the diagram's inputs."""

    ids: PlaneIds
    cones: ConeTables
    sites: np.ndarray
    box_normal: np.ndarray
    box_offset: np.ndarray
    domain_normal: np.ndarray
    domain_offset: np.ndarray
    scale: float

    def coefficients(self, plane_ids):
        """``(normals (m, 3), offsets (m,))`` of the planes ``plane_ids`` (not normalised)."""
        return plane_coefficients(np.ascontiguousarray(plane_ids, dtype=np.int64).ravel(), self.kernel_tables)

    @cached_property
    def kernel_tables(self):
        """The plane tables as the Numba kernels take them (see ``_planes``); built once per table."""
        cone, slot = _separator_cone(self.cones)
        return (self.ids.n_boundary, self.ids.n_separators, self.ids.n_cones, self.box_normal, self.box_offset,
                self.domain_normal.reshape(-1, 3), self.domain_offset.ravel(), cone, slot, self.cones.sep_normal,
                self.cones.sep_site, self.cones.grad, self.cones.cone_site, self.sites)


def _separator_cone(cones):
    """For each separator, one (cone, edge slot) that has it."""
    flat = cones.sep_id.ravel()
    order = np.argsort(flat, kind="stable")
    first = order[np.searchsorted(flat[order], np.arange(cones.sep_site.shape[0]))]
    return first // 3, first % 3


def _validate(sites, metrics, domain):
    sites = as_point_array(sites, "sites")
    metrics = metrics_per_site(metrics, len(sites))
    if not isinstance(domain, Domain):
        raise ValueError(f"domain must be a starvoronoi.Box or Domain, got {type(domain).__name__}")
    lo, hi = domain.bounds
    scale = float(np.linalg.norm(hi - lo))
    tol = config.WELD_TOLERANCE * scale
    # outside the bounding box is outside: tested first, as distances to sites far beyond it can overflow
    inside = np.all((sites >= lo) & (sites <= hi), axis=1)
    if np.all(inside):
        gap = domain.distance_to_boundary(sites)
        if np.any(gap <= tol * 10):
            k = int(np.flatnonzero(gap <= tol * 10)[0])
            raise ValueError(f"site {k} at {sites[k].tolist()} lies on the domain boundary")
        inside = domain.contains(sites)
    if not np.all(inside):
        k = int(np.flatnonzero(~inside)[0])
        raise ValueError(f"site {k} at {sites[k].tolist()} lies outside the domain")
    pairs = cKDTree(sites).query_pairs(tol * 10, output_type="ndarray")
    if len(pairs):
        a, b = pairs[0]
        raise ValueError(f"sites {a} and {b} coincide (closer than {tol * 10:.3g})")
    return np.ascontiguousarray(sites), metrics, scale


def voronoi(sites, metrics, domain):
    """The star-shaped Voronoi diagram of ``sites`` inside ``domain``.

    Parameters
    ----------
    sites : (n, 3) array_like
        Site positions strictly inside the domain (length units).
    metrics : Metric or sequence of n Metric
        One metric polyhedron for all sites, or one per site (in the site's frame, not translated).
    domain : Box or Domain
        The bounded region; convex or not.

    Returns
    -------
    Diagram

    Raises
    ------
    ValueError
        For sites outside the domain or on its boundary, coincident sites, NaN/inf, wrong shapes or counts.

    Warns
    -----
    DiagramDefectWarning
        If a cell surface came out open, or a triangle repeated or flat (sites near, but not at, a degenerate
        configuration; see ``diagram.defects``).
    """
    sites, metrics, scale = _validate(sites, metrics, domain)
    user_sites, user_domain = sites, domain
    # built near the origin: coordinates far from it (a domain at 1e4 x its size) would carry the offset's
    # rounding (1e-12 x size there), close to the clip tolerance; moved back at the end
    centre = _frame_origin(*domain.bounds)
    sites, domain = sites - centre, domain.translated(-centre)
    tol = config.CLIP_TOLERANCE * scale
    weld_tol = config.VERTEX_WELD_TOLERANCE * scale
    cones = _cone_tables(metrics)
    lo, hi = domain.bounds
    if domain.is_box:
        bbox_lo, bbox_hi = lo.astype(float), hi.astype(float)
        leaves = box_leaves(bbox_lo, bbox_hi)
        n_boundary = 6
        domain_normal = np.zeros((0, 3))
        domain_offset = np.zeros(0)
    else:
        margin = 0.05 * (hi - lo) + scale * 1e-3
        bbox_lo, bbox_hi = lo - margin, hi + margin
        n_boundary = 6 + len(domain.plane_normals)
        leaves = domain_leaves(domain, bbox_lo, bbox_hi, 6, tol)
        domain_normal = domain.plane_normals
        domain_offset = domain.plane_offsets
    box = box_leaves(bbox_lo, bbox_hi)
    ids = PlaneIds(n_boundary, len(cones.sep_site), int(cones.cone_offset[-1]))
    planes = PlaneTable(ids, cones, sites, box.normal, box.offset, domain_normal, domain_offset, scale)

    soup = _build_cells(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, planes, tol)
    protected_fn = _protect_boundary_cone_changes(soup, ids, cones)
    result = assemble(soup, weld_tol, protected_fn, _triangulate)
    d = _diagram(result, soup, sites, metrics, domain, planes, cones, weld_tol)
    problems = surface_defects(d.vertices, d.interfaces, d.interface_sites, d.boundary, d.boundary_sites)
    if problems:
        warnings.warn(DiagramDefectWarning(
            f"the diagram has {', '.join(problems)}: the input lies within about 1e-6 of the domain size of a "
            "degenerate configuration (sites near a lattice or near one another, domain triangles nearly "
            "coplanar), which is resolved only when exact or from about 1e-5 apart; for sites near a "
            "lattice, starvoronoi.snap_sites(sites, domain) moves them onto one; nearly flat domain faces are "
            "made flat up to Domain(..., coplanar_tolerance=1e-6 of its size): raise it for a rougher mesh"),
            stacklevel=2)
    return _moved_back(d, centre, user_sites, user_domain)


def _frame_origin(lo, hi):
    """A point near the centre of the box ``[lo, hi]`` by which every point of the box moves exactly.

    Per axis: 0 unless the box is farther than 4x its extent ``E`` from the origin; then the centre
    rounded to a multiple of the power of two ``2^e >= E``. Points ``x`` of the box then satisfy
    ``|x - c| <= 1.5 E <= |c| / 2``, so ``x - c`` is exact (Sterbenz): exact ties between sites survive.
    """
    extent = float(np.max(hi - lo))
    unit = 2.0 ** np.ceil(np.log2(extent))
    centre = 0.5 * (lo + hi)
    return np.where(np.abs(centre) >= 4.0 * extent, np.round(centre / unit) * unit, 0.0)


def _moved_back(d, centre, sites, domain):
    """Diagram ``d``, built about ``centre``, in the caller's frame (its own sites and domain)."""
    p = d.planes
    mesh_planes = len(p.domain_offset) > 0
    planes = PlaneTable(p.ids, p.cones, sites, p.box_normal, p.box_offset - p.box_normal @ centre,
                        domain.plane_normals if mesh_planes else p.domain_normal,
                        domain.plane_offsets if mesh_planes else p.domain_offset, p.scale)
    return replace(d, vertices=d.vertices + centre, sites=sites, domain=domain, planes=planes)


def _build_cells(sites, cones, ids, leaves, bbox_lo, bbox_hi, domain, planes, tol):
    """Pieces of every cell, their faces matched into labelled interface and boundary polygons."""
    rmax_all = float(cones.site_rmax.max())
    max_cones = int(np.diff(cones.cone_offset).max())
    bbox_ids = np.arange(6, dtype=np.int64)
    grid = _site_grid(sites, bbox_lo, bbox_hi)
    refine = config.CAP_GRID_REFINEMENT
    upper, nearest = _certificate_grid(sites, cones, grid, refine)
    upper_max = float(upper.max())

    def pieces_of(i, caps):
        return _cells.cell_pieces(
            i, sites, cones.site_convex, cones.cone_offset, cones.grad, cones.sep_normal, cones.sep_id,
            cones.site_rmax, rmax_all, *grid, bbox_lo, bbox_hi, bbox_ids, ids.n_boundary, ids.n_separators,
            ids.n_cones, max_cones, tol, config.MAX_PIECES_PER_CELL, caps)

    def cell_faces(i):
        caps = _bounds.cone_caps(i, sites, cones.cone_offset, cones.grad, cones.site_convex, cones.site_rmax,
                                 *grid[:3], refine, upper, nearest, upper_max, config.MAX_CAP_BOXES)
        pieces, piece_cone, status = pieces_of(i, caps)
        if status == CellStatus.CAP_TOUCHED:  # a cap was touched: it did not bound the cell after all (rounding); build it whole
            pieces, piece_cone, status = pieces_of(i, np.full(len(caps), np.inf))
        if status == CellStatus.INCONSISTENT:
            raise ValueError(f"cell {i}: a clip was numerically inconsistent (near-degenerate input)")
        if status == CellStatus.TOO_MANY_PIECES:
            raise ValueError(f"cell {i} needs more than {config.MAX_PIECES_PER_CELL} convex pieces")
        if not domain.is_box:
            pieces, piece_cone = _cells.clip_to_leaves(pieces, piece_cone, leaves.start, leaves.normal,
                                                       leaves.offset, leaves.plane_id, leaves.lo, leaves.hi,
                                                       tol)
        records = _faces.piece_faces(pieces, piece_cone, tol)
        start, pts, _, _, face_plane, _, normal = records
        internal = _faces.covered_faces(start, pts, face_plane, normal, tol)
        return _faces.select_faces(*records, ~internal) + (i,)

    # cells are independent and the kernels release the GIL: one thread per core
    with ThreadPoolExecutor(max_workers=max(1, min(len(sites), os.cpu_count() or 1))) as pool:
        # in the site grid's order, so that everything built from the faces is numbered cell by
        # neighbouring cell (memory locality for the global passes, which matters from thousands of sites)
        faces = list(pool.map(cell_faces, grid[4]))
    faces.append(_domain_faces(domain, ids) + (-1,))
    start, pts, vpl, epl, face_plane, face_cone, normal = _concatenate_records([f[:7] for f in faces], 3)
    face_cell = np.repeat([f[7] for f in faces], [len(f[4]) for f in faces]).astype(np.int64)
    cluster, sign = _plane_clusters(planes, face_plane, normal, tol)
    # planes are matched independently: the clusters in ranges, one per thread
    order = np.argsort(cluster, kind="stable").astype(np.int64)
    tables = planes.kernel_tables

    def match(first, last):
        return _faces.match_faces(start, pts, vpl, epl, face_plane, face_cone, face_cell, normal, cluster,
                                  sign, order, first, last, tol, tables)

    parts = map_ranges(match, whole_run_ranges(cluster[order], 10_000))
    poly_start, poly_pts, poly_vpl, labels = _concatenate_records(parts, 2)
    # (kind, cell, other, cone, other_cone, plane) -> FaceSoup's (kind, other, cone, other_cone, plane)
    soup = FaceSoup(poly_pts, poly_vpl, poly_start, np.arange(len(poly_pts), dtype=np.int64),
                    labels[:, [0, 2, 3, 4, 5]].copy(), labels[:, 1].copy())
    soup.vertex_cell = np.repeat(labels[:, 1], np.diff(poly_start))
    return soup


def _certificate_grid(sites, cones, grid, refine):
    """``(upper, nearest)`` of ``_bounds.certificate_grid`` over the whole fine grid, in slabs, one per thread."""
    dims = grid[2] * refine
    upper = np.empty(int(np.prod(dims)))
    nearest = np.empty(len(upper), dtype=np.int64)

    def fill(first, last):
        _bounds.certificate_grid(sites, cones.cone_offset, cones.grad, cones.site_convex, cones.site_rmax,
                                 cones.site_gmax, *grid, refine, first, last, upper, nearest)

    map_ranges(fill, item_ranges(dims[0], 8))
    return upper, nearest


def _site_grid(sites, lo, hi):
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


def _concatenate_records(parts, n_row_columns):
    """One ``(start, *columns)`` from parts ``(start, *columns)`` of polygon records: ``start`` the first row
    of each polygon (and the end), then ``n_row_columns`` arrays with a row per polygon vertex and the rest
    with one per polygon. Copied into preallocated arrays by ranges of parts in parallel (the copies release
    the GIL; at thousands of sites this is hundreds of megabytes)."""
    rows = np.cumsum([0] + [len(p[1]) for p in parts])
    items = np.cumsum([0] + [len(p[0]) - 1 for p in parts])
    start = np.empty(items[-1] + 1, dtype=np.int64)
    start[-1] = rows[-1]
    columns = [np.empty((rows[-1] if c < n_row_columns else items[-1],) + parts[0][c + 1].shape[1:],
                        dtype=np.result_type(*[part[c + 1] for part in parts])) for c in range(len(parts[0]) - 1)]

    def fill(first, last):
        for k in range(first, last):
            part = parts[k]
            start[items[k]:items[k + 1]] = part[0][:-1] + rows[k]
            for c, column in enumerate(columns):
                lo, hi = (rows[k], rows[k + 1]) if c < n_row_columns else (items[k], items[k + 1])
                column[lo:hi] = part[c + 1]

    map_ranges(fill, item_ranges(len(parts), 100))
    return (start, *columns)


def _box_faces(lo, hi):
    """The six faces of the box ``[lo, hi]`` as face records (plane ids 0..5: -x, +x, -y, +y, -z, +z).

    Whole quads, not the Box's triangles: a cut along a face diagonal would put vertices on a line that no
    plane of the construction defines (their plane triple would repeat the face's plane).
    """
    corner = np.array([[hi[0] if v & 1 else lo[0], hi[1] if v & 2 else lo[1], hi[2] if v & 4 else lo[2]]
                       for v in range(8)], dtype=float)
    corner_planes = np.array([[1 if v & 1 else 0, 3 if v & 2 else 2, 5 if v & 4 else 4] for v in range(8)],
                             dtype=np.int64)
    # loops counter-clockwise seen from outside, in plane order
    loops = np.array([[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]])
    plane = np.arange(6, dtype=np.int64)
    # the plane across each edge: the one other face through both of its corners
    epl = np.array([[np.setdiff1d(np.intersect1d(corner_planes[u], corner_planes[w]), [f])[0]
                     for u, w in zip(loop, np.roll(loop, -1))] for f, loop in enumerate(loops)],
                   dtype=np.int64).ravel()
    normal = np.zeros((6, 3))
    normal[plane, plane // 2] = np.where(plane % 2 == 1, 1.0, -1.0)
    start = np.arange(0, 25, 4, dtype=np.int64)
    return (start, corner[loops.ravel()], corner_planes[loops.ravel()], epl, plane,
            np.full(6, -1, dtype=np.int64), normal)


def _domain_faces(domain, ids):
    """The domain's faces as face records (plane ids as the construction names them)."""
    if domain.is_box:
        lo, hi = domain.bounds
        return _box_faces(lo, hi)
    tri = domain.faces
    corners = domain.vertices[tri]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    plane = (6 + domain.face_plane).astype(np.int64)
    # the plane across each triangle edge, and three planes through each domain vertex
    edge_key = {}
    for t, (a, b, c) in enumerate(tri):
        for u, v in ((a, b), (b, c), (c, a)):
            edge_key[(u, v)] = t
    epl = np.array([[plane[edge_key[(v, u)]] for u, v in ((a, b), (b, c), (c, a))] for a, b, c in tri],
                   dtype=np.int64).ravel()
    vertex_planes = [[] for _ in range(len(domain.vertices))]
    for t, corner in enumerate(tri):
        for v in corner:
            if plane[t] not in vertex_planes[v]:
                vertex_planes[v].append(plane[t])
    vp = np.array([(p + p + p)[:3] for p in vertex_planes], dtype=np.int64)
    vpl = vp[tri.ravel()]
    start = np.arange(0, 3 * len(tri) + 1, 3, dtype=np.int64)
    return (start, corners.reshape(-1, 3).copy(), vpl, epl, plane, np.full(len(tri), -1, dtype=np.int64),
            normal)


def box_face_planes(box):
    """Plane id (0..5: -x, +x, -y, +y, -z, +z) of each triangle of a ``Box``."""
    corners = box.vertices[box.faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    axis = np.argmax(np.abs(normal), axis=1)
    return (2 * axis + (normal[np.arange(len(normal)), axis] > 0)).astype(np.int64)


def _plane_clusters(planes, face_plane, normal, tol):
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
    same = 0.1 * config.CLIP_TOLERANCE
    cluster = clusters_up_to_sign(coeff, same)
    representative = np.zeros(cluster.max() + 1, dtype=np.int64)
    representative[cluster[::-1]] = np.arange(len(uniq))[::-1]
    reference = n[representative[cluster]]
    face_reference = reference[inverse.ravel()]
    sign = np.where(np.einsum("ij,ij->i", normal, face_reference) > 0, 1, -1).astype(np.int64)
    return cluster[inverse.ravel()].astype(np.int64), sign


def _protect_boundary_cone_changes(soup, ids, cones):
    """Mark welded vertices where the owner's cone changes along a domain edge (type 2B1M).

    Such a point lies on a straight domain edge, so simplification would drop it, but it is a vertex of the
    diagram: the edge's labels change there.
    """
    vp = soup.vertex_planes
    kind = ids.kind(vp)
    n_b = (kind == PLANE_BOUNDARY).sum(axis=1)
    distinct_b = (vp[:, 0] != vp[:, 1]) | (kind[:, 0] != PLANE_BOUNDARY) | (kind[:, 1] != PLANE_BOUNDARY)
    sep_slot = np.argmax(kind == PLANE_SEPARATOR, axis=1)
    sep_plane = vp[np.arange(len(vp)), sep_slot]
    has_sep = (kind == PLANE_SEPARATOR).sum(axis=1) == 1
    own = np.zeros(len(vp), dtype=bool)
    own[has_sep] = cones.sep_site[ids.separator(sep_plane[has_sep])] == soup.vertex_cell[has_sep]
    member_flag = (n_b == 2) & distinct_b & has_sep & own

    def protected(rep, n_welded):
        flag = np.zeros(n_welded, dtype=bool)
        flag[rep[member_flag]] = True
        return flag

    return protected


def _triangulate(loops2d):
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


def _diagram(result, soup, sites, metrics, domain, planes, cones, weld_tol):
    tri = result.group_triangles
    groups = result.triangle_group
    labels = result.group_labels[groups]  # (kind, other, cone_i, cone_other, plane)
    cell = result.group_cell[groups]
    seen = np.zeros(len(result.vertices), dtype=bool)
    seen[tri.ravel()] = True
    used = np.flatnonzero(seen)
    renumber = -np.ones(len(result.vertices), dtype=np.int64)
    renumber[used] = np.arange(len(used))
    tri = renumber[tri]
    is_interface = labels[:, 0] == _faces.KIND_INTERFACE
    interfaces = tri[is_interface]
    interface_sites = np.column_stack([cell[is_interface], labels[is_interface, 1]])
    interface_cones = np.column_stack([cones.cone_face[labels[is_interface, 2]],
                                       cones.cone_face[labels[is_interface, 3]]])
    boundary = tri[~is_interface]
    boundary_sites = cell[~is_interface]
    boundary_planes = labels[~is_interface, 4]

    incidence = _vertex_incidence(len(used), interfaces, interface_sites, interface_cones, boundary,
                                  boundary_sites, boundary_planes, cones)
    vertex_planes, vertices = _vertex_definitions(result, used, soup, planes, incidence, weld_tol)
    vertex_types = _vertex_types(len(used), incidence)
    return Diagram(vertices=vertices, interfaces=interfaces, interface_sites=interface_sites,
                   interface_cones=interface_cones, boundary=boundary, boundary_sites=boundary_sites,
                   vertex_planes=vertex_planes, vertex_types=vertex_types, sites=sites, metrics=metrics,
                   domain=domain, planes=planes)


@dataclass
class _Incidence:
    """What meets at each vertex, as sorted unique (vertex, item) key arrays."""

    site_keys: np.ndarray  # vertex * n_sites + site
    cone_keys: np.ndarray  # vertex * n_cones + global cone
    boundary_keys: np.ndarray  # vertex * n_boundary + boundary plane
    n_sites: int
    n_cones: int
    n_boundary: int
    cone_site: np.ndarray  # global cone -> its site


def _vertex_incidence(nv, interfaces, interface_sites, interface_cones, boundary, boundary_sites,
                      boundary_planes, cones):
    n_sites = len(cones.cone_offset) - 1
    n_cones = int(cones.cone_offset[-1])
    n_boundary = int(boundary_planes.max()) + 1 if len(boundary_planes) else 1
    v_i = interfaces.ravel()
    s_a = np.repeat(interface_sites[:, 0], 3)
    s_b = np.repeat(interface_sites[:, 1], 3)
    c_a = cones.cone_offset[s_a] + np.repeat(interface_cones[:, 0], 3)
    c_b = cones.cone_offset[s_b] + np.repeat(interface_cones[:, 1], 3)
    v_b = boundary.ravel()
    s_c = np.repeat(boundary_sites, 3)
    p_b = np.repeat(boundary_planes, 3)
    site_keys = vertex_keys(np.concatenate([v_i, v_i, v_b]), np.concatenate([s_a, s_b, s_c]), n_sites, nv)
    cone_keys = vertex_keys(np.concatenate([v_i, v_i]), np.concatenate([c_a, c_b]), n_cones, nv)
    boundary_keys = vertex_keys(v_b, p_b, n_boundary, nv)
    return _Incidence(site_keys, cone_keys, boundary_keys, n_sites, n_cones, n_boundary, cones.cone_site)


def _vertex_types(nv, inc):
    """Table 1 type of each vertex from the boundary planes, sites and cones that meet there."""
    b = np.bincount(inc.boundary_keys // inc.n_boundary, minlength=nv)
    s = np.bincount(inc.site_keys // inc.n_sites, minlength=nv)
    # cones of each site around each vertex: the most and the fewest over the vertex's sites
    cone_v = inc.cone_keys // inc.n_cones
    pair = cone_v * inc.n_sites + inc.cone_site[inc.cone_keys % inc.n_cones]
    uniq, counts = np.unique(pair, return_counts=True)
    max_cones = np.zeros(nv, dtype=np.int64)
    min_cones = np.full(nv, np.iinfo(np.int64).max, dtype=np.int64)
    np.maximum.at(max_cones, uniq // inc.n_sites, counts)
    np.minimum.at(min_cones, uniq // inc.n_sites, counts)
    types = np.full(nv, -1, dtype=np.int64)
    code = {name: k for k, name in enumerate(VERTEX_TYPES)}
    types[b >= 3] = code["3B"]
    types[(b == 2) & (s >= 2)] = code["2B1V"]
    types[(b == 2) & (s == 1)] = code["2B1M"]
    types[(b == 1) & (s >= 3)] = code["1B2V"]
    types[(b == 1) & (s == 2)] = code["1B1M1V"]
    interior = b == 0
    types[interior & (s >= 4)] = code["3V"]
    types[interior & (s == 3)] = code["1M2V"]
    two = interior & (s == 2)
    types[two & (max_cones >= 3)] = code["2M1V"]
    types[two & (max_cones == 2) & (min_cones == 2)] = code["MM1V"]
    return types


def _vertex_definitions(result, used, soup, planes, inc, weld_tol):
    """Three independent planes per vertex and the vertex recomputed from them (``_definitions``): every
    soup point welded into a used vertex is a member of that vertex. Ranges of vertices run in parallel."""
    position = -np.ones(len(result.vertices), dtype=np.int64)
    position[used] = np.arange(len(used))
    member_vertex = position[result.representative]
    members = np.flatnonzero(member_vertex >= 0)
    nv = len(used)
    first, by_vertex = members_by_vertex(member_vertex[members], nv)
    triples = np.ascontiguousarray(soup.vertex_planes[members])
    welded = np.ascontiguousarray(result.vertices[used])
    keys = (inc.site_keys, key_starts(inc.site_keys, inc.n_sites, nv), inc.cone_keys,
            key_starts(inc.cone_keys, inc.n_cones, nv), inc.boundary_keys,
            key_starts(inc.boundary_keys, inc.n_boundary, nv))
    vertex_planes = np.empty((nv, 3), dtype=np.int64)
    vertices = np.empty((nv, 3))

    def define(first_vertex, last_vertex):
        vertex_definitions(first, by_vertex, triples, welded, planes.kernel_tables, *keys, inc.n_sites,
                           inc.n_cones, inc.n_boundary, float(weld_tol), first_vertex, last_vertex,
                           vertex_planes, vertices)

    map_ranges(define, item_ranges(nv, 20_000))
    return vertex_planes, vertices
