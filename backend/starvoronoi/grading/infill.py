"""The graded infill of a part: the bounded diagram of sites in the part, each with its own metric.

Interface exclusion (paper Fig. 1, §3.4) opens the closed foam into a porous shell: the faces between
two sites are dropped when the sites are lattice-equivalent (:attr:`SiteLayout.sublattice`) and, in the
default mode, also carry the same metric — exactly where a periodic unit cell with that metric would
drop the faces between a site and its own copies, so a constant region of the grading matches the
periodic material whose stiffness :mod:`.stiffness` reports. Mode ``"lattice"`` drops every face
between lattice-equivalent sites, whatever their metrics; ``"none"`` keeps every face.
"""

import warnings
from dataclasses import dataclass

import numpy as np

from starvoronoi.diagram import Diagram, DiagramDefectError, DiagramDefectWarning, voronoi
from starvoronoi.geometry.domain import Domain
from starvoronoi.io import write_mesh

from .fields import as_site_metrics, metric_key
from .layouts import SiteLayout

EXCLUSION_MODES = ("same_metric", "lattice", "none")


def distinct_metrics(metrics):
    """Group equal metrics (same vertices and faces, exactly).

    Parameters
    ----------
    metrics : sequence of n Metric

    Returns
    -------
    index : (n,) int64 array
        ``distinct[index[i]]`` equals ``metrics[i]``; groups numbered by first appearance.
    distinct : list of Metric
    """
    group_of_key, index, distinct = {}, np.empty(len(metrics), dtype=np.int64), []
    for i, m in enumerate(metrics):
        key = metric_key(m)
        if key not in group_of_key:
            group_of_key[key] = len(distinct)
            distinct.append(m)
        index[i] = group_of_key[key]
    return index, distinct


def excluded_interfaces(interface_sites, sublattice, metric_index, mode="same_metric"):
    """Which interface triangles interface exclusion drops (module notes).

    Parameters
    ----------
    interface_sites : (ni, 2) int array
        The two cells of each interface triangle.
    sublattice : (n,) int array
        Lattice site each cell repeats, -1 for none.
    metric_index : (n,) int array
        Distinct-metric group of each cell.
    mode : {"same_metric", "lattice", "none"}

    Returns
    -------
    (ni,) bool array
    """
    if mode not in EXCLUSION_MODES:
        raise ValueError(f"exclusion must be one of {EXCLUSION_MODES}, got {mode!r}")
    i, j = np.asarray(interface_sites).T
    if mode == "none":
        return np.zeros(len(i), dtype=bool)
    equivalent = (sublattice[i] == sublattice[j]) & (sublattice[i] >= 0)
    if mode == "lattice":
        return equivalent
    return equivalent & (metric_index[i] == metric_index[j])


def compact_mesh(vertices, triangles):
    """Drop unused vertices: ``(vertices[used], triangles renumbered)``."""
    used, renumbered = np.unique(triangles, return_inverse=True)
    return vertices[used], renumbered.reshape(-1, 3).astype(np.int64)


