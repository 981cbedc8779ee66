"""Domains that bound a diagram: closed, outward-oriented triangle meshes."""

import numpy as np
from scipy.spatial import ConvexHull, cKDTree

from starvoronoi import config
from starvoronoi.geometry.clusters import components
from starvoronoi.geometry.coplanar import edge_heights, snap_coplanar, snap_to_mirror_planes, triangle_planes
from starvoronoi.geometry.mesh_checks import validate_closed_mesh
from starvoronoi.geometry.triangles import (
    find_self_intersections,
    min_distance_to_triangles,
    winding_numbers,
)


class Domain:
    """A closed, outward-oriented, manifold triangle mesh, convex or not.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Vertex positions, in length units.
    faces : (F, 3) array_like of int
        Triangles, counter-clockwise seen from outside.
    coplanar_tolerance : float, optional
        Relative distance (x the domain's bounding-box diagonal) within which neighbouring triangles count
        as one flat face: its vertices are moved onto one plane (``geometry.coplanar``), so that float32
        mesh files (STL, Blender: rotated flat faces are coplanar only to about 6e-8 of their coordinates)
        give closed cells; coordinates within it of 0 are made 0, and coordinates within it of each other in
        magnitude equal (``geometry.coplanar.snap_to_mirror_planes``: float32 rounds the points of a part
        modelled about the origin on its mirror planes, where lattice bisectors lie). Default
        ``config.COPLANAR_TOLERANCE`` (1e-6); 0 keeps the vertices as given.

    Raises
    ------
    ValueError
        If the arrays are malformed, the mesh is not closed, manifold and
        consistently oriented, it encloses no positive volume (faces oriented
        inward), or two triangles without a common vertex cross each other.
        Coplanar overlaps and crossings between triangles sharing a vertex are
        not detected.

    Attributes
    ----------
    vertices : (V, 3) float64 array
        The vertices, nearly flat faces made flat (see ``coplanar_tolerance``).
    faces : (F, 3) int64 array
    flattened : int
        How many vertices were moved to make nearly flat faces flat (or nearly zero coordinates zero).
    volume : float
        Enclosed volume, in length units cubed.
    bounds : tuple of two (3,) float arrays
        Lowest and highest corner of the axis-aligned bounding box.
    is_convex : bool
        Every vertex lies on or behind every face plane (within tolerance).
    plane_normals : (P, 3) float64 array
        Unit outward normals of the distinct supporting planes.
    plane_offsets : (P,) float64 array
        ``b`` in the plane equation ``n . x + b = 0``.
    face_plane : (F,) int64 array
        Plane index of each triangle; coplanar triangles (same unit normal and
        offset within tolerance relative to the domain size) share one.
    is_box : bool
        False; True for :class:`Box`.

    All arrays are read-only.
    """

    is_box = False

    def __init__(self, vertices, faces, coplanar_tolerance=None):
        mesh = validate_closed_mesh(vertices, faces, "domain")
        if len(mesh.faces) > config.MAX_DOMAIN_TRIANGLES:
            raise ValueError(
                f"domain has {len(mesh.faces)} triangles, more than "
                f"config.MAX_DOMAIN_TRIANGLES = {config.MAX_DOMAIN_TRIANGLES}"
            )
        if coplanar_tolerance is None:
            coplanar_tolerance = config.COPLANAR_TOLERANCE
        if not (isinstance(coplanar_tolerance, (int, float, np.floating)) and 0 <= coplanar_tolerance <= 1e-3):
            raise ValueError(f"coplanar_tolerance must be a number from 0 to 1e-3, got {coplanar_tolerance!r}")
        self._scale = float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
        self.vertices, self.flattened = mesh.vertices, 0
        if coplanar_tolerance > 0:
            zeroed = snap_to_mirror_planes(mesh.vertices, coplanar_tolerance * self._scale)
            self.vertices = snap_coplanar(zeroed, mesh.faces, mesh.face_edges, coplanar_tolerance * self._scale)
            self.flattened = int(np.count_nonzero(np.any(self.vertices != mesh.vertices, axis=1)))
        self.faces = mesh.faces
        self._corners = self.vertices[self.faces]
        self.bounds = (self.vertices.min(axis=0), self.vertices.max(axis=0))

        a, b, c = self._corners[:, 0], self._corners[:, 1], self._corners[:, 2]
        # Divergence theorem: signed volumes of tetrahedra with a common apex at
        # the box centre (near the mesh, so little cancellation).
        centre = 0.5 * (self.bounds[0] + self.bounds[1])
        self.volume = float(np.einsum("ij,ij->i", a - centre, np.cross(b - centre, c - centre)).sum() / 6.0)
        if self.volume <= config.DEGENERATE_REL_SIZE * self._scale**3:
            raise ValueError(
                f"domain faces are oriented inward (enclosed volume {self.volume:.6g} is not positive)"
            )
        crossings = find_self_intersections(
            self.vertices, self.faces, config.DEGENERATE_REL_SIZE * self._scale
        )
        if len(crossings):
            i, j = crossings[0]
            raise ValueError(f"domain mesh self-intersects: triangles {i} and {j} cross")

        normals, offsets = triangle_planes(self._corners)[:2]
        self.face_plane = _group_planes(normals, offsets / self._scale)
        self.plane_normals, self.plane_offsets = _mean_planes(normals, offsets, self.face_plane)
        # Locally convex everywhere and as large as its hull: the same as every
        # vertex lying behind every face plane, in O(F log F) instead of O(F V).
        self.is_convex = _is_locally_convex(
            self.vertices, self.faces, mesh.face_edges, normals, offsets, config.DEGENERATE_REL_SIZE * self._scale
        ) and (
            abs(ConvexHull(self.vertices).volume - self.volume) <= config.DEGENERATE_REL_SIZE * self._scale**3
        )
        for array in (self.vertices, self.faces, self.plane_normals, self.plane_offsets, self.face_plane,
                      *self.bounds):
            array.flags.writeable = False

    def __repr__(self):
        return f"{type(self).__name__}({len(self.vertices)} vertices, {len(self.faces)} faces)"

    def contains(self, points):
        """Whether points lie inside, by generalized winding number.

        Parameters
        ----------
        points : (n, 3) array_like

        Returns
        -------
        (n,) bool array
            Winding number above 1/2; unspecified for points on the boundary.
        """
        return winding_numbers(self._as_points(points), self._corners) > 0.5

    def distance_to_boundary(self, points):
        """Unsigned Euclidean distance from points to the boundary surface.

        Parameters
        ----------
        points : (n, 3) array_like

        Returns
        -------
        (n,) float array
            In length units.
        """
        return min_distance_to_triangles(self._as_points(points), self._corners)

    def translated(self, shift):
        """The same domain moved by ``shift`` (length units), without validating it again.

        Everything derived from the mesh moves with it, so the translated domain has the same planes
        (``face_plane`` is kept, offsets follow ``n . (x - shift) + b``), which re-validation could regroup
        differently within tolerance.
        """
        shift = np.asarray(shift, dtype=np.float64)
        if shift.shape != (3,) or not np.all(np.isfinite(shift)):
            raise ValueError(f"shift must be 3 finite numbers, got {shift!r}")
        moved = object.__new__(type(self))
        moved.__dict__.update(self.__dict__)
        moved.vertices = self.vertices + shift
        moved._corners = moved.vertices[self.faces]
        moved.bounds = (self.bounds[0] + shift, self.bounds[1] + shift)
        # recomputed from the moved corners rather than shifted: near the origin the offsets carry less
        # rounding than ``n . shift`` would add
        moved.plane_normals, moved.plane_offsets = _mean_planes(*triangle_planes(moved._corners)[:2], self.face_plane)
        if self.is_box:
            moved.lo, moved.hi = self.lo + shift, self.hi + shift
        for name in ("vertices", "plane_normals", "plane_offsets", "lo", "hi"):
            if hasattr(moved, name):
                getattr(moved, name).flags.writeable = False
        for array in moved.bounds:
            array.flags.writeable = False
        return moved

    @staticmethod
    def _as_points(points):
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be an (n, 3) array, got shape {points.shape}")
        return points


