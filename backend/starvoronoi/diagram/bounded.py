"""The bounded star-shaped Voronoi diagram: ``voronoi(sites, metrics, domain)``.

The pipeline, each step in its own module: the inputs are checked (``inputs``); the metrics become cone
tables (``cones``) and every closed-form plane gets an id (``planes``); the cells are cut into convex pieces
and their surface faces matched into labelled polygons (``cells``); the polygons are welded, made conforming
and triangulated (``assemble``, ``triangulation``); every vertex gets its defining planes and its type
(``vertices``), and the result is a ``Diagram`` (``result``), checked for defects (``defects``).
"""

import warnings
from dataclasses import replace

import numpy as np

from starvoronoi import config

from ._faces import KIND_INTERFACE
from .assemble import assemble
from .bsp import box_leaves, domain_leaves
from .cells import build_cells
from .cones import cone_tables
from .defects import DiagramDefectWarning, surface_defects
from .inputs import checked_inputs
from .planes import PlaneIds, PlaneTable
from .result import Diagram
from .triangulation import triangulate_region
from .vertices import (define_vertices, onto_domain_vertices, protect_boundary_cone_changes, vertex_incidence,
                       vertex_types)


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
    sites, metrics, scale = checked_inputs(sites, metrics, domain)
    user_sites, user_domain = sites, domain
    # built near the origin: coordinates far from it (a domain at 1e4 x its size) would carry the offset's
    # rounding (1e-12 x size there), close to the clip tolerance; moved back at the end
    centre = _frame_origin(*domain.bounds)
    sites, domain = sites - centre, domain.translated(-centre)
    tol = config.CLIP_BAND_REL_DIAGONAL * scale
    weld_tol = config.VERTEX_MERGE_REL_DIAGONAL * scale
    cones = cone_tables(metrics)
    planes, leaves, bbox_lo, bbox_hi = _construction_planes(domain, sites, cones, scale, tol)
    soup = build_cells(sites, cones, planes.ids, leaves, bbox_lo, bbox_hi, domain, planes, tol)
    protected_fn = protect_boundary_cone_changes(soup, planes.ids, cones)
    result = assemble(soup, weld_tol, protected_fn, triangulate_region)
    d = _diagram(result, soup, sites, metrics, domain, planes, cones, weld_tol)
    _warn_of_defects(d)
    return _moved_back(d, centre, user_sites, user_domain)


def _construction_planes(domain, sites, cones, scale, tol):
    """``(planes, leaves, bbox_lo, bbox_hi)``: the plane table, the domain's convex leaves (``bsp``) and the
    construction's box (the domain's own box, or one with a margin around a domain that is not a box)."""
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
    return planes, leaves, bbox_lo, bbox_hi


def _warn_of_defects(d):
    """A ``DiagramDefectWarning`` (at ``voronoi``'s caller) if a cell of ``d`` is open or a triangle repeated
    or flat."""
    problems = surface_defects(d.vertices, d.interfaces, d.interface_sites, d.boundary, d.boundary_sites)
    if problems:
        warnings.warn(DiagramDefectWarning(
            f"the diagram has {', '.join(problems)}: the input lies within about 1e-6 of the domain size of a "
            "degenerate configuration (sites near a lattice or near one another, domain triangles nearly "
            "coplanar), which is resolved only when exact or from about 1e-5 apart; for sites near a "
            "lattice, starvoronoi.snap_sites(sites, domain) moves them onto one; nearly flat domain faces are "
            "made flat up to Domain(..., coplanar_tolerance=1e-6 of its size): raise it for a rougher mesh"),
            stacklevel=3)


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
    is_interface = labels[:, 0] == KIND_INTERFACE
    interfaces = tri[is_interface]
    interface_sites = np.column_stack([cell[is_interface], labels[is_interface, 1]])
    interface_cones = np.column_stack([cones.cone_face[labels[is_interface, 2]],
                                       cones.cone_face[labels[is_interface, 3]]])
    boundary = tri[~is_interface]
    boundary_sites = cell[~is_interface]
    boundary_planes = labels[~is_interface, 4]

    incidence = vertex_incidence(len(used), interfaces, interface_sites, interface_cones, boundary,
                                  boundary_sites, boundary_planes, cones)
    vertex_planes, vertices = define_vertices(result, used, soup, planes, incidence, weld_tol)
    types = vertex_types(len(used), incidence)
    vertices = onto_domain_vertices(vertices, types, result.vertices[used], domain.vertices, weld_tol)
    return Diagram(vertices=vertices, interfaces=interfaces, interface_sites=interface_sites,
                   interface_cones=interface_cones, boundary=boundary, boundary_sites=boundary_sites,
                   vertex_planes=vertex_planes, vertex_types=types, sites=sites,
                   metrics=metrics, domain=domain, planes=planes)
