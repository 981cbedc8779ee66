"""Struts of a graded infill: the Voronoi edges of the bounded diagram inside the part (issue 24).

``infill.struts()`` reads them off the diagram's interface triangles (which share their vertices):

1. an edge of the interface triangles is a Voronoi edge if the triangles around it separate at least
   three distinct cells (triangulation diagonals and bends inside one interface have two; edges on the
   part's boundary have two cells and the outside, and are the skin's);
2. with the infill's exclusion, an edge is kept only if one of its triangles is kept (as
   ``exclude_self`` does for periodic cells: exclusion drops edges that bound only excluded faces);
3. nodes where exactly two segments continue each other in a straight line (points the triangulation
   put on a Voronoi edge) are no joints: their segments become one strut. Bends of a Voronoi edge
   (star-shaped bisectors are piecewise planar) stay nodes, so the solid rounds them with a ball.

Struts end on the part's boundary (nodes of degree 1 there); ``solid(radius, skin=True)`` joins them
through the part's skin.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

STRAIGHT = 1e-9
"""Radians: two segments at a degree-2 node closer than this to 180 degrees are one strut."""


@dataclass
class InfillStruts:
    """The strut network of a graded infill (:meth:`GradedInfill.struts`).

    Attributes
    ----------
    nodes : (n, 3) float64
        Strut ends (Voronoi vertices and bends, and the points where struts meet the boundary).
    edges : (m, 2) int64
        Node indices of each strut.
    part_vertices, part_faces
        The part's surface (closed, outward), which the skin follows and the solid is cut to.
    """

    nodes: np.ndarray
    edges: np.ndarray
    part_vertices: np.ndarray
    part_faces: np.ndarray

    def __repr__(self):
        return f"InfillStruts({len(self.nodes)} nodes, {len(self.edges)} struts)"

    @property
    def lengths(self):
        """``(m,)`` strut lengths."""
        return np.linalg.norm(self.nodes[self.edges[:, 1]] - self.nodes[self.edges[:, 0]], axis=1)

    @property
    def part_volume(self):
        t = self.part_vertices[self.part_faces]
        return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)

    def relative_density(self, radius):
        """``pi r^2 L / V_part`` (the slender-strut estimate; radius one or per strut)."""
        from starvoronoi.solid.struts import strut_radii

        r = strut_radii(radius, len(self.edges))
        return float(np.sum(np.pi * r**2 * self.lengths) / self.part_volume)

    def solid(self, radius, skin=True, skin_thickness=None):
        """The struts (``radius``, m, one or per strut) and, with ``skin``, the part's skin
        (``skin_thickness``, default the strut diameter, inside the part) as one printable
        :class:`starvoronoi.solid.Solid` cut to the part (:func:`starvoronoi.solid.struts.part_solid`)."""
        from starvoronoi.solid.struts import part_solid, strut_radii

        r = strut_radii(radius, len(self.edges))
        return part_solid(self.nodes, self.edges, r, self.part_vertices, self.part_faces,
                          self.part_faces if skin else None, skin_thickness, self.relative_density(r))

    def export(self, path):
        """Write the struts as an OBJ of polylines (``v`` and ``l`` records)."""
        from pathlib import Path

        path = Path(path)
        if path.suffix.lower() != ".obj":
            raise ValueError(f"struts are written as .obj polylines, got {path.name!r}")
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in self.nodes.tolist()]
        lines += [f"l {u + 1} {w + 1}" for u, w in self.edges.tolist()]
        path.write_text("\n".join(lines) + "\n")


def voronoi_edges(interfaces, interface_sites, kept):
    """``(segments (s, 2) sorted vertex pairs)`` of the interface triangles' edges where at least three
    distinct cells meet and one of the triangles is ``kept`` (module notes, steps 1-2)."""
    half = np.sort(np.stack([interfaces, np.roll(interfaces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, of = np.unique(half, axis=0, return_inverse=True)
    of = of.ravel()
    cells = np.repeat(interface_sites, 3, axis=0)
    pairs = np.unique(np.concatenate([np.column_stack([of, cells[:, 0]]), np.column_stack([of, cells[:, 1]])]),
                      axis=0)
    meeting = np.bincount(pairs[:, 0], minlength=len(edges))
    any_kept = np.zeros(len(edges), dtype=bool)
    np.logical_or.at(any_kept, of, np.repeat(kept, 3))
    return edges[(meeting >= 3) & any_kept]


def join_straight(segments, positions):
    """Struts from segments: chains through degree-2 nodes whose two segments are in line (module notes,
    step 3) become one strut between the chain's ends."""
    n = len(positions)
    degree = np.bincount(segments.ravel(), minlength=n)
    ends = np.concatenate([segments, segments[:, ::-1]])
    index = np.concatenate([np.arange(len(segments))] * 2)
    order = np.argsort(ends[:, 0], kind="stable")
    ends, index = ends[order], index[order]
    first = np.searchsorted(ends[:, 0], np.arange(n))
    two = np.flatnonzero(degree == 2)
    a, b = ends[first[two], 1], ends[first[two] + 1, 1]
    u, w = positions[a] - positions[two], positions[b] - positions[two]
    cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    through = cos <= -np.cos(STRAIGHT)
    links = np.column_stack([index[first[two[through]]], index[first[two[through]] + 1]])
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(len(segments),) * 2)
    count, chain = connected_components(graph, directed=False)
    joint = np.ones(n, dtype=bool)
    joint[two[through]] = False
    struts = np.full((count, 2), -1, dtype=np.int64)
    for (p, q), c in zip(segments, chain):  # each chain has exactly two ends at joints
        for v in (p, q):
            if joint[v]:
                struts[c, 0 if struts[c, 0] < 0 else 1] = v
    return struts


def infill_struts(diagram, kept, part_vertices, part_faces):
    """:meth:`GradedInfill.struts` (module notes): the struts of a bounded ``diagram`` whose interface
    triangles ``kept`` are kept, in the part ``(part_vertices, part_faces)``."""
    segments = voronoi_edges(diagram.interfaces, diagram.interface_sites, kept)
    if len(segments) == 0:
        raise ValueError("the infill has no Voronoi edges inside the part (no point where three kept cells meet)")
    struts = join_straight(segments, diagram.vertices)
    used, inverse = np.unique(struts, return_inverse=True)
    return InfillStruts(diagram.vertices[used], inverse.reshape(-1, 2), part_vertices, part_faces)