def _is_locally_convex(vertices, faces, face_edges, normals, offsets, tolerance):
    """Whether across every edge each face's far vertex lies on or behind the other face's plane.

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    face_edges : (F, 3) int array
        Edge index of each half-edge ``(faces[f, k], faces[f, (k + 1) % 3])``.
    normals : (F, 3) float array
        Unit outward face normals.
    offsets : (F,) float array
        Face plane offsets ``b`` in ``n . x + b = 0``.
    tolerance : float
        Absolute height above a plane still counted as on it.

    Returns
    -------
    bool
    """
    _, _, height_1, height_2 = edge_heights(vertices, faces, face_edges, normals, offsets)
    return bool(np.all(height_1 <= tolerance) and np.all(height_2 <= tolerance))


def _mean_planes(normals, offsets, face_plane):
    """Each plane as the mean of its triangles' planes (which agree within tolerance)."""
    count = np.bincount(face_plane)
    plane_normals = np.stack([np.bincount(face_plane, weights=normals[:, k]) for k in range(3)], axis=1)
    return (plane_normals / np.linalg.norm(plane_normals, axis=1, keepdims=True),
            np.bincount(face_plane, weights=offsets) / count)


def _group_planes(normals, scaled_offsets):
    """Index triangles by supporting plane, merging planes equal within tolerance.

    Parameters
    ----------
    normals : (F, 3) float array
        Unit normals.
    scaled_offsets : (F,) float array
        Plane offsets divided by the domain size.

    Returns
    -------
    (F,) int64 array
        Plane index per triangle, numbered by first appearance.
    """
    features = np.column_stack([normals, scaled_offsets])
    tolerance = config.PLANE_TOLERANCE
    # Rounding to cells of half the tolerance collapses the many triangles of one
    # plane to a few keys; a k-d tree then merges keys closer than the tolerance
    # (a plane's triangles may straddle a cell border).
    keys, key_of_face = np.unique(np.round(features / (tolerance / 2.0)), axis=0, return_inverse=True)
    key_of_face = key_of_face.ravel()
    representatives = features[np.unique(key_of_face, return_index=True)[1]]
    pairs = cKDTree(representatives).query_pairs(3.0 * tolerance, output_type="ndarray")
    group_of_key = components(pairs, len(keys))
    group = group_of_key[key_of_face]
    # Renumber by first appearance so that plane indices follow face order.
    _, first_face, plane_of_group = np.unique(group, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first_face))
    return rank[plane_of_group.ravel()].astype(np.int64)


