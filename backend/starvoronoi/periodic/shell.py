"""The metamaterial shell of a unit cell: its periodic, conforming triangle mesh (paper §3.3–3.4).

Built by :meth:`UnitCell.shell_mesh`, with ``δ = merge_tolerance`` (default :data:`MERGE_TOLERANCE`):

1. the tiled diagram's interfaces are cut to the closed cell exactly (:mod:`._clip`);
2. points on opposite cell faces become periodic twins; points within ``δ a`` of a cell plane are put on
   it, and points within ``δ a`` of each other (periodically, transitively) become one vertex at their
   mean, kept on every cell plane one of them is on (:func:`._quotient.weld`); the full foam is checked
   to have no free edge, which catches a non-periodic or non-conforming cut;
3. interface exclusion drops the faces between copies of one site; the triangles lying in each cell plane
   are refined to their common overlay (:func:`._folded_walls.conform_in_planes`: where merging folded two walls
   onto a plane they overlap without sharing corners), then walls that merging laid onto each other
   (triangles with the same corners: a cell thinner than ``δ a`` between two others) become one wall,
   the one between the cells on its two sides, counted once, and fins that leaves hanging by a free edge
   are removed (:func:`._quotient.merge_stacked`);
4. edge flips make every interface piece Delaunay (never making an edge that exists already); *caps* (a
   vertex within ``δ a`` of the opposite edge, with an angle of at least :data:`._quotient.CAP_ANGLE`
   there) are removed by splitting the triangles across that edge at the vertex
   (:func:`._quotient.remove_caps`); walls merged again (a split can lay a triangle onto another wall's;
   after the overlay, caps removed and walls merged again while zero-area triangles are left),
   flips again, walls merged again (a flip of a pair bent into a cell plane can lay a triangle over
   another wall's); optional longest-edge refinement, flips again;
5. the result is checked to have no free edge, no stacked, overlapping or zero-area triangles (else
   ``RuntimeError``).

A cut that fails (or a tiled diagram with defects) for sites a jitter away from a lattice or a tie is
reported as a ``ValueError`` that says to use :meth:`UnitCell.snapped`.

Every vertex coordinate is a fixed affine combination of the coordinates of cut-out points (Voronoi
vertices, Voronoi edges crossing cell faces, pieces crossing cell edges), or a cell plane's constant, so
the Jacobian is exact for the current combinatorics.

The result has exactly the fields :class:`starvoronoi.mechanics.PeriodicShell` asks for.
"""

import copy
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from starvoronoi._checks import positive_integer, positive_number, real_number
from starvoronoi.diagram.jacobian import boundary_gradient
from starvoronoi.geometry.metric import euler_matrix
from starvoronoi.geometry.metric_parameters import design_arguments, metric_parameter_jacobian

from . import _clip, _folded_walls, _quotient
from ._clip import EDGE, FACE, VERTEX
from .lattices import NEAR_DEGENERATE

MERGE_TOLERANCE = 1e-2
"""Default ``merge_tolerance`` ``δ`` (x cell size ``a``): features of the diagram smaller than ``δ a``
are collapsed (module notes, steps 2 and 4). At ``a = 1 cm`` that is 0.1 mm, a third of the paper's wall
thickness, below what printed walls resolve. It removes the needles and caps that near-degenerate
Voronoi edges give (smallest angles of 0.02-0.2 degrees and tens of triangles under 1 degree per random
cell without it). Cost: vertices move by about ``δ a`` (``stats["max_merge_displacement"]``; chains of
merges can go a little further) and the area changes by less than ``δ a`` times the total edge length
(0.01-0.2 % on random cells). What stays thin are faces narrower than they are long, but wider than
``δ a``: needles with a smallest angle of about width / length (observed >= 0.8 degrees on 100 random
cells and the paper's cases; refinement does not widen them). ``merge_tolerance=0`` keeps the exact
diagram (only points within :data:`SNAP_TOLERANCE` are joined)."""

MIN_TARGET_EDGE_LENGTH = 1e-3
"""Smallest accepted ``target_edge_length`` (x cell size): finer refinement makes too many triangles."""

MAX_MERGE_TOLERANCE = 0.05
"""Largest accepted ``merge_tolerance`` (x cell size): beyond it merging would erase real walls."""

