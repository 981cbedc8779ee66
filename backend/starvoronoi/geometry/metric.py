"""Star-shaped polyhedral metrics (math.md §1).

A metric is a closed triangle mesh around the origin whose radial projection
covers the unit sphere exactly once. Each face ``(a, b, c)`` spans a cone; a
vector ``x`` in that cone has cone coordinates ``w = [a b c]^-1 x >= 0`` and
distance ``d(x) = w_a + w_b + w_c``.
"""

import numpy as np
from scipy.spatial import ConvexHull

from starvoronoi import config
from starvoronoi.geometry.mesh_checks import validate_closed_mesh
from starvoronoi.geometry.triangles import point_triangle_distances, signed_solid_angles

_CHUNK_PAIRS = 1_000_000
"""Point-face pairs evaluated at once by :meth:`Metric.distance` (bounds memory)."""


def _axis_rotations(euler):
    """The three elementary rotations and their derivatives, for ``euler = (alpha, beta, gamma)``.

    Returns
    -------
    rotations, derivatives : (3, 3, 3) float arrays
        ``rotations[k]`` is the rotation about axis ``k`` (x, y, z) by ``euler[k]``;
        ``derivatives[k]`` its derivative with respect to ``euler[k]``.
    """
    euler = np.asarray(euler, dtype=np.float64)
    if euler.shape != (3,) or not np.all(np.isfinite(euler)):
        raise ValueError(f"euler must be 3 finite angles in radians, got {euler!r}")
    rotations = np.empty((3, 3, 3))
    derivatives = np.zeros((3, 3, 3))
    for axis, angle in enumerate(euler):
        cos, sin = np.cos(angle), np.sin(angle)
        # Indices of the plane the rotation acts in, in right-handed order.
        i, j = (axis + 1) % 3, (axis + 2) % 3
        rotations[axis] = np.eye(3)
        rotations[axis][[i, i, j, j], [i, j, i, j]] = cos, -sin, sin, cos
        derivatives[axis][[i, i, j, j], [i, j, i, j]] = -sin, -cos, cos, -sin
    return rotations, derivatives


def euler_matrix(euler):
    """Rotation matrix of extrinsic x-y-z Euler angles.

    Parameters
    ----------
    euler : (3,) array_like
        ``(alpha, beta, gamma)`` in radians: rotate about the fixed x axis by
        ``alpha``, then the fixed y axis by ``beta``, then the fixed z axis by
        ``gamma``.

    Returns
    -------
    (3, 3) float array
        ``R = Rz(gamma) @ Ry(beta) @ Rx(alpha)``; a column vector ``x`` maps to ``R @ x``.
    """
    (rx, ry, rz), _ = _axis_rotations(euler)
    return rz @ ry @ rx


def euler_matrix_derivative(euler):
    """Derivative of :func:`euler_matrix` with respect to each angle.

    Parameters
    ----------
    euler : (3,) array_like
        ``(alpha, beta, gamma)`` in radians.

    Returns
    -------
    (3, 3, 3) float array
        ``[k]`` is ``dR / d euler[k]``, per radian.
    """
    (rx, ry, rz), (drx, dry, drz) = _axis_rotations(euler)
    return np.stack([rz @ ry @ drx, rz @ dry @ rx, drz @ ry @ rx])