class Box(Domain):
    """An axis-aligned box, triangulated as 12 outward triangles.

    Parameters
    ----------
    lo, hi : (3,) array_like
        Lowest and highest corner, in length units; ``lo < hi`` componentwise.

    Attributes
    ----------
    lo, hi : (3,) float64 arrays
    is_box : bool
        True.
    """

    is_box = True

    def __init__(self, lo, hi):
        try:
            lo = np.array(lo, dtype=np.float64)
            hi = np.array(hi, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"box corners lo and hi must be 3 numbers each, got {lo!r} and {hi!r}") from None
        if lo.shape != (3,) or hi.shape != (3,):
            raise ValueError(f"box corners must have shape (3,), got {lo.shape} and {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("box corners must be finite")
        if not np.all(lo < hi):
            raise ValueError(f"box needs lo < hi componentwise, got lo={lo} and hi={hi}")
        # Corner index bits: x = bit 0, y = bit 1, z = bit 2.
        corners = np.array([[(hi if (k >> axis) & 1 else lo)[axis] for axis in range(3)] for k in range(8)])
        quads = [
            (0, 2, 3, 1),  # z = lo
            (4, 5, 7, 6),  # z = hi
            (0, 1, 5, 4),  # y = lo
            (2, 6, 7, 3),  # y = hi
            (0, 4, 6, 2),  # x = lo
            (1, 3, 7, 5),  # x = hi
        ]
        faces = [tri for p, q, r, s in quads for tri in ((p, q, r), (p, r, s))]
        super().__init__(corners, faces)
        self.lo = lo
        self.hi = hi
        self.lo.flags.writeable = False
        self.hi.flags.writeable = False