SNAP_TOLERANCE = 1e-9
"""Points closer than this (x cell size) to a cell plane are on it (snapped onto it), and points closer
than this to each other are one point; far above the construction's rounding (~1e-14 a)."""

MAX_CAP_ROUNDS = 3
"""Rounds of cap removal and wall merging after the overlay, while zero-area triangles are left."""

SLIVER_ANGLE = 1.0
"""Triangles with a smallest angle below this (degrees) are counted as slivers in :meth:`ShellMesh.quality`."""


class ShellMesh:
    """The triangulated interfaces of one periodic unit cell (api.md).

    Attributes
    ----------
    vertices : (nv, 3) float
        Every vertex of the cell's triangles (``rest_vertices`` is the same array), m. Vertices on the
        ``+`` faces are images of free vertices on the ``-`` faces.
    triangles : (nt, 3) int
        Vertex indices; oriented from ``face_sites[:, 0]`` into ``face_sites[:, 1]``.
    size : float
        Cell side ``a``, m.
    periodic_source : (nv,) int
        The free vertex each vertex is an image of (free vertices: themselves; they come first).
    periodic_shift : (nv, 3) int
        ``vertices[v] = vertices[periodic_source[v]] + size * periodic_shift[v]`` exactly.
    face_sites : (nt, 2) int
        The two cell sites (not copies) each triangle separates (for a wall that merging made of two, the
        sites on its two sides; if those are copies of one site, the pair of one of the two walls).
    vertex_kind : (nv,) int
        What each vertex is: 0 a Voronoi vertex, 1 a Voronoi edge crossing a cell face, 2 an interface
        crossing a cell edge, 3 a cell corner, -1 a refinement vertex, -2 a merge (the mean of several
        of those, one moved onto a cell plane, or where two walls merged onto a cell plane cross).
    cell : UnitCell
        The cell it was built from.
    exclude_self : bool
    merge_tolerance : float
        The ``δ`` it was built with (relative to ``size``; module notes).
    """

    def __init__(self, cell, mesh, clipped, groups_base, exclude_self, merge_tolerance, group_copies=None):
        self.cell = cell
        self.size = cell.size
        self.exclude_self = exclude_self
        self.merge_tolerance = merge_tolerance
        self._mesh = mesh
        self._clipped = clipped
        # the site copies on both sides of each triangle group (merges append groups to the clipped ones)
        self._group_copies = clipped.groups[:, :2] if group_copies is None else group_copies
        nc = len(mesh.position)
        # vertices: every class once (free, shift 0), then the images the triangles use
        corner_keys = np.concatenate([mesh.tri_class.reshape(-1, 1), mesh.tri_shift.reshape(-1, 3)], axis=1)
        self.periodic_source, self.periodic_shift, corners = _quotient.twin_numbering(nc, corner_keys)
        self.vertices = mesh.position[self.periodic_source] + self.size * self.periodic_shift
        self.triangles = corners.reshape(-1, 3)
        self.face_sites = groups_base[mesh.tri_group]
        self.vertex_kind = mesh.kind[self.periodic_source]
        self.stats = dict(mesh.stats)
        self.stats["merged_vertices"] = mesh.n_merged

    # the names the mechanics layer reads
    @property
    def rest_vertices(self):
        return self.vertices

    def __repr__(self):
        return (f"ShellMesh({len(self.vertices)} vertices ({len(self._mesh.position)} free), "
                f"{len(self.triangles)} triangles, size {self.size})")

    # ------------------------------------------------------------------ structure facts

    @property
    def triangle_areas(self):
        """``(nt,)`` triangle areas, m^2."""
        t = self.vertices[self.triangles]
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    @property
    def area(self):
        """Total shell area in the cell, m^2."""
        return float(self.triangle_areas.sum())

    def relative_density(self, thickness):
        """Solid volume fraction ``area * thickness / a^3`` of a shell of that thickness (m); thin-shell
        estimate, which double-counts the small overlaps where walls meet."""
        return self.area * positive_number(thickness, "thickness (m)") / self.size**3

    @cached_property
    def connectivity(self):
        """Components of the infinite structure this cell tiles.

        Returns
        -------
        dict
            ``components`` (number of connected pieces in one cell, across the periodic identification),
            ``ranks`` (per piece, in how many independent lattice directions it connects to its own
            copies: 3 spans the tiling, 2 is a layer, 1 a rod, 0 an island), ``spanning`` (some piece has
            rank 3), ``connected`` (one piece), :attr:`defects` (``free_edges``, ``stacked_triangles``),
            and ``message`` (which names any defect).
        """
        labels, ranks = _quotient.components(self._mesh)
        spanning = bool(np.any(ranks == 3))
        n = len(ranks)
        if n == 1 and spanning:
            message = "connected, spans the tiling in all three directions"
        elif spanning:
            message = (f"{n} separate pieces (interpenetrating), {int(np.sum(ranks == 3))} spanning the tiling; "
                       "pieces that do not span carry no load")
        else:
            message = (f"no piece spans the tiling in all three directions (ranks {ranks.tolist()}): the "
                       "metamaterial has no stiffness in some direction")
        defects = self.defects
        if any(defects.values()):
            message += f"; but the mesh is defective: {_defect_words(defects)}"
        return {"components": n, "ranks": ranks, "spanning": spanning, "connected": n == 1,
                "message": message, **defects}

    @property
    def defects(self):
        """``free_edges`` (edges of the periodic mesh used by a single triangle: holes),
        ``stacked_triangles`` (triangles with the corners of another: two walls on one place) and
        ``overlapping_triangles`` (triangles partly covering another in one plane: two walls on one place,
        triangulated differently) and ``zero_area_triangles`` (three corners on one line: no wall, and
        no rest state for the mechanics). All are 0 for every shell :meth:`UnitCell.shell_mesh` returns (it
        raises otherwise)."""
        return _defects(self._mesh)

    def check_spanning(self):
        """Raise ``ValueError`` with :attr:`connectivity`'s message unless a piece spans the tiling."""
        if not self.connectivity["spanning"]:
            raise ValueError(self.connectivity["message"])

    def quality(self):
        """Triangle-quality report.

        Returns
        -------
        dict
            ``min_angle`` (degrees, the smallest angle of any triangle), ``mean_min_angle``, ``slivers``
            (triangles with a smallest angle below :data:`SLIVER_ANGLE` = 1 degree), ``under_5_degrees``,
            ``min_edge`` / ``max_edge`` (relative to ``a``), ``triangles``, ``free_vertices``, and what
            the merging (:data:`MERGE_TOLERANCE`) did: ``merge_tolerance`` (relative to ``a``),
            ``merged_vertices`` (points merged into another), ``snapped_to_plane`` (vertices moved onto a
            cell plane), ``max_merge_displacement`` (relative to ``a``), ``caps_removed``,
            ``stacked_merged`` (triangles dropped because another wall was merged onto the same place,
            which then counts once), ``fin_triangles_removed`` (what such a merge left hanging by a free
            edge), ``plane_splits`` (triangles in a cell plane split at a vertex that merging put inside
            them); ``flips``; and the :attr:`defects` ``free_edges``, ``stacked_triangles``,
            ``overlapping_triangles`` and ``zero_area_triangles`` (0).
        """
        t = self.vertices[self.triangles]
        angles = np.degrees(_quotient.triangle_angles(t)).min(axis=1)
        edges = np.linalg.norm(t[:, [1, 2, 0]] - t, axis=2)
        return {
            "min_angle": float(angles.min()),
            "mean_min_angle": float(angles.mean()),
            "slivers": int(np.sum(angles < SLIVER_ANGLE)),
            "under_5_degrees": int(np.sum(angles < 5.0)),
            "min_edge": float(edges.min() / self.size),
            "max_edge": float(edges.max() / self.size),
            "triangles": len(self.triangles),
            "free_vertices": len(self._mesh.position),
            "merge_tolerance": self.merge_tolerance,
            "merged_vertices": int(self.stats.get("merged_vertices", 0)),
            "snapped_to_plane": int(self.stats.get("snapped_to_plane", 0)),
            "max_merge_displacement": float(self.stats.get("max_merge_displacement", 0.0) / self.size),
            "caps_removed": int(self.stats.get("caps_removed", 0)),
            "stacked_merged": int(self.stats.get("stacked_merged", 0)),
            "fin_triangles_removed": int(self.stats.get("fin_triangles_removed", 0)),
            "plane_splits": int(self.stats.get("plane_splits", 0)),
            "flips": int(self.stats.get("flips", 0)),
            **self.defects,
        }

    # ------------------------------------------------------------------ tiling and export

    def tiled(self, k, return_sources=False):
        """``(vertices, triangles)`` of a ``k x k x k`` block of cells, the base cell at the low corner
        (the block covers ``[-a/2, (k - 1/2) a]^3``); shared vertices are stored once, so the block is
        conforming. With ``return_sources``, also the free vertex (index into :attr:`vertices`) each block
        vertex is a copy of.
        """
        k = positive_integer(k, "k")
        m = self._mesh
        offs = np.array([[x, y, z] for x in range(k) for y in range(k) for z in range(k)], dtype=np.int64)
        cls = np.tile(m.tri_class, (len(offs), 1))
        shift = (m.tri_shift[None] + offs[:, None, None, :]).reshape(-1, 3, 3)
        keys = np.concatenate([cls.reshape(-1, 1), shift.reshape(-1, 3)], axis=1)
        uniq, inverse, _ = _quotient.unique_rows(keys)
        vertices = m.position[uniq[:, 0]] + self.size * uniq[:, 1:]
        if return_sources:
            return vertices, inverse.reshape(-1, 3), uniq[:, 0].copy()
        return vertices, inverse.reshape(-1, 3)

    def cell_solid(self, thickness, chamfer=0.0, progress=None):
        """The printable solid of this cell, cut to ``[-a/2, a/2]^3`` with the walls of the neighbouring
        copies that reach into it; its cut faces on opposite sides are identical after translation by
        ``a``, so copies tile (:func:`starvoronoi.solid.cell_solid`). ``thickness`` and ``chamfer`` in m."""
        from starvoronoi.solid import cell_solid

        vertices, triangles = self.tiled(3)
        return cell_solid(vertices - self.size, triangles, self.size, thickness, chamfer, self.area, progress)

    def solid(self, thickness, k=1, chamfer=0.0, drain_holes=None, progress=None):
        """The ``k x k x k`` block (placed as :meth:`tiled` places it) as one printable
        :class:`~starvoronoi.solid.Solid`: ``k^3`` glued copies of :meth:`cell_solid`; with
        ``drain_holes`` (a diameter, m), a hole drilled down from every trapped void."""
        from starvoronoi.solid import block_solid

        k = positive_integer(k, "k")
        block = block_solid(self.cell_solid(thickness, chamfer, progress), k)
        return block if drain_holes is None else block.with_drain_holes(drain_holes)

    def export(self, path, k=2):
        """Write the ``k x k x k`` tiling to ``.obj``, ``.ply`` or ``.stl`` (:func:`starvoronoi.io.write_mesh`);
        each triangle is labelled with the lower of the two sites it separates."""
        from starvoronoi.io import write_mesh

        vertices, triangles = self.tiled(k)
        labels = np.tile(self.face_sites.min(axis=1), positive_integer(k, "k") ** 3).astype(np.int64)
        write_mesh(path, vertices, triangles, labels)

    # ------------------------------------------------------------------ derivatives

    def jacobian(self):
        """Sparse ``(3 nv, 3 n + sum_i 3 V_i)``: derivative of :attr:`vertices` (rows ``x0, y0, z0, x1, ...``)
        w.r.t. the cell's site coordinates (first ``3 n`` columns) and then the vertex coordinates of the
        metric of site 0, site 1, ... (api.md's ``d.jacobian()`` layout, for the cell's sites).

        Images on the ``+`` faces get their free vertex's rows (the lattice vectors are fixed).
        Derivatives are exact for the current combinatorics; at degenerate configurations (several
        faces through one point, faces in a cell plane) they are the one-sided ones the construction's
        plane triples define.
        """
        return self._class_jacobian()[self._rows()]

    def parameter_jacobian(self, base_metrics, euler, radii=None):
        """Sparse ``(3 nv, 3 n + 3 n + sum_i V_i)``: derivative of :attr:`vertices` w.r.t. the design
        parameters: site coordinates, per-site Euler angles, per-site vertex radii, for a cell built with
        metrics ``base_i.with_radii(radii_i).rotated(euler_i)`` (``Diagram.parameter_jacobian``'s layout).

        Raises
        ------
        ValueError
            If the cell's metrics are not those design metrics.
        """
        n = len(self.cell.sites)
        base, euler, radii = design_arguments(base_metrics, euler, radii, n)
        for i, (m, e, r) in enumerate(zip(base, euler, radii)):
            expected = (m.directions * r[:, None]) @ euler_matrix(e).T
            have = self.cell.metrics[i].vertices
            if have.shape != expected.shape or np.abs(have - expected).max() > 1e-9 * np.abs(expected).max():
                raise ValueError(f"metric of site {i} is not base.with_radii(radii[{i}]).rotated(euler[{i}])")
        j = self.jacobian().tocsc()
        chain = metric_parameter_jacobian(base, euler, radii).tocsc()
        return sp.hstack([j[:, :3 * n], j[:, 3 * n:] @ chain], format="csr")

    def _rows(self):
        rows = 3 * self.periodic_source[:, None] + np.arange(3)
        return rows.ravel()

    def _class_jacobian(self):
        """``(3 nc, ncols)`` derivative of the free vertices (classes)."""
        clipped, d = self._clipped, self.cell.periodic_diagram
        base_j = _base_point_jacobian(self.cell, d, clipped)
        return (self._mesh.weights @ base_j).tocsr()


