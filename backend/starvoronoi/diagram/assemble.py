"""From labelled convex piece faces to a conforming, triangulated diagram.

The pieces of a cell tile it, but their faces are split by planes that are not features of the diagram
(another site's cone separators, domain leaves). Assembly turns them into the diagram's faces:

1. weld coincident vertices (shared by neighbouring pieces and cells);
2. split every face edge at the welded vertices lying on it, so neighbouring faces share their edges;
3. per face group (one interface piece ``(i, f; j, g)`` or one cell's part of one domain plane), cancel the
   half-edges shared by two of the group's polygons: what remains are the group's boundary loops
   (outer loops counter-clockwise, holes clockwise, seen from the face normal);
4. drop loop vertices where the loop runs straight, unless the vertex is a diagram vertex in its own right;
5. split edges again at the vertices that remain (no T-junctions), and triangulate each group's loops.
"""

from dataclasses import dataclass

import numpy as np

from ._assemble_kernels import (chain_loops, repeated_triangles, shared_group_edges, simplify_loops,
                                split_edges_on_grid, split_edges_within_groups, surplus_half_edges, triangulate_loops,
                                untangle_loops, vertex_grid, weld_points)
from ._faces import KIND_BOUNDARY, KIND_INTERFACE
from ._threads import item_ranges, map_ranges, whole_run_ranges


@dataclass
class FaceSoup:
    """Labelled polygons of all cells, as produced by the cell kernels.

    ``labels (m, 5)`` rows ``(kind, other_site, cone_i, cone_other, plane_id)``; ``cell (m,)`` the site each
    polygon's piece belongs to; ``vertex_cell (len(pos),)`` the site of each point's polygon.
    """

    pos: np.ndarray
    vertex_planes: np.ndarray
    poly_start: np.ndarray
    poly_vertices: np.ndarray
    labels: np.ndarray
    cell: np.ndarray
    vertex_cell: np.ndarray


@dataclass
class Assembled:
    vertices: np.ndarray
    representative: np.ndarray  # (len(FaceSoup.pos),) the welded vertex each soup point became
    group_triangles: np.ndarray  # (nt, 3) output vertex ids
    triangle_group: np.ndarray  # (nt,) group index
    group_labels: np.ndarray  # (ng, 5) label of each group
    group_cell: np.ndarray  # (ng,)


def weld(pos, tolerance):
    """Representative index per point: points closer than ``tolerance`` (transitively) share one."""
    return weld_points(np.ascontiguousarray(pos, dtype=float), float(tolerance))


