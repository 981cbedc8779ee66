"""Face records: convex planar polygons with the planes of their vertices and edges.

The cell kernels (``_faces.piece_faces``, ``select_faces``) return them as positional tuples; here they
get names (:class:`FaceRecords`), and the domain's own faces are written in the same form.
"""

from dataclasses import dataclass

import numpy as np

from ._threads import item_ranges, map_ranges


@dataclass
class FaceRecords:
    """Polygons ``k`` on rows ``start[k]:start[k + 1]`` (the kernels' tuple, in this order).

    ``start (nf + 1,)`` first row of each face and the end; per row: ``points (rows, 3)``, ``vertex_planes
    (rows, 3)`` three plane ids through the point, ``edge_planes (rows,)`` the plane across the edge from the
    point to the next (the neighbouring face's); per face: ``plane (nf,)`` its plane id, ``cone (nf,)`` the
    global cone of its piece (-1 for a domain face), ``normal (nf, 3)`` its outward unit normal.
    """

    start: np.ndarray
    points: np.ndarray
    vertex_planes: np.ndarray
    edge_planes: np.ndarray
    plane: np.ndarray
    cone: np.ndarray
    normal: np.ndarray

    def arrays(self):
        """The arrays in the order the kernels take and return them."""
        return (self.start, self.points, self.vertex_planes, self.edge_planes, self.plane, self.cone,
                self.normal)

    def __len__(self):
        return len(self.plane)

    @classmethod
    def concatenate(cls, parts):
        """One record of the faces of ``parts``, in order."""
        return cls(*concatenate_polygons([part.arrays() for part in parts], 3))


def concatenate_polygons(parts, n_row_columns):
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


def domain_faces(domain):
    """The domain's faces as face records (plane ids as the construction names them, ``planes``)."""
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
    return FaceRecords(start, corners.reshape(-1, 3).copy(), vpl, epl, plane,
                       np.full(len(tri), -1, dtype=np.int64), normal)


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
    return FaceRecords(start, corner[loops.ravel()], corner_planes[loops.ravel()], epl, plane,
                       np.full(6, -1, dtype=np.int64), normal)
