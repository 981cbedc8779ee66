"""The closed-form planes of the construction and their integer ids (the plane vocabulary).

Every plane the diagram is built from has an id, and a vertex is defined by the ids of three of its planes
(``Diagram.vertex_planes``). Ids run in three kinds, numbered one after the other:

* ``PLANE_BOUNDARY`` ``[0, n_boundary)``: the six planes of the construction's box (``-x, +x, -y, +y, -z,
  +z``), then the domain's planes (``Domain.plane_normals``; a box domain has only the six);
* ``PLANE_SEPARATOR`` ``[n_boundary, n_boundary + n_separators)``: the cone separators, one per metric edge
  of each site, through the site (``ConeTables.sep_site/sep_edge``);
* ``PLANE_BISECTOR``: the bisector ``d_a - d_b = 0`` of the global cones ``a`` and ``b`` (of two sites),
  numbered ``n_boundary + n_separators + a * n_cones + b``.

:class:`PlaneTable` turns ids back into coefficients; the Numba kernels read the same tables
(``PlaneTable.kernel_tables``, ``_planes.plane_of``).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._planes import plane_coefficients
from .cones import ConeTables

PLANE_BOUNDARY, PLANE_SEPARATOR, PLANE_BISECTOR = 0, 1, 2
"""The kinds of plane id (``PlaneIds.kind``)."""


@dataclass
class PlaneIds:
    """The integer naming of every closed-form plane (module notes); ``kind``/``separator``/
    ``bisector_cones`` decode ids."""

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


def box_face_planes(box):
    """Plane id (0..5: -x, +x, -y, +y, -z, +z) of each triangle of a ``Box``."""
    corners = box.vertices[box.faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    axis = np.argmax(np.abs(normal), axis=1)
    return (2 * axis + (normal[np.arange(len(normal)), axis] > 0)).astype(np.int64)