def _collapse_matrix(cell, shifts, base, d):
    """``(3 m + sum 3 V_copies, 3 n + sum 3 V_i)``: copies' sites and metric vertices onto the cell's."""
    n = len(cell.sites)
    m = len(base)
    counts = np.array([len(mm.vertices) for mm in cell.metrics])
    b_off = np.concatenate([[0], np.cumsum(counts)])
    c_counts = counts[base]
    c_off = np.concatenate([[0], np.cumsum(c_counts)])
    rows = [np.arange(3 * m)]
    cols = [(3 * base[:, None] + np.arange(3)).ravel()]
    for k in range(m):
        v = np.arange(3 * c_counts[k])
        rows.append(3 * m + 3 * c_off[k] + v)
        cols.append(3 * n + 3 * b_off[base[k]] + v)
    rows = np.concatenate(rows)
    cols = np.concatenate(cols)
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * m + 3 * c_off[-1], 3 * n + 3 * b_off[-1]))


def _point_blocks(d, clipped):
    """``(points, vertices, blocks (m, 3, 3))``: every clipped point's derivative is the sum over its
    entries of ``blocks @ d(vertex)`` (``_clip`` recipes; a cell plane's coordinate gets a zero row)."""
    kind, data, x = clipped.kind, clipped.data, clipped.points
    eye = np.eye(3)
    points, vertices, blocks = [], [], []
    p = np.flatnonzero(kind == VERTEX)
    points.append(p)
    vertices.append(data[p, 0])
    blocks.append(np.broadcast_to(eye, (len(p), 3, 3)))
    # a Voronoi edge u w crossing the cell plane x_k = const: x = u + t (w - u), t = (x_k - u_k) / (w_k - u_k)
    p = np.flatnonzero(kind == EDGE)
    u, w, k = data[p, 0], data[p, 1], data[p, 2]
    xu, xw = d.vertices[u], d.vertices[w]
    rows = np.arange(len(p))
    denom = xw[rows, k] - xu[rows, k]
    t = (x[p, k] - xu[rows, k]) / denom
    outer = (xw - xu)[:, :, None] * eye[k][:, None, :] / denom[:, None, None]  # diff e_k^T / denom
    points += [p, p]
    vertices += [u, w]
    blocks += [(1 - t)[:, None, None] * (eye - outer), t[:, None, None] * (eye - outer)]
    # an interface piece (the plane through Voronoi vertices v0 v1 v2) crossing two cell planes k1, k2
    p = np.flatnonzero(kind == FACE)
    v = data[p, :3]
    p0, p1, p2 = (d.vertices[v[:, j]] for j in range(3))
    grad = boundary_gradient(p0, p1, p2, x[p])  # (m, 3, 3): d phi / d (p0, p1, p2)
    A = np.zeros((len(p), 3, 3))
    A[:, 0] = np.cross(p1 - p0, p2 - p0)
    rows = np.arange(len(p))
    A[rows, 1, data[p, 3]] = 1.0
    A[rows, 2, data[p, 4]] = 1.0
    dx_dphi = -np.linalg.solve(A, np.broadcast_to(eye[:, :1], (len(p), 3, 1)))  # (m, 3, 1)
    for j in range(3):
        points.append(p)
        vertices.append(v[:, j])
        blocks.append(dx_dphi * grad[:, j][:, None, :])
    return np.concatenate(points), np.concatenate(vertices), np.concatenate(blocks)


