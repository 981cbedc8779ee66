"""Hand-built periodic shells with known answers, for tests and benchmarks.

Vertices live on a lattice of spacing ``a / (2 n)``; a vertex on a ``+`` face
(index ``2 n``) is the image of its twin on the ``-`` face (index 0), shifted by one
lattice vector.
"""

import numpy as np

from starvoronoi.mechanics.shell_cell import PeriodicShell


class _LatticeVertices:
    """Vertices keyed by integer lattice indices ``(i, j, k)`` in ``[0, 2 n]^3``, created on first use."""

    def __init__(self, size, n):
        self.size, self.n = size, n
        self.index = {}
        self.keys = []

    def __call__(self, key):
        key = tuple(int(c) for c in key)
        if key not in self.index:
            self.index[key] = len(self.keys)
            self.keys.append(key)
        return self.index[key]

    def shell(self, triangles, displacement=None):
        """The :class:`PeriodicShell` of these vertices; ``displacement(points) -> (m, 3)`` moves them (periodically)."""
        keys = np.asarray(self.keys, dtype=np.int64)
        m = 2 * self.n
        # Register every source first so that the arrays below can refer to it.
        for key in keys % m:
            self(key)
        keys = np.asarray(self.keys, dtype=np.int64)
        source = np.array([self.index[tuple(k)] for k in keys % m], dtype=np.int64)
        shift = keys // m
        vertices = -0.5 * self.size + keys * (self.size / m)
        if displacement is not None:
            # Displace the sources and carry their images along, so periodicity holds exactly.
            moved = vertices[source] + displacement(vertices[source])
            vertices = moved + self.size * shift
        used = np.zeros(len(keys), dtype=bool)
        used[np.asarray(triangles).ravel()] = True
        used[source[used]] = True
        # Sources registered above but never used by a triangle (or image) are dropped.
        keep = np.flatnonzero(used)
        renumber = np.full(len(keys), -1, dtype=np.int64)
        renumber[keep] = np.arange(keep.size)
        return PeriodicShell(
            rest_vertices=vertices[keep],
            triangles=renumber[np.asarray(triangles, dtype=np.int64)],
            size=self.size,
            periodic_source=renumber[source[keep]],
            periodic_shift=shift[keep],
        )


def _wall_triangles(vertices, axis, n):
    """The wall through the cell centre normal to ``axis``: ``n x n`` squares, each cut into 4 around its centre."""
    u, v = (axis + 1) % 3, (axis + 2) % 3
    triangles = []
    for i in range(n):
        for j in range(n):
            def vertex(du, dv):
                key = [0, 0, 0]
                key[axis] = n
                key[u] = 2 * i + du
                key[v] = 2 * j + dv
                return vertices(key)

            corners = [vertex(0, 0), vertex(2, 0), vertex(2, 2), vertex(0, 2)]
            centre = vertex(1, 1)
            for c in range(4):
                triangles.append((corners[c], corners[(c + 1) % 4], centre))
    return triangles


def cubic_foam(size=0.01, n=4, amplitude=0.0):
    """The closed-cell cubic foam: three orthogonal walls ``x = 0``, ``y = 0``, ``z = 0`` through the cell.

    Each wall is an ``n x n`` grid of squares (``n`` even, so the lines where walls meet
    are grid lines), each square cut into four triangles around its centre; the mesh
    has the full cubic symmetry of the cell.

    Parameters
    ----------
    size : float
        Cell side ``a``, m.
    n : int
        Squares along each side of a wall; even, >= 2.
    amplitude : float
        Optional corrugation, relative to ``a``: the wall normal to axis ``k`` is moved
        along ``k`` by ``amplitude a sin(2 pi u / a) sin(2 pi v / a)`` (``u, v`` the other
        two coordinates), which vanishes where walls meet and on the cell faces.

    Returns
    -------
    PeriodicShell
    """
    if n < 2 or n % 2:
        raise ValueError(f"n must be even and >= 2, got {n}")
    vertices = _LatticeVertices(size, n)
    triangles = [t for axis in range(3) for t in _wall_triangles(vertices, axis, n)]

    def corrugation(points):
        # A wall point has coordinate 0 along its own axis (up to rounding); waves in the other two.
        out = np.zeros_like(points)
        waves = np.sin(2.0 * np.pi * points / size)
        on_axis = np.abs(points) < 1e-12 * size
        for axis in range(3):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            out[:, axis] = np.where(on_axis[:, axis], amplitude * size * waves[:, u] * waves[:, v], 0.0)
        return out

    return vertices.shell(triangles, corrugation if amplitude else None)


def corrugated_sheet(size=0.01, n=8, amplitude=0.05):
    """A sheet ``z = amplitude a sin(2 pi x / a)``, periodic in ``x`` and ``y`` (not in ``z``).

    The ``n x n`` grid squares are cut by one diagonal; their four corners are coplanar
    (the sheet is ruled along ``y``), so only the edges along ``y`` are folded.

    Returns
    -------
    PeriodicShell
    """
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    vertices = _LatticeVertices(size, n)
    triangles = []
    for i in range(n):
        for j in range(n):
            c = [vertices((2 * (i + di), 2 * (j + dj), n)) for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1))]
            triangles += [(c[0], c[1], c[2]), (c[0], c[2], c[3])]

    def wave(points):
        out = np.zeros_like(points)
        out[:, 2] = amplitude * size * np.sin(2.0 * np.pi * points[:, 0] / size)
        return out

    return vertices.shell(triangles, wave)
