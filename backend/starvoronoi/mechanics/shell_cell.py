"""The input of the shell mechanics: the periodic shell of one unit cell (:class:`PeriodicShell`), and its elements
across the periodic identification (:func:`topology`) (paper §3.4).

A :class:`PeriodicShell` is plain arrays: the triangulated interfaces of one cell of
side ``a`` (the cube ``[-a/2, a/2]^3``) with every vertex, including those on the
``+`` faces, and for each vertex the *free* vertex it is an image of and the lattice
shift between them. Deformed, vertex ``v`` sits at ``x_src(v) + F a shift(v)``: the
lattice vectors ``[v_x v_y v_z] = F a`` are degrees of freedom and twins are not.

Elements are lists of *slots* ``(free vertex, lattice shift)``; a hinge joins two
triangles that share an edge after the identification, and its second triangle is
shifted so that the four slots are one connected piece of the infinite tiling: the
dihedral angle comes from the actual positions.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from starvoronoi._checks import dataclass_copy, integer_array, positive_number

PERIODICITY_TOLERANCE = 1e-9
"""Largest accepted ``|X_v - (X_src + a shift)|``, relative to the cell size ``a``."""

DEGENERACY_TOLERANCE = 1e-12
"""A rest triangle is degenerate when twice its area is below this times its longest edge squared."""


@dataclass(frozen=True, eq=False)
class PeriodicShell:
    """A triangulated shell in one periodic unit cell.

    Parameters
    ----------
    rest_vertices : (nv, 3) array_like of float
        Rest positions of all vertices of the cell, m (those on the ``+`` faces included).
    triangles : (nt, 3) array_like of int
        Vertex indices of each triangle (orientation is free).
    size : float
        Cell side ``a``, m.
    periodic_source : (nv,) array_like of int
        The free vertex each vertex is an image of; a free vertex is its own source.
    periodic_shift : (nv, 3) array_like of int
        Lattice shift from the source: ``rest_vertices[v] = rest_vertices[src] + size * shift``.

    Raises
    ------
    ValueError
        On wrong shapes or types, indices out of range, a source that is not free, a
        nonzero shift on a free vertex, shifts that disagree with the positions, a
        degenerate rest triangle, or a free vertex no triangle uses.
    """

    rest_vertices: np.ndarray
    triangles: np.ndarray
    size: float
    periodic_source: np.ndarray
    periodic_shift: np.ndarray

    def __post_init__(self):
        vertices = np.ascontiguousarray(self.rest_vertices, dtype=np.float64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] == 0:
            raise ValueError(f"rest_vertices must have shape (nv, 3), nv > 0, got {vertices.shape}")
        if not np.all(np.isfinite(vertices)):
            raise ValueError("rest_vertices must be finite")
        nv = vertices.shape[0]
        size = positive_number(self.size, "size")
        triangles = integer_array(self.triangles, "triangles", 2)
        if triangles.shape[1:] != (3,) or triangles.shape[0] == 0:
            raise ValueError(f"triangles must have shape (nt, 3), nt > 0, got {triangles.shape}")
        if triangles.min() < 0 or triangles.max() >= nv:
            raise ValueError(f"triangle indices must lie in [0, {nv})")
        source = integer_array(self.periodic_source, "periodic_source", 1)
        shift = integer_array(self.periodic_shift, "periodic_shift", 2)
        if source.shape != (nv,):
            raise ValueError(f"periodic_source must have shape ({nv},), got {source.shape}")
        if shift.shape != (nv, 3):
            raise ValueError(f"periodic_shift must have shape ({nv}, 3), got {shift.shape}")
        if source.min() < 0 or source.max() >= nv:
            raise ValueError(f"periodic_source must lie in [0, {nv})")
        not_free = np.flatnonzero(source[source] != source)
        if not_free.size:
            v = not_free[0]
            raise ValueError(f"vertex {v} has source {source[v]}, which is not a free vertex")
        free = source == np.arange(nv)
        if np.any(shift[free] != 0):
            raise ValueError(f"free vertex {np.flatnonzero(free & np.any(shift != 0, axis=1))[0]} has a nonzero shift")
        mismatch = np.linalg.norm(vertices - vertices[source] - size * shift, axis=1)
        bad = np.flatnonzero(mismatch > PERIODICITY_TOLERANCE * size)
        if bad.size:
            v = bad[0]
            raise ValueError(
                f"vertex {v} is not at its source {source[v]} plus size * shift {shift[v].tolist()} "
                f"(off by {mismatch[v]:.3g} m)"
            )
        t = vertices[triangles]
        edges = t[:, [1, 2, 0]] - t
        twice_area = np.linalg.norm(np.cross(edges[:, 0], -edges[:, 2]), axis=1)
        longest_sq = np.max(np.sum(edges**2, axis=2), axis=1)
        degenerate = np.flatnonzero(twice_area <= DEGENERACY_TOLERANCE * longest_sq)
        if degenerate.size:
            raise ValueError(f"triangle {degenerate[0]} is degenerate in the rest state")
        used = np.zeros(nv, dtype=bool)
        used[source[triangles.ravel()]] = True
        unused = np.flatnonzero(free & ~used)
        if unused.size:
            raise ValueError(f"free vertex {unused[0]} is used by no triangle (directly or through an image)")
        for name, value in (
            ("rest_vertices", vertices),
            ("triangles", triangles),
            ("size", size),
            ("periodic_source", source),
            ("periodic_shift", shift),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def from_mesh(cls, mesh):
        """A validated copy of any object with the five attributes (e.g. a ``ShellMesh``)."""
        return dataclass_copy(cls, mesh, "a periodic shell")

    @property
    def volume(self):
        """Cell volume ``a^3``, m^3."""
        return self.size**3


@dataclass(frozen=True, eq=False)
class Elements:
    """Elements of one kind as slots.

    Attributes
    ----------
    source : (ne, k) int array
        Index, in the list of free vertices, of each slot's vertex.
    shift : (ne, k, 3) float array
        Lattice shift of each slot: deformed position ``y[source] + F a shift``.
    rest : (ne, k, 3) float array
        Rest position of each slot, m.
    rest_vertex : (ne, k) int array
        The mesh vertex whose rest position the slot follows (rest = that vertex + a constant).
    """

    source: np.ndarray
    shift: np.ndarray
    rest: np.ndarray
    rest_vertex: np.ndarray


@dataclass(frozen=True, eq=False)
class Topology:
    """Free vertices, elements and rigid-translation gauge of a periodic shell.

    Attributes
    ----------
    free : (nf,) int array
        Mesh indices of the free vertices.
    vertex_free : (nv,) int array
        For each mesh vertex, the index of its source in ``free``.
    membranes, hinges : Elements
        Triangles (3 slots) and hinges (4 slots: shared edge, then the two opposite vertices).
    component : (nf,) int array
        Connected component of each free vertex (through triangle edges, across the
        periodic identification).
    gauge : (nc,) int array
        One free vertex (index in ``free``) per component, held at its rest position to
        remove that component's rigid translation.
    """

    free: np.ndarray
    vertex_free: np.ndarray
    membranes: Elements
    hinges: Elements
    component: np.ndarray
    gauge: np.ndarray


def _normalized_edges(source, shift, a, b):
    """Edge keys ``(s_lo, s_hi, shift_hi - shift_lo)`` and whether ``a`` is the low end, for vertex arrays ``a``, ``b``."""
    key_a = np.column_stack([source[a], shift[a]])
    key_b = np.column_stack([source[b], shift[b]])
    # Lexicographic comparison of (source, shift): the low end comes first.
    diff = key_b - key_a
    first = np.argmax(diff != 0, axis=1)
    a_low = diff[np.arange(len(a)), first] > 0
    lo = np.where(a_low, a, b)
    hi = np.where(a_low, b, a)
    keys = np.column_stack([source[lo], source[hi], shift[hi] - shift[lo]])
    return keys, lo, hi


def topology(shell):
    """The elements and gauge of a :class:`PeriodicShell`.

    Every pair of triangles that share an edge after the periodic identification makes a
    hinge; at a non-manifold edge (where several walls meet) all pairs do, which keeps
    the junction rigid.

    Returns
    -------
    Topology
    """
    source, shift, X, a = shell.periodic_source, shell.periodic_shift, shell.rest_vertices, shell.size
    nv = X.shape[0]
    free = np.flatnonzero(source == np.arange(nv))
    vertex_free = np.full(nv, -1, dtype=np.int64)
    vertex_free[free] = np.arange(free.size)
    vertex_free = vertex_free[source]
    tri = shell.triangles

    membranes = Elements(
        source=vertex_free[tri], shift=shift[tri].astype(np.float64), rest=X[tri], rest_vertex=tri.copy()
    )

    # Half-edges (triangle, local edge): endpoints (j, j+1), opposite vertex j+2.
    a_end = tri.ravel()
    b_end = tri[:, [1, 2, 0]].ravel()
    opposite = tri[:, [2, 0, 1]].ravel()
    keys, lo, hi = _normalized_edges(source, shift, a_end, b_end)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.diff(group[order])) + 1
    wings_a, wings_b = [], []
    for members in np.split(order, bounds):
        for i in range(members.size):
            for j in range(i + 1, members.size):
                wings_a.append(members[i])
                wings_b.append(members[j])
    wings_a = np.asarray(wings_a, dtype=np.int64)
    wings_b = np.asarray(wings_b, dtype=np.int64)
    verts = np.column_stack([lo[wings_a], hi[wings_a], opposite[wings_a], opposite[wings_b]]).reshape(-1, 4)
    # The second wing moves by the lattice offset that brings its edge onto the first wing's.
    offset = shift[lo[wings_a]] - shift[lo[wings_b]]
    hinge_shift = shift[verts].astype(np.float64)
    hinge_shift[:, 3] += offset
    hinge_rest = X[verts]
    hinge_rest[:, 3] += a * offset
    hinges = Elements(source=vertex_free[verts], shift=hinge_shift, rest=hinge_rest, rest_vertex=verts)

    # Connected components of the free vertices, through the triangles' edges.
    s = vertex_free[tri]
    rows = np.concatenate([s[:, 0], s[:, 1], s[:, 2]])
    cols = np.concatenate([s[:, 1], s[:, 2], s[:, 0]])
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(free.size, free.size))
    _, labels = connected_components(graph, directed=False)
    _, gauge = np.unique(labels, return_index=True)
    return Topology(
        free=free, vertex_free=vertex_free, membranes=membranes, hinges=hinges, component=labels, gauge=gauge
    )
