"""The ``Diagram``: the bounded diagram's mesh, what each vertex is, and its derivatives."""

from dataclasses import dataclass, field

import numpy as np

from starvoronoi.geometry.domain import Domain

from . import jacobian as derivatives
from .planes import PlaneTable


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
    planes: PlaneTable = field(repr=False)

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
        from starvoronoi.io import write_mesh  # meshio is loaded only when something is saved

        tris, labels = [], []
        for i in range(len(self.sites)):
            surface = self.cell_surface(i)
            tris.append(surface)
            labels.append(np.full(len(surface), i, dtype=np.int64))
        write_mesh(path, self.vertices, np.vstack(tris), np.concatenate(labels))

    def jacobian(self):
        """Sparse ``(3 nv, 3 n + sum_i 3 V_i)`` d(vertices)/d(sites, metric vertices) (api.md; ``jacobian.py``)."""
        return derivatives.jacobian(self)

    def domain_jacobian(self):
        """Sparse ``(3 nv, 3 D)`` d(vertices)/d(domain vertices) (``jacobian.domain_jacobian``): each
        vertex follows the plane of the domain triangle it lies in, as for a domain built with
        ``coplanar_tolerance=0`` (moves smaller than the tolerance would otherwise be flattened away)."""
        return derivatives.domain_jacobian(self)

    def parameter_jacobian(self, base_metrics, euler, radii=None):
        """Sparse ``(3 nv, 6 n + sum_i V_i)`` d(vertices)/d(sites, Euler angles, radii) for metrics
        ``base_i.with_radii(radii_i).rotated(euler_i)`` (``jacobian.parameter_jacobian``)."""
        return derivatives.parameter_jacobian(self, base_metrics, euler, radii)