class Metric:
    """A star-shaped polyhedral metric: a closed triangle mesh around the origin.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Vertex positions relative to the site, in length units.
    faces : (F, 3) array_like of int
        Triangles, counter-clockwise seen from outside (outward normals).

    Raises
    ------
    ValueError
        If the arrays are malformed, the mesh is not closed, manifold and
        consistently oriented, the origin is not strictly inside, or the mesh is
        not star-shaped with respect to the origin (some ray from the origin would
        cross the surface more than once or graze a face).

    Attributes
    ----------
    vertices : (V, 3) float64 array
    faces : (F, 3) int64 array
    face_inverse : (F, 3, 3) float64 array
        Inverse of the column matrix ``[a b c]`` of each face: ``w = face_inverse[f] @ x``
        are the cone coordinates of ``x``; ``x`` is in cone ``f`` iff ``w >= 0``,
        and then ``distance(x) = w.sum()``.
    edges : (E, 2) int64 array
        Unique undirected edges (each row sorted).
    face_edges : (F, 3) int64 array
        ``face_edges[f, k]`` indexes ``edges`` for ``(faces[f, k], faces[f, (k + 1) % 3])``.
    r_min : float
        Smallest Euclidean distance from the origin to the surface.
    r_max : float
        Largest vertex norm (the largest distance from the origin to the surface).

    All arrays are read-only.
    """

    def __init__(self, vertices, faces):
        mesh = validate_closed_mesh(vertices, faces, "metric")
        if len(mesh.vertices) > config.MAX_METRIC_VERTICES:
            raise ValueError(
                f"metric has {len(mesh.vertices)} vertices, more than "
                f"config.MAX_METRIC_VERTICES = {config.MAX_METRIC_VERTICES}"
            )
        corners = mesh.vertices[mesh.faces]
        a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
        self._check_star_shaped(mesh.vertices, a, b, c)

        self.vertices = mesh.vertices
        self.faces = mesh.faces
        self.edges = mesh.edges
        self.face_edges = mesh.face_edges
        self.face_inverse = np.ascontiguousarray(np.linalg.inv(corners.transpose(0, 2, 1)))
        self.r_min = float(point_triangle_distances(np.zeros(3), a, b, c).min())
        self.r_max = float(np.linalg.norm(self.vertices, axis=1).max())
        for array in (self.vertices, self.faces, self.edges, self.face_edges, self.face_inverse):
            array.flags.writeable = False

    @staticmethod
    def _check_star_shaped(vertices, a, b, c):
        """Raise unless the faces' radial projections cover the unit sphere exactly once.

        With a closed, consistently oriented mesh, total signed solid angle ``4 pi``
        means the projection covers the sphere once counting signs; every face also
        having positive orientation from the origin rules out folds.
        """
        scale = np.linalg.norm(vertices, axis=1).max()
        surface_distance = point_triangle_distances(np.zeros(3), a, b, c)
        if surface_distance.min() <= config.DEGENERATE_REL_SIZE * scale:
            raise ValueError(
                f"metric origin is not strictly inside: it lies on face {int(np.argmin(surface_distance))}"
            )
        total = signed_solid_angles(a, b, c).sum()
        if abs(total + 4.0 * np.pi) <= config.SOLID_ANGLE_TOLERANCE:
            raise ValueError("metric faces are oriented inward (total solid angle is -4 pi)")
        if abs(total - 4.0 * np.pi) > config.SOLID_ANGLE_TOLERANCE:
            raise ValueError(
                f"metric origin is not inside the mesh (total solid angle {total:.6g} instead of 4 pi)"
            )
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        limit = config.DEGENERATE_REL_SIZE * np.prod(np.linalg.norm([a, b, c], axis=2), axis=0)
        if np.any(det <= limit):
            f = int(np.argmax(det <= limit))
            where = "on its outer side" if det[f] < -limit[f] else "in its plane"
            raise ValueError(
                f"metric is not star-shaped with respect to the origin: face {f} has the origin {where}"
            )

    def __repr__(self):
        return f"Metric({len(self.vertices)} vertices, {len(self.faces)} faces)"

    @property
    def radii(self):
        """(V,) float array: Euclidean norm of each vertex."""
        return np.linalg.norm(self.vertices, axis=1)

    @property
    def directions(self):
        """(V, 3) float array: unit vector along each vertex's ray."""
        return self.vertices / self.radii[:, None]

    def distance(self, points):
        """Star-shaped distance of vectors from the origin (math.md §1).

        Parameters
        ----------
        points : (n, 3) array_like
            Vectors relative to the site, in length units.

        Returns
        -------
        (n,) float array
            Dimensionless distance: 1 on the metric's surface, positively
            homogeneous, 0 at the origin.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be an (n, 3) array, got shape {points.shape}")
        out = np.empty(len(points))
        step = max(1, _CHUNK_PAIRS // len(self.faces))
        for start in range(0, len(points), step):
            w = np.einsum("fij,nj->nfi", self.face_inverse, points[start : start + step])
            # The containing cone has all w >= 0, every other cone some w < 0;
            # at a cone boundary both candidates give the same distance.
            cone = np.argmax(w.min(axis=2), axis=1)
            out[start : start + step] = w[np.arange(len(cone)), cone].sum(axis=1)
        return out

    def rotated(self, euler):
        """A new Metric rotated by Euler angles.

        Parameters
        ----------
        euler : (3,) array_like
            ``(alpha, beta, gamma)`` in radians, extrinsic rotations about the
            fixed x, then y, then z axis: ``R = Rz(gamma) @ Ry(beta) @ Rx(alpha)``
            (:func:`euler_matrix`); new vertices are ``vertices @ R.T``.

        Returns
        -------
        Metric
            Same faces; its distance satisfies ``d_R(R x) = d(x)``.
        """
        return Metric(self.vertices @ euler_matrix(euler).T, self.faces)

    def with_radii(self, radii):
        """A new Metric whose vertex ``k`` is moved along its ray to distance ``radii[k]``.

        Parameters
        ----------
        radii : (V,) array_like
            New vertex norms, in length units, all positive.

        Returns
        -------
        Metric

        Raises
        ------
        ValueError
            If ``radii`` has the wrong shape or a non-positive entry, or the
            result is not star-shaped.
        """
        radii = np.asarray(radii, dtype=np.float64)
        if radii.shape != (len(self.vertices),):
            raise ValueError(f"radii must have shape ({len(self.vertices)},), got {radii.shape}")
        if not np.all(np.isfinite(radii) & (radii > 0.0)):
            raise ValueError("radii must be finite and positive")
        return Metric(self.directions * radii[:, None], self.faces)

    @classmethod
    def tetrahedron(cls):
        """Regular tetrahedron, vertices at distance 1."""
        return cls._from_convex_points(np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3))

    @classmethod
    def octahedron(cls):
        """Regular octahedron with vertices ``±e_i``; its distance is the L1 norm."""
        return cls._from_convex_points(np.vstack([np.eye(3), -np.eye(3)]))

    @classmethod
    def cube(cls):
        """Cube with vertices ``(±1, ±1, ±1) / sqrt(3)``, each square split into two triangles."""
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return cls._from_convex_points(corners / np.sqrt(3))

    @classmethod
    def icosahedron(cls):
        """Regular icosahedron, vertices at distance 1."""
        phi = (1.0 + np.sqrt(5.0)) / 2.0
        points = []
        # Cyclic permutations of (0, ±1, ±phi).
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                base = np.array([0.0, s1, s2 * phi])
                points.extend(np.roll(base, shift) for shift in range(3))
        points = np.array(points)
        return cls._from_convex_points(points / np.linalg.norm(points, axis=1, keepdims=True))

    @classmethod
    def subdivided_octahedron(cls):
        """Once-subdivided octahedron: 6 + 12 edge midpoints, 32 faces, vertices at distance 1."""
        octa = cls.octahedron()
        vertices = list(octa.vertices)
        midpoint_of_edge = {}
        for u, v in octa.edges:
            midpoint_of_edge[(u, v)] = midpoint_of_edge[(v, u)] = len(vertices)
            mid = octa.vertices[u] + octa.vertices[v]
            vertices.append(mid / np.linalg.norm(mid))
        faces = []
        for a, b, c in octa.faces:
            ab, bc, ca = midpoint_of_edge[(a, b)], midpoint_of_edge[(b, c)], midpoint_of_edge[(c, a)]
            faces += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        return cls(np.array(vertices), np.array(faces))

    @classmethod
    def _from_convex_points(cls, points):
        """Metric on the convex hull of points around the origin, faces turned outward."""
        faces = ConvexHull(points).simplices
        corners = points[faces]
        inward = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) < 0
        faces[inward] = faces[inward][:, ::-1]
        return cls(points, faces)


def metrics_per_site(metrics, n_sites):
    """One :class:`Metric` per site from ``metrics`` (one for all sites, or a sequence of ``n_sites``).

    Raises
    ------
    ValueError
        For a wrong count or an entry that is not a ``Metric``.
    """
    if isinstance(metrics, Metric):
        return [metrics] * n_sites
    try:
        metrics = list(metrics)
    except TypeError:
        raise ValueError(f"metrics must be a starvoronoi.Metric or a sequence of {n_sites} Metric, got "
                         f"{type(metrics).__name__}") from None
    # entries first: a (vertices, faces) pair is not two metrics
    for k, m in enumerate(metrics):
        if not isinstance(m, Metric):
            raise ValueError(f"metrics[{k}] is a {type(m).__name__}, not a starvoronoi.Metric (from vertices "
                             "and faces: starvoronoi.Metric(vertices, faces))")
    if len(metrics) != n_sites:
        raise ValueError(f"got {len(metrics)} metrics for {n_sites} sites: give one, or one per site")
    return metrics