def _base_point_jacobian(cell, d, clipped):
    """``(3 np, 3 n + sum 3 V_i)`` derivative of every clipped point (``_clip`` recipes)."""
    shifts, base = cell.copies
    collapse = _collapse_matrix(cell, shifts, base, d)
    jd = (d.jacobian() @ collapse).tocsr()  # (3 nv_d, ncols)
    points, vertices, blocks = _point_blocks(d, clipped)
    k = np.arange(3)
    rows = np.broadcast_to((3 * points[:, None] + k)[:, :, None], blocks.shape).ravel()
    cols = np.broadcast_to((3 * vertices[:, None] + k)[:, None, :], blocks.shape).ravel()
    m_v = sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(3 * len(clipped.points), 3 * len(d.vertices)))
    return (m_v @ jd).tocsr()


def build_shell(cell, exclude_self=True, target_edge_length=None, merge_tolerance=None):
    """:meth:`UnitCell.shell_mesh` (module notes)."""
    a = cell.size
    if not isinstance(exclude_self, (bool, np.bool_)):
        raise ValueError(f"exclude_self must be True or False, got {exclude_self!r}")
    if merge_tolerance is None:
        merge_tolerance = MERGE_TOLERANCE
    merge_tolerance = real_number(merge_tolerance, "merge_tolerance")
    if not 0 <= merge_tolerance <= MAX_MERGE_TOLERANCE:
        raise ValueError(f"merge_tolerance must be in [0, {MAX_MERGE_TOLERANCE}] (relative to the cell size), "
                         f"got {merge_tolerance!r}")
    if target_edge_length is not None:
        target_edge_length = positive_number(target_edge_length, "target_edge_length (m)")
        if target_edge_length < MIN_TARGET_EDGE_LENGTH * a:
            raise ValueError(f"target_edge_length {target_edge_length!r} is below a / 1000: too many triangles")
    tol = SNAP_TOLERANCE * a
    merge = float(merge_tolerance) * a
    _, copy_base = cell.copies
    clipped, mesh = _near_degenerate_as_value_error(cell, tol, merge)
    group_sites = clipped.groups[:, :2]  # copies

    def same_site(i, j):
        return copy_base[i] == copy_base[j]

    mesh = _quotient.split_self_images(mesh)
    if exclude_self:
        groups_base = copy_base[group_sites]
        keep = groups_base[mesh.tri_group, 0] != groups_base[mesh.tri_group, 1]
        if not np.any(keep):
            raise ValueError("exclude_self removes every face: all interfaces separate copies of one site "
                             "(e.g. a cell with a single site); use exclude_self=False")
        mesh = _quotient.keep_triangles(mesh, keep)
    # the plain merge first; only where it leaves walls folded onto a cell plane over each other, the
    # overlay (it would only add slivers elsewhere: the add-on's scaled BCC cell got zero-area triangles)
    plain, plain_sites = _merged(copy.deepcopy(mesh), group_sites, same_site, tol, merge, overlay=False)
    if _quotient.overlap_count(plain, tol):
        mesh, group_sites = _merged(mesh, group_sites, same_site, tol, merge, overlay=True)
    else:
        mesh, group_sites = plain, plain_sites
    if target_edge_length is not None:
        mesh = _quotient.refine(mesh, float(target_edge_length))
        mesh = _quotient.flip_to_delaunay(mesh, tol, max_length=float(target_edge_length))
    mesh = _quotient.keep_triangles(mesh, np.ones(len(mesh.tri_class), dtype=bool))
    _check_closed(mesh)
    return ShellMesh(cell, mesh, clipped, copy_base[group_sites], exclude_self, float(merge_tolerance), group_sites)


