"""Validation of points and of closed triangle meshes, shared by sites, metrics and domains.

Every check raises ``ValueError`` with a message that names the problem and the
offending face, edge or vertex, so users can fix their input.
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi import config
from starvoronoi.geometry.clusters import components


@dataclass(frozen=True)
class ClosedMesh:
    """A validated closed, manifold, consistently oriented triangle mesh.

    Attributes
    ----------
    vertices : (V, 3) float64 array
    faces : (F, 3) int64 array
    edges : (E, 2) int64 array
        Unique undirected edges, each row sorted ascending, rows sorted.
    face_edges : (F, 3) int64 array
        ``face_edges[f, k]`` indexes ``edges`` for the edge
        ``(faces[f, k], faces[f, (k + 1) % 3])``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    edges: np.ndarray
    face_edges: np.ndarray


def as_point_array(points, what):
    """``points`` as a C-contiguous float64 ``(n, 3)`` array with ``n >= 1``, all finite.

    Raises
    ------
    ValueError
        Naming ``what`` (e.g. ``"sites"``): not numbers, complex, ragged, wrong shape, empty, NaN or inf.
    """
    try:
        points = np.array(points)
    except (TypeError, ValueError) as error:  # ragged nested lists
        raise ValueError(f"{what} must be an (n, 3) array of numbers: {error}") from None
    if np.iscomplexobj(points):
        raise ValueError(f"{what} must be real coordinates, got complex numbers")
    try:
        points = np.ascontiguousarray(points, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} must be an (n, 3) array of numbers: {error}") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{what} must have shape (n, 3), got {points.shape}")
    if len(points) == 0:
        raise ValueError(f"{what} is empty: at least one point is needed")
    if not np.all(np.isfinite(points)):
        k = int(np.flatnonzero(~np.all(np.isfinite(points), axis=1))[0])
        raise ValueError(f"{what} contain NaN or infinite coordinates (row {k})")
    return points