@dataclass
class ShellSurface:
    """The infill as a shell: kept interfaces (and optionally the boundary skin) as one triangle mesh.

    Attributes
    ----------
    vertices : (V, 3) float64 array
        Only the vertices the triangles use.
    triangles : (T, 3) int64 array
        Interfaces oriented from their first cell into the second, skin facing out of the part.
    triangle_cells : (T, 2) int64 array
        The two cells of an interface triangle; ``(cell, -1)`` for a skin triangle.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    triangle_cells: np.ndarray

    @property
    def is_skin(self):
        """(T,) bool: the triangle is part of the boundary skin."""
        return self.triangle_cells[:, 1] < 0

    def save(self, path):
        """Write ``.obj``, ``.ply`` or ``.stl``; each triangle labelled by its first cell (OBJ groups, PLY
        ``cell`` property)."""
        write_mesh(path, self.vertices, self.triangles, self.triangle_cells[:, 0])


@dataclass
class GradedInfill:
    """A graded infill (:func:`graded_infill`).

    Attributes
    ----------
    layout : SiteLayout
    metrics : list of Metric
        One per site.
    metric_index : (n,) int64 array
        Index of each site's metric in ``distinct``.
    distinct : list of Metric
        The different metrics, by first appearance.
    diagram : Diagram
        The bounded diagram of the sites with their metrics in the part.
    excluded : (ni,) bool array
        Interface triangles dropped by exclusion (``diagram.interfaces`` rows).
    exclusion : str
        The exclusion mode used.
    """

    layout: SiteLayout
    metrics: list
    metric_index: np.ndarray
    distinct: list
    diagram: Diagram
    excluded: np.ndarray
    exclusion: str

    @property
    def sites(self):
        """(n, 3) site positions."""
        return self.layout.sites

    def shell(self, skin=False):
        """The kept interfaces, plus the part's boundary skin if ``skin``, as a :class:`ShellSurface`."""
        d = self.diagram
        keep = ~self.excluded
        triangles = [d.interfaces[keep]]
        cells = [d.interface_sites[keep]]
        if skin:
            triangles.append(d.boundary)
            cells.append(np.column_stack([d.boundary_sites, np.full(len(d.boundary), -1)]))
        triangles = np.vstack(triangles)
        vertices, triangles = compact_mesh(d.vertices, triangles)
        return ShellSurface(vertices, triangles, np.vstack(cells).astype(np.int64))

    def solid(self, thickness, skin=True, skin_thickness=None, progress=None):
        """The infill's walls (``thickness``, m) and, with ``skin``, the part's skin (``skin_thickness``,
        default ``thickness``, inside the part) as one printable :class:`starvoronoi.solid.Solid`, cut to
        the part (:func:`starvoronoi.solid.part_solid`)."""
        from starvoronoi.solid import part_solid

        d = self.diagram
        part_vertices, part_faces = compact_mesh(d.vertices, d.boundary)
        return part_solid(d.vertices, d.interfaces[~self.excluded], part_vertices, part_faces, thickness,
                          d.boundary if skin else None, skin_thickness, progress)

    def struts(self):
        """The infill's strut network: the Voronoi edges of the diagram inside the part, where three or
        more kept cells meet (:class:`starvoronoi.grading.struts.InfillStruts`; ``.solid(radius, skin=True)``)."""
        from .struts import infill_struts

        d = self.diagram
        return infill_struts(d, ~self.excluded, *compact_mesh(d.vertices, d.boundary))

    def save_cells(self, path):
        """Every cell's closed surface, one labelled part per cell (:meth:`Diagram.save`)."""
        self.diagram.save(path)


def _as_layout(layout):
    """A :class:`SiteLayout` from a layout or plain sites (plain sites: no lattice equivalence)."""
    if isinstance(layout, SiteLayout):
        return layout
    sites = np.array(layout, dtype=np.float64)
    if sites.ndim != 2 or sites.shape[1] != 3:
        raise ValueError(f"layout must be a SiteLayout or an (n, 3) array of sites, got shape {sites.shape}")
    n = len(sites)
    return SiteLayout(sites, np.full(n, -1, dtype=np.int64), np.zeros((n, 3), dtype=np.int64), None, None,
                      np.zeros(3), np.eye(3), 0.0)


def graded_infill(domain, layout, field, exclusion="same_metric"):
    """The graded infill of a part.

    Parameters
    ----------
    domain : Box or Domain
        The part: any closed, outward-oriented triangle mesh, convex or not.
    layout : SiteLayout or (n, 3) array_like
        The sites (:func:`~.layouts.lattice_layout`, :func:`~.layouts.random_layout`); plain sites are
        never lattice-equivalent.
    field : metric field, Metric or sequence of n Metric
        A field from :mod:`.fields` (anything with ``metrics_at(points)``), one metric for all sites, or
        one per site.
    exclusion : {"same_metric", "lattice", "none"}
        Interface exclusion (module notes).

    Returns
    -------
    GradedInfill

    Raises
    ------
    ValueError
        Bad inputs, sites outside the part, non-star-shaped blends (naming the site), an unknown
        exclusion mode.
    DiagramDefectError
        (a ``ValueError``) If the diagram came out with open cells or repeated or flat triangles: an infill
        is meant to be written or shown, and a broken one must not be, so the diagram's
        ``DiagramDefectWarning`` becomes an error here (the CLI, jobs and the add-on report it as one).
    """
    if not isinstance(domain, Domain):
        raise ValueError(f"domain must be a starvoronoi.Box or Domain, got {type(domain).__name__}")
    if exclusion not in EXCLUSION_MODES:
        raise ValueError(f"exclusion must be one of {EXCLUSION_MODES}, got {exclusion!r}")
    layout = _as_layout(layout)
    metrics = as_site_metrics(field, layout.sites)
    metric_index, distinct = distinct_metrics(metrics)
    # One object per distinct metric: the construction builds each metric's cone tables once.
    metrics = [distinct[k] for k in metric_index]
    with warnings.catch_warnings():
        warnings.simplefilter("error", DiagramDefectWarning)
        try:
            diagram = voronoi(layout.sites, metrics, domain)
        except DiagramDefectWarning as defect:
            raise DiagramDefectError(f"the infill was not built, its cells came out broken: {defect}") from None
    excluded = excluded_interfaces(diagram.interface_sites, layout.sublattice, metric_index, exclusion)
    return GradedInfill(layout, metrics, metric_index, distinct, diagram, excluded, exclusion)