def _merged(mesh, group_sites, same_site, tol, merge, overlay):
    """Stacked walls made one, flips to Delaunay and caps removed; with ``overlay``, walls that merging
    folded onto a cell plane are first refined to their common overlay (:func:`._folded_walls.conform_in_planes`),
    and again after the caps' splits and the flips, which can lay a triangle into the plane over another wall."""

    def merge_walls(mesh, group_sites):
        if overlay and _folded_walls.overlap_in_planes(mesh, tol):
            mesh = _folded_walls.conform_in_planes(mesh, tol, max(tol, merge))
        return _quotient.merge_stacked(mesh, group_sites, same_site)

    mesh, group_sites = merge_walls(mesh, group_sites)
    mesh = _quotient.flip_to_delaunay(mesh, tol)
    mesh = _quotient.remove_caps(mesh, merge)
    if overlay:
        mesh, group_sites = merge_walls(mesh, group_sites)
        # the overlay splits edges at points exactly on them: what merging the walls leaves of those splits
        # can be triangles of zero area, caps that the next removal takes (seed 22 of the merge sweep)
        for _ in range(MAX_CAP_ROUNDS):
            if not _quotient.zero_area_count(mesh):
                break
            mesh = _quotient.remove_caps(mesh, merge)
            mesh, group_sites = merge_walls(mesh, group_sites)
    mesh = _quotient.flip_to_delaunay(mesh, tol)
    mesh, group_sites = merge_walls(mesh, group_sites)
    return mesh, group_sites