def as_mesh_arrays(vertices, faces, what):
    """Convert to float64 ``(V, 3)`` / int64 ``(F, 3)`` C-contiguous arrays, checking form.

    Parameters
    ----------
    vertices : array_like, (V, 3)
    faces : array_like, (F, 3), integer
    what : str
        Name of the object for error messages, e.g. ``"metric"``.

    Returns
    -------
    vertices : (V, 3) float64 array
    faces : (F, 3) int64 array

    Raises
    ------
    ValueError
        Wrong shape or dtype, NaN/inf coordinates, face index out of range.
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.dtype.kind not in "iuf":
        raise ValueError(
            f"{what} vertices must be a (V, 3) array of numbers, got shape {vertices.shape} "
            f"and dtype {vertices.dtype}"
        )
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValueError(
            f"{what} faces must be a (F, 3) array of integers, got shape {faces.shape} "
            f"and dtype {faces.dtype}"
        )
    if len(faces) == 0:
        raise ValueError(f"{what} has no faces")
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if not np.all(np.isfinite(vertices)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))[0])
        raise ValueError(f"{what} vertex {bad} has a NaN or infinite coordinate")
    out_of_range = (faces < 0) | (faces >= len(vertices))
    if np.any(out_of_range):
        f, k = (int(i) for i in np.argwhere(out_of_range)[0])
        raise ValueError(
            f"{what} face {f} refers to vertex {faces[f, k]}, out of range for {len(vertices)} vertices"
        )
    return vertices, faces


def _check_magnitude(vertices, what):
    """Coordinates small enough, and a mesh large enough, that the areas and volumes computed from them stay
    finite and nonzero."""
    too_large = np.abs(vertices) > config.MAX_COORDINATE
    if np.any(too_large):
        v, axis = (int(i) for i in np.argwhere(too_large)[0])
        raise ValueError(
            f"{what} vertex {v} has coordinate {vertices[v, axis]:.3g}, beyond config.MAX_COORDINATE = "
            f"{config.MAX_COORDINATE:g} (areas and volumes would overflow); choose a larger unit of length"
        )
    extent = float(np.max(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0
    if extent < config.MIN_EXTENT:
        raise ValueError(
            f"{what} is {extent:.3g} across, below config.MIN_EXTENT = {config.MIN_EXTENT:g} (areas and volumes "
            "would underflow); choose a smaller unit of length"
        )


def validate_closed_mesh(vertices, faces, what):
    """Check that a triangle mesh is closed, manifold and consistently oriented.

    Coplanar neighbouring faces are allowed. Geometric self-intersection and the
    direction of the orientation (outward or inward) are left to the caller.

    Parameters
    ----------
    vertices : array_like, (V, 3)
    faces : array_like, (F, 3), integer
    what : str
        Name of the object for error messages, e.g. ``"metric"``.

    Returns
    -------
    ClosedMesh

    Raises
    ------
    ValueError
        Bad arrays (see :func:`as_mesh_arrays`), a coordinate beyond
        ``config.MAX_COORDINATE``, a mesh smaller than ``config.MIN_EXTENT``, a degenerate (zero-area) face, an unused
        vertex, an edge not shared by exactly two faces, two faces traversing an
        edge in the same direction, or a vertex whose faces do not form a single
        fan.
    """
    vertices, faces = as_mesh_arrays(vertices, faces, what)
    _check_magnitude(vertices, what)
    _check_nondegenerate(vertices, faces, what)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    if not np.all(used):
        raise ValueError(f"{what} vertex {int(np.flatnonzero(~used)[0])} is not used by any face")

    # Half-edge h = 3 f + k runs from faces[f, k] to faces[f, (k + 1) % 3].
    directed = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    undirected = np.sort(directed, axis=1)
    # One int64 key per edge: a 1-D unique is much faster than a row-wise one.
    keys, edge_of_half, uses = np.unique(
        undirected[:, 0] * len(vertices) + undirected[:, 1], return_inverse=True, return_counts=True
    )
    edges = np.stack([keys // len(vertices), keys % len(vertices)], axis=1)
    if np.any(uses > 2):
        e = int(np.argmax(uses > 2))
        raise ValueError(
            f"{what} mesh is not manifold: edge {tuple(edges[e].tolist())} is shared by {uses[e]} faces"
        )
    if np.any(uses < 2):
        e = int(np.argmax(uses < 2))
        raise ValueError(
            f"{what} mesh is not closed: edge {tuple(edges[e].tolist())} belongs to only one face"
        )
    # Each edge now has two half-edges; sorting by edge puts them next to each other.
    order = np.argsort(edge_of_half, kind="stable")
    first, second = order[0::2], order[1::2]
    same_direction = directed[first, 0] == directed[second, 0]
    if np.any(same_direction):
        i = int(np.argmax(same_direction))
        raise ValueError(
            f"{what} mesh has inconsistent orientation: faces {first[i] // 3} and {second[i] // 3} "
            f"both traverse edge {tuple(directed[first[i]].tolist())} in the same direction"
        )
    _check_single_fans(faces, first, second, what)
    return ClosedMesh(vertices, faces, edges, edge_of_half.reshape(-1, 3).astype(np.int64))


def _check_nondegenerate(vertices, faces, what):
    """Raise if a face repeats a vertex or has (relatively) zero area."""
    scale = np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))
    corners = vertices[faces]
    doubled_area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    repeats = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    degenerate = repeats | (doubled_area <= config.DEGENERATE_REL_SIZE * scale**2)
    if np.any(degenerate):
        raise ValueError(f"{what} face {int(np.argmax(degenerate))} is degenerate (zero area)")


def _check_single_fans(faces, first, second, what):
    """Raise unless the faces around every vertex form one fan.

    Corners ``3 f + k`` (face ``f`` at vertex ``faces[f, k]``) of one vertex are
    linked across every edge at that vertex; a manifold vertex has all its
    corners in one connected group.

    Parameters
    ----------
    faces : (F, 3) int64 array
    first, second : (E,) int64 arrays
        The two opposite half-edges of every edge.
    """
    def head_corner(half_edge):
        return 3 * (half_edge // 3) + (half_edge % 3 + 1) % 3

    # first runs u -> v and second v -> u: tail of first and head of second sit at u.
    links_a = np.concatenate([first, head_corner(first)])
    links_b = np.concatenate([head_corner(second), second])
    n_corners = faces.size
    group = components(np.column_stack([links_a, links_b]), n_corners)
    vertex_group = np.unique(faces.ravel() * n_corners + group)
    fans = np.bincount(vertex_group // n_corners, minlength=faces.max() + 1)
    if np.any(fans > 1):
        v = int(np.argmax(fans > 1))
        raise ValueError(
            f"{what} mesh is not manifold at vertex {v}: its faces form {fans[v]} separate fans"
        )