def _group_keys(labels, cell):
    """Polygons of one group: same cell, kind, other cell, cones and supporting plane.

    The plane is part of the key because with exactly tied distances (parallel cone functions) one cone
    pair's interface can bend along cone separators; every group is then planar. Boundary polygons of a
    cell are grouped per domain plane, whatever the cone.
    """
    key = np.column_stack([cell, labels[:, 0], labels[:, 1], labels[:, 2], labels[:, 3], labels[:, 4]])
    boundary = labels[:, 0] == KIND_BOUNDARY
    key[boundary, 2] = -1
    key[boundary, 3] = -1
    key[boundary, 4] = -1
    # rows sorted lexicographically (stable: a group's first row in this order is its first in the soup);
    # np.unique(axis=0) would sort the same rows as structured records, several times slower
    order = np.lexsort(key.T[::-1])
    ordered = key[order]
    starts = np.ones(len(key), dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    uniq, first = ordered[starts], order[starts]
    group = np.empty(len(key), dtype=np.int64)
    group[order] = np.cumsum(starts) - 1
    # groups numbered in order of appearance: the soup's order is spatially coherent, keep it so
    rank = np.empty(len(uniq), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(uniq))
    by_appearance = np.empty_like(uniq)
    by_appearance[rank] = uniq
    return by_appearance, rank[group]


def assemble(soup, tolerance, protected_fn, triangulate):
    """Weld, merge, conform and triangulate a face soup.

    ``protected_fn(vertex_ids_of_members) -> bool array`` marks welded vertices that must survive
    simplification. ``triangulate(loops_2d) -> (t, 3)`` triangulates a list of 2D loops (indices into their
    concatenation).
    """
    n_welded, rep = weld(soup.pos, tolerance)
    welded_pos = _welded_positions(soup.pos, rep, n_welded)
    group_key, poly_group = _group_keys(soup.labels, soup.cell)
    n_groups = group_key.shape[0]
    he_from, he_to, he_group = _group_half_edges(soup, rep, poly_group)
    protected = protected_fn(rep, n_welded)

    def merge_groups(first, last):
        # groups are independent: ranges of whole groups run in parallel
        f, t, g = split_edges_within_groups(welded_pos, he_from[first:last], he_to[first:last],
                                            he_group[first:last], tolerance)
        keep = surplus_half_edges(f, t, g)
        return f[keep], t[keep], g[keep]

    he_from, he_to, he_group = (np.concatenate(column)
                                for column in zip(*map_ranges(merge_groups, whole_run_ranges(he_group, 50_000))))

    group_normal = _group_normals(welded_pos, he_from, he_to, he_group, n_groups)
    loops_start, loops_vertex, loops_group = chain_loops(welded_pos, he_from, he_to, he_group, group_normal)
    loops_start, loops_vertex = simplify_loops(welded_pos, loops_start, loops_vertex, protected, tolerance)

    # conform: split loop edges at every vertex still in use
    used = np.zeros(n_welded, dtype=np.bool_)
    used[loops_vertex] = True
    he_from, he_to, he_group, he_loop = _loop_half_edges(loops_start, loops_vertex, loops_group)
    lf, lt, lg = split_edges_at_vertices(welded_pos, he_from, he_to, he_loop, used, tolerance)
    # lg is now the loop index; split edges keep their order within a loop
    order = np.argsort(lg, kind="stable")
    final_vertex = lf[order]
    final_start = np.searchsorted(lg[order], np.arange(len(loops_start))).astype(np.int64)
    final_start, final_vertex, origin = untangle_loops(final_start, final_vertex, n_welded)
    final_vertex, loops_group, group_normal, part_group = _pinched_parts_as_groups(
        welded_pos, final_start, final_vertex, loops_group[origin], origin, group_normal)

    triangles, triangle_group, handled = triangulate_loops(
        welded_pos, final_start, final_vertex, loops_group, group_normal, len(group_normal), tolerance)
    # the rest (holes, several components, reflex corners) by the general triangulator
    rest_tris, rest_groups = [triangles], [triangle_group]
    loop_ids = np.flatnonzero(~handled[loops_group] & (np.diff(final_start) >= 3))
    by_group = {}
    for loop in loop_ids:
        by_group.setdefault(int(loops_group[loop]), []).append(final_vertex[final_start[loop]:final_start[loop + 1]])
    for g, group_loops in by_group.items():
        ids = np.concatenate(group_loops)
        u, v = _plane_basis(group_normal[g])
        tri = triangulate([np.column_stack([welded_pos[lp] @ u, welded_pos[lp] @ v]) for lp in group_loops])
        if len(tri):
            rest_tris.append(ids[tri])
            rest_groups.append(np.full(len(tri), g, dtype=np.int64))
    triangles, triangle_group = np.concatenate(rest_tris), np.concatenate(rest_groups)
    # the parts cut off a pinched loop go back into their group, the clockwise ones (reversed) turned back
    part = np.flatnonzero(triangle_group >= n_groups)
    part_of = triangle_group[part] - n_groups
    turned = part[part_group[part_of, 1] == 1]
    triangles[turned] = triangles[turned][:, ::-1]
    triangle_group[part] = part_group[part_of, 0]
    triangles, triangle_group = _split_triangles_at_vertices(welded_pos, triangles, triangle_group, tolerance)
    triangles, triangle_group, group_key = _resolve_repeated_triangles(triangles, triangle_group, group_key)

    group_cell = group_key[:, 0]
    group_labels = group_key[:, 1:].copy()
    return Assembled(welded_pos, rep, triangles, triangle_group, group_labels, group_cell)


def _welded_positions(pos, rep, n_welded):
    """Position of each welded vertex: its first member's (positions are recomputed from planes by the
    caller)."""
    order = np.argsort(rep, kind="stable")
    return pos[order[np.searchsorted(rep[order], np.arange(n_welded))]]


def _group_half_edges(soup, rep, poly_group):
    """The soup polygons' half-edges between welded vertices ``(from, to, group)``, sorted by group (stable),
    those welded to a point left out. (A function of its own: its per-point temporaries, a few soup-sized
    arrays, are freed before the groups are merged.)"""
    loop_vertices = rep[soup.poly_vertices]
    poly_of_vertex = np.repeat(np.arange(len(soup.poly_start) - 1), np.diff(soup.poly_start))
    starts = soup.poly_start
    nxt = np.arange(1, len(loop_vertices) + 1)
    nxt[starts[1:] - 1] = starts[:-1]
    he_to = loop_vertices[nxt]
    keep = loop_vertices != he_to
    he_from, he_to, he_group = loop_vertices[keep], he_to[keep], poly_group[poly_of_vertex][keep]
    # within a group, polygons meet edge to edge only once split at each other's vertices
    by_group = np.argsort(he_group, kind="stable")
    return he_from[by_group], he_to[by_group], he_group[by_group]


def split_edges_at_vertices(pos, he_from, he_to, he_tag, vertex_mask, tol):
    """Split every half-edge at the masked vertices lying strictly inside it (within ``tol``); sub-edges
    come out in input order, each edge's pieces from its start to its end, carrying the tag. Edges are
    independent: ranges of them run in parallel on one grid of the vertices."""
    he_from, he_to, he_tag = (np.ascontiguousarray(a, dtype=np.int64) for a in (he_from, he_to, he_tag))
    grid = vertex_grid(pos, he_from, he_to, vertex_mask, tol)
    bounds = item_ranges(len(he_from), 50_000)
    parts = map_ranges(lambda first, last: split_edges_on_grid(pos, he_from[first:last], he_to[first:last],
                                                               he_tag[first:last], *grid, tol), bounds)
    return tuple(np.concatenate(column) for column in zip(*parts))


def _resolve_repeated_triangles(triangles, triangle_group, group_key):
    """One triangle per place: a triangle that several groups produced (a face narrower than the weld
    distance, where two faces of a cell met back to back: a fin of no volume) is replaced by what its cells
    see of it.

    Each copy adds the triangle, oriented, to the two sides it separates (a cell, or the outside of the
    domain); summed per side, every side keeps its net coverage, so closed cells stay closed: a side left
    with +1 meets one left with -1 across a single triangle (an interface of the two cells, or boundary).
    Returns ``(triangles, triangle_group, group_key)``, with groups appended for new cell pairs.
    """
    repeated = np.flatnonzero(repeated_triangles(triangles))
    if len(repeated) == 0:
        return triangles, triangle_group, group_key
    ordered = np.sort(triangles[repeated], axis=1)
    _, key = np.unique(ordered, axis=0, return_inverse=True)
    key = key.ravel()
    by_key = np.argsort(key, kind="stable")
    repeated, ordered, key = repeated[by_key], ordered[by_key], key[by_key]
    outside = -1
    labels = {tuple(row): g for g, row in enumerate(group_key.tolist())}
    new_labels = []
    keep = np.ones(len(triangles), dtype=bool)
    new_tris, new_groups = [], []
    for run in np.split(np.arange(len(repeated)), np.flatnonzero(np.diff(key)) + 1):
        rows, base = repeated[run], ordered[run[0]]
        net, cone, plane, domain_plane = {}, {}, {}, -1
        for r in rows:
            # +1 if the copy runs like ``base``, whose normal points out of the copy's cell
            sign = 1 if tuple(triangles[r]) in {tuple(np.roll(base, k)) for k in range(3)} else -1
            cell, kind, other, cone_i, cone_o, pl = group_key[triangle_group[r]]
            if kind == KIND_BOUNDARY:
                other, domain_plane = outside, pl
            net[cell] = net.get(cell, 0) + sign
            net[other] = net.get(other, 0) - sign
            cone.setdefault(cell, cone_i)
            cone.setdefault(other, cone_o)
            plane.setdefault((cell, other), pl)
        positive = sorted(c for c, v in net.items() for _ in range(max(v, 0)))
        negative = sorted(c for c, v in net.items() for _ in range(max(-v, 0)))
        keep[rows] = False
        for p, q in zip(positive, negative):
            # p sees the triangle as base (normal out of p), q the other way
            first, second, tri = (p, q, base) if (q == outside or (p != outside and p < q)) else (q, p, base[::-1])
            if second == outside:
                label = (first, KIND_BOUNDARY, -1, -1, -1, domain_plane)
            else:
                label = (first, KIND_INTERFACE, second, cone[first], cone[second], plane.get((first, second), -1))
            if label not in labels:
                labels[label] = len(group_key) + len(new_labels)
                new_labels.append(label)
            new_tris.append(tri)
            new_groups.append(labels[label])
    triangles = np.vstack([triangles[keep], np.array(new_tris, dtype=np.int64).reshape(-1, 3)])
    triangle_group = np.concatenate([triangle_group[keep], np.array(new_groups, dtype=np.int64)])
    group_key = np.vstack([group_key, np.array(new_labels, dtype=np.int64).reshape(-1, group_key.shape[1])])
    return triangles, triangle_group, group_key


def _pinched_parts_as_groups(pos, loops_start, loops_vertex, loops_group, origin, group_normal):
    """The loops cut from one pinched loop (``untangle_loops``), bar the largest, each in a group of its own
    after the real ones (with its group's normal), reversed if clockwise, to be triangulated alone.

    The largest part keeps the pinched loop's role (an outer loop or a hole of its group); the others are
    the narrow stretches at the weld resolution, lobes or folds (clockwise), not holes of the group.
    Returns ``(loops_vertex, loops_group, group_normal, part_group)``; row ``k`` of ``part_group`` is the
    group of part group ``len(group_normal) + k`` and 1 if its loop was reversed.
    """
    loops_vertex, loops_group = loops_vertex.copy(), loops_group.copy()
    part_group = []
    # (the parts of one loop are consecutive: origin does not decrease)
    for o in np.flatnonzero(np.bincount(origin) > 1):
        parts = np.arange(np.searchsorted(origin, o), np.searchsorted(origin, o, side="right"))
        g = loops_group[parts[0]]
        rings = [slice(loops_start[q], loops_start[q + 1]) for q in parts]
        area = np.array([np.cross(pos[loops_vertex[r]], np.roll(pos[loops_vertex[r]], -1, axis=0)).sum(axis=0)
                         @ group_normal[g] for r in rings])
        for q, r, a in zip(parts, rings, area):
            if q == parts[np.argmax(np.abs(area))]:
                continue
            if a < 0.0:
                loops_vertex[r] = loops_vertex[r][::-1]
            loops_group[q] = len(group_normal) + len(part_group)
            part_group.append((g, int(a < 0.0)))
    part_group = np.array(part_group, dtype=np.int64).reshape(-1, 2)
    return loops_vertex, loops_group, np.vstack([group_normal, group_normal[part_group[:, 0]]]), part_group


def _split_triangles_at_vertices(pos, triangles, groups, tolerance, max_rounds=8):
    """Make the mesh conforming where a vertex of one face lies on a triangle edge of another (a
    diagonal the triangulator drew past a feature at the weld resolution): split that triangle there.
    A triangle whose own corner lies on its opposite edge is flat within tolerance and is dropped."""
    for _ in range(max_rounds):
        used = np.zeros(len(pos), dtype=np.bool_)
        used[triangles.ravel()] = True
        a = triangles.ravel()
        b = triangles[:, [1, 2, 0]].ravel()
        # loop edges were split already; only diagonals (edges two triangles of a group share) are new
        edge_of = np.flatnonzero(shared_group_edges(triangles, groups, len(pos)))
        sf, st, tag = split_edges_at_vertices(pos, a[edge_of], b[edge_of], edge_of, used, tolerance)
        counts = np.bincount(tag, minlength=3 * len(triangles))
        if counts.max() <= 1:
            return triangles, groups
        # split each triangle along its first split edge this round (the others in later rounds)
        split_edges = np.flatnonzero(counts > 1)
        first_edge = {}
        for e in split_edges:
            first_edge.setdefault(e // 3, e)
        keep = np.ones(len(triangles), dtype=bool)
        new_tris, new_groups = [], []
        for t, e in first_edge.items():
            slot = e % 3
            apex = triangles[t, (slot + 2) % 3]
            chain = np.concatenate([sf[tag == e], [st[tag == e][-1]]])
            keep[t] = False
            if apex in chain:
                continue  # flat within tolerance: dropped; the neighbour across its base is split instead
            for u, v in zip(chain[:-1], chain[1:]):
                new_tris.append((u, v, apex))
                new_groups.append(groups[t])
        triangles = np.vstack([triangles[keep], np.array(new_tris, dtype=np.int64).reshape(-1, 3)])
        groups = np.concatenate([groups[keep], np.array(new_groups, dtype=np.int64)])
    return triangles, groups


def _group_normals(pos, he_from, he_to, he_group, n_groups):
    """Unit normal of each group from its boundary half-edges (Newell's formula)."""
    p = pos[he_from]
    q = pos[he_to]
    contrib = np.column_stack([(p[:, 1] - q[:, 1]) * (p[:, 2] + q[:, 2]),
                               (p[:, 2] - q[:, 2]) * (p[:, 0] + q[:, 0]),
                               (p[:, 0] - q[:, 0]) * (p[:, 1] + q[:, 1])])
    normal = np.column_stack([np.bincount(he_group, weights=contrib[:, d], minlength=n_groups) for d in range(3)])
    length = np.linalg.norm(normal, axis=1)
    length[length == 0] = 1.0
    return normal / length[:, None]


def _plane_basis(normal):
    """Orthonormal ``u, v`` with ``u x v = normal``."""
    helper = np.eye(3)[np.argmin(np.abs(normal))]
    u = np.cross(helper, normal)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    return u, v


def _loop_half_edges(loops_start, loops_vertex, loops_group):
    n_loops = len(loops_start) - 1
    loop_of = np.repeat(np.arange(n_loops), np.diff(loops_start))
    nxt = np.arange(1, len(loops_vertex) + 1)
    nxt[loops_start[1:] - 1] = loops_start[:-1]
    return loops_vertex, loops_vertex[nxt], loops_group[loop_of], loop_of


