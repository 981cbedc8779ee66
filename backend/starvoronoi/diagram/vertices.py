"""What each diagram vertex is: the sites, cones and boundary planes meeting there, its type (the paper's
Table 1) and its definition by three closed-form planes."""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._definitions import key_starts, members_by_vertex, vertex_definitions, vertex_keys
from ._threads import item_ranges, map_ranges
from .planes import PLANE_BOUNDARY, PLANE_SEPARATOR

VERTEX_TYPES = ("3B", "2B1M", "2B1V", "1B1M1V", "1B2V", "2M1V", "MM1V", "1M2V", "3V")
"""Vertex types of the paper's Table 1 (math.md §3), the codes of ``Diagram.vertex_types``."""


def protect_boundary_cone_changes(soup, ids, cones):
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


@dataclass
class Incidence:
    """What meets at each vertex, as sorted unique (vertex, item) key arrays."""

    site_keys: np.ndarray  # vertex * n_sites + site
    cone_keys: np.ndarray  # vertex * n_cones + global cone
    boundary_keys: np.ndarray  # vertex * n_boundary + boundary plane
    n_sites: int
    n_cones: int
    n_boundary: int
    cone_site: np.ndarray  # global cone -> its site


def vertex_incidence(nv, interfaces, interface_sites, interface_cones, boundary, boundary_sites,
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
    return Incidence(site_keys, cone_keys, boundary_keys, n_sites, n_cones, n_boundary, cones.cone_site)


def vertex_types(nv, inc):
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


def define_vertices(result, used, soup, planes, inc, weld_tol):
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


def onto_domain_vertices(vertices, types, welded, domain_vertices, weld_tol):
    """``vertices`` with every 3B vertex whose welded point lies within ``weld_tol`` of a domain vertex put
    exactly there.

    Where nearly coplanar domain triangles meet (a smoothed part: 1e-4 apart), every triple of their planes
    is ill-conditioned and the planes' least squares (``define_vertices``) slides the vertex along the
    surface's weak direction, by up to 5e-8 of the part, off the surface; the welded point is within 2e-12
    of the domain vertex, which lies on all of those planes by construction.
    """
    corner = np.flatnonzero(types == VERTEX_TYPES.index("3B"))
    if len(corner) == 0 or len(domain_vertices) == 0:
        return vertices
    distance, nearest = cKDTree(domain_vertices).query(welded[corner])
    close = distance <= weld_tol
    vertices = vertices.copy()
    vertices[corner[close]] = domain_vertices[nearest[close]]
    return vertices