def _conforming_mesh(cell, tol, merge):
    """The cell's diagram cut out (:mod:`._clip`) and welded into a periodic mesh, checked conforming."""
    clipped = _clip.clip_interfaces(cell.periodic_diagram, cell.size, tol)
    mesh = _quotient.weld(clipped.points, clipped.kind, clipped.triangles, clipped.triangle_group, cell.size,
                          tol, merge)
    _quotient.check_conforming(mesh)
    return clipped, mesh


def _near_degenerate_as_value_error(cell, tol, merge):
    """:func:`_conforming_mesh`; where it fails and the same construction (the same copies) with snapped
    sites does not, the sites were a jitter away from a lattice or a tie: a ``ValueError`` saying to
    snap them. Other failures stay ``RuntimeError`` (a bug)."""
    try:
        return _conforming_mesh(cell, tol, merge)
    except RuntimeError as error:
        snapped = cell.snapped()
        if np.array_equal(snapped.sites, cell.sites):
            raise
        snapped.copies = cell.copies
        try:
            _conforming_mesh(snapped, tol, merge)
        except (RuntimeError, ValueError):
            raise error from None
        raise ValueError(f"{error}; {NEAR_DEGENERATE}") from None


def _defects(mesh):
    """:attr:`ShellMesh.defects` of a quotient mesh."""
    return {"free_edges": _quotient.free_edge_count(mesh),
            "stacked_triangles": _quotient.stack_count(mesh),
            "overlapping_triangles": _quotient.overlap_count(mesh, SNAP_TOLERANCE * mesh.size),
            "zero_area_triangles": _quotient.zero_area_count(mesh)}


def _defect_words(defects):
    """``"2 free edge(s), 0 stacked triangle(s), 0 overlapping triangle(s), 0 zero-area triangle(s)"``."""
    return (f"{defects['free_edges']} free edge(s), {defects['stacked_triangles']} stacked triangle(s), "
            f"{defects['overlapping_triangles']} overlapping triangle(s), "
            f"{defects['zero_area_triangles']} zero-area triangle(s)")


def _check_closed(mesh):
    """Raise unless the shell has no free edge, no stacked, overlapping or zero-area triangles (what the
    construction guarantees; a failure is a bug, never a mesh to pass on)."""
    defects = _defects(mesh)
    if any(defects.values()):
        raise RuntimeError(f"the shell has {_defect_words(defects)}; merge_tolerance=0 builds the exact diagram")
