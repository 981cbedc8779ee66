"""The strut network of a unit cell: the periodic diagram's Voronoi edges as beams (issue 24, paper §5.1).

Built by :meth:`UnitCell.strut_network` from the cell's *unexcluded* shell (``shell_mesh(exclude_self=False)``,
with the same ``merge_tolerance``), so nodes are exactly the shell's vertex classes and share its
merges, its periodic twins and its exact derivatives:

1. every edge of the shell's triangles is classified by the cells around it. The triangles on an edge,
   each moved by the lattice shift that brings the edge's low end to its canonical position, separate
   pairs of site copies; an edge where at least three distinct copies meet is a Voronoi edge (a strut).
   Triangulation diagonals, bends inside one interface (two cells) and the cuts along cell planes
   (two cells, twins on both sides) are not;
2. with ``exclude_self``, a strut is kept only if one of its faces separates two different cell sites
   (api.md: exclusion drops the edges that only bound excluded faces);
3. the points where a Voronoi edge crosses a cell face, and the midpoints the shell puts on an edge one
   lattice vector long, are not joints: where such a point joins exactly two struts, the two become one
   strut between the Voronoi vertices at its ends (possibly a vertex and one of its own images).

4. pieces of the network that do not span the tiling in all three directions are dropped
   (:func:`lattice_ranks`; counted in ``StrutNetwork.stats``).

Nodes are the remaining classes (Voronoi vertices, merges, cell corners where a Voronoi edge runs along
a cell edge). A strut ``(u, w, shift)`` goes from free node ``u`` to node ``w`` moved by ``size * shift``;
:class:`StrutNetwork` lists each end as a node (free nodes first, then the images struts reach), as
``ShellMesh`` lists its vertices.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from starvoronoi._checks import positive_integer

from . import _quotient
from ._clip import EDGE
from ._quotient import REFINED
from .shell import ShellMesh

JOINTLESS_KINDS = (EDGE, REFINED)
"""Shell vertex kinds that lie on a straight Voronoi edge and are no joint when they join two struts."""

STRAIGHT = 1e-9
"""Radians: two struts meeting at a node of degree two at an angle closer than this to 180 degrees are one
(exact ties, e.g. the octahedron metric on a cubic lattice, put Voronoi vertices along straight edges)."""


class StrutNetwork:
    """The periodic network of a cell's Voronoi edges (api.md, "Struts").

    Attributes
    ----------
    nodes : (n, 3) float
        Every strut end, m: the free nodes first (canonical positions in the cell), then the images
        struts reach.
    edges : (m, 2) int
        Node indices of each strut.
    size : float
        Cell side ``a``, m.
    periodic_source : (n,) int
        The free node each node is an image of (free nodes: themselves).
    periodic_shift : (n, 3) int
        ``nodes[v] = nodes[periodic_source[v]] + size * periodic_shift[v]`` exactly.
    node_kind : (n,) int
        The shell's ``vertex_kind`` of each node (0 a Voronoi vertex, -2 a merge, 3 a cell corner, ...).
    cell : UnitCell
    exclude_self : bool
    shell : ShellMesh
        The unexcluded shell the network was read from (its vertex classes are the nodes).
    stats : dict
        ``pieces``: connected pieces kept (each spans the tiling in all three directions; several are
        interpenetrating lattices); ``dropped_pieces``, ``dropped_struts``: what was left out because it
        does not span the tiling (closed rings where three cells meet around a hole in a face, layers,
        rods): such pieces carry no load, are loose in a print, and would make the frame a mechanism.
    """

    def __init__(self, shell, node_class, ends, exclude_self, stats):
        self.cell = shell.cell
        self.stats = stats
        self.size = shell.size
        self.shell = shell
        self.exclude_self = exclude_self
        self._node_class = node_class
        self._ends = ends  # (m, 5): free node u, free node w, shift of w
        n = len(node_class)
        end_keys = np.vstack([np.concatenate([ends[:, :1], np.zeros((len(ends), 3), dtype=np.int64)], axis=1),
                              np.concatenate([ends[:, 1:2], ends[:, 2:]], axis=1)])
        self.periodic_source, self.periodic_shift, end_nodes = _quotient.twin_numbering(n, end_keys)
        position = shell._mesh.position[node_class]
        self.nodes = position[self.periodic_source] + self.size * self.periodic_shift
        self.edges = end_nodes.reshape(2, -1).T.copy()
        self.node_kind = shell._mesh.kind[node_class][self.periodic_source]

    @property
    def rest_vertices(self):
        """:attr:`nodes` (the name the mechanics and design layers read, as on ``ShellMesh``)."""
        return self.nodes

    def __repr__(self):
        return (f"StrutNetwork({len(self._node_class)} free nodes, {len(self.edges)} struts, size {self.size})")

    # ------------------------------------------------------------------ structure facts

    @property
    def lengths(self):
        """``(m,)`` strut lengths, m."""
        return np.linalg.norm(self.nodes[self.edges[:, 1]] - self.nodes[self.edges[:, 0]], axis=1)

    @property
    def total_length(self):
        """Total strut length in the cell, m."""
        return float(self.lengths.sum())

    def relative_density(self, radius):
        """Solid volume fraction ``pi r^2 L / a^3`` of struts of that radius (m, one or per strut); the
        slender-strut estimate, which double-counts the overlaps at the joints."""
        r = np.broadcast_to(np.asarray(radius, dtype=float), (len(self.edges),))
        if not np.all(np.isfinite(r) & (r > 0)):
            raise ValueError(f"radius must be positive (m), got {radius!r}")
        return float(np.sum(np.pi * r**2 * self.lengths) / self.size**3)

    @property
    def connectivity(self):
        """As ``ShellMesh.connectivity``: the kept pieces all span the tiling (what did not is dropped)."""
        n = self.stats["pieces"]
        message = ("connected, spans the tiling in all three directions" if n == 1 else
                   f"{n} separate pieces (interpenetrating), each spanning the tiling")
        if self.stats["dropped_pieces"]:
            message += f"; {self.stats['dropped_pieces']} pieces that do not span dropped"
        return {"components": n, "spanning": True, "connected": n == 1, "message": message}

    @property
    def degrees(self):
        """``(n_free,)`` number of strut ends at each free node."""
        return np.bincount(self.periodic_source[self.edges.ravel()], minlength=len(self._node_class))

    # ------------------------------------------------------------------ tiling

    def tiled(self, k):
        """``(nodes, edges)`` of a ``k x k x k`` block of cells, the base cell at the low corner; shared
        nodes are stored once."""
        k = positive_integer(k, "k")
        offs = np.array([[x, y, z] for x in range(k) for y in range(k) for z in range(k)], dtype=np.int64)
        e = self._ends
        lo = np.concatenate([np.repeat(e[None, :, :1], len(offs), 0), np.repeat(offs[:, None], len(e), 1)], axis=2)
        hi = np.concatenate([np.repeat(e[None, :, 1:2], len(offs), 0), e[None, :, 2:] + offs[:, None]], axis=2)
        keys = np.concatenate([lo.reshape(-1, 4), hi.reshape(-1, 4)])
        uniq, inverse, _ = _quotient.unique_rows(keys)
        nodes = self.shell._mesh.position[self._node_class][uniq[:, 0]] + self.size * uniq[:, 1:]
        return nodes, inverse.reshape(2, -1).T.copy()

    def export(self, path, k=2):
        """Write the ``k x k x k`` tiling as an OBJ of polylines (``v`` and ``l`` records; e.g. Blender imports
        them as edges)."""
        from pathlib import Path

        path = Path(path)
        if path.suffix.lower() != ".obj":
            raise ValueError(f"a strut network is written as .obj polylines, got {path.name!r}")
        nodes, edges = self.tiled(k)
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in nodes.tolist()]
        lines += [f"l {u + 1} {w + 1}" for u, w in edges.tolist()]
        path.write_text("\n".join(lines) + "\n")

    # ------------------------------------------------------------------ printable solids

    def cell_solid(self, radius):
        """The printable solid of this cell's struts (radius in m, one or per strut), cut to
        ``[-a/2, a/2]^3`` with the struts of neighbouring copies that reach into it; its cut faces on
        opposite sides are identical after translation by ``a``, so copies tile
        (:func:`starvoronoi.solid.struts.cell_solid`)."""
        from starvoronoi.solid.struts import cell_solid, strut_radii

        r = strut_radii(radius, len(self.edges))
        return cell_solid(self.nodes, self.edges, self.periodic_source, self.size, r, self.relative_density(r))

    def solid(self, radius, k=1):
        """The ``k x k x k`` block (placed as :meth:`tiled` places it: the base cell at the low corner, the
        block cut to ``[-a/2, (k - 1/2) a]^3``) as one printable :class:`~starvoronoi.solid.Solid`: ``k^3``
        glued copies of :meth:`cell_solid`."""
        from starvoronoi.solid import block_solid

        k = positive_integer(k, "k")
        return block_solid(self.cell_solid(radius), k)

    # ------------------------------------------------------------------ derivatives

    def jacobian(self):
        """Sparse ``(3 n, 3 n_sites + sum_i 3 V_i)``: derivative of :attr:`nodes` (rows ``x0, y0, z0, x1, ...``)
        w.r.t. the cell's site coordinates, then the vertex coordinates of each site's metric
        (``ShellMesh.jacobian``'s columns). Images get their free node's rows."""
        classes = self._node_class[self.periodic_source]
        rows = (3 * classes[:, None] + np.arange(3)).ravel()
        return self.shell._class_jacobian()[rows]

    def parameter_jacobian(self, base_metrics, euler, radii=None):
        """Derivative of :attr:`nodes` w.r.t. the design parameters (site coordinates, per-site Euler angles,
        per-site vertex radii), the chain rule of ``ShellMesh.parameter_jacobian`` (which reads only
        ``cell`` and ``jacobian()``) applied to this network's rows.

        Raises
        ------
        ValueError
            If the cell's metrics are not those design metrics.
        """
        return ShellMesh.parameter_jacobian(self, base_metrics, euler, radii)


def _strut_edges(mesh, group_copies, copies):
    """The mesh's edges where at least three site copies meet (module notes, step 1).

    Returns
    -------
    keys : (ne, 5) int
        ``(c_lo, c_hi, shift)`` of each such edge.
    distinct : (ne,) bool
        Whether one of its faces separates two different cell sites.
    """
    shifts, base = copies
    keys, a_low = _quotient.edge_keys(mesh.tri_class, mesh.tri_shift)
    uniq, inverse, _ = _quotient.unique_rows(keys.reshape(-1, 5))
    nt = len(mesh.tri_class)
    tri = np.repeat(np.arange(nt), 3)
    corner = np.tile(np.arange(3), nt)
    low = np.where(a_low.ravel(), corner, (corner + 1) % 3)
    low_shift = mesh.tri_shift[tri, low]  # (3 nt, 3): the frame that puts the edge's low end canonical
    pair = group_copies[mesh.tri_group[tri]]  # copies on both sides
    rows = []
    for side in range(2):
        c = pair[:, side]
        rows.append(np.column_stack([inverse, shifts[c] - low_shift, base[c]]))
    cells = _quotient.unique_rows(np.vstack(rows))[0]
    count = np.bincount(cells[:, 0], minlength=len(uniq))
    sites = base[pair]
    distinct = np.zeros(len(uniq), dtype=bool)
    np.logical_or.at(distinct, inverse, sites[:, 0] != sites[:, 1])
    strut = count >= 3
    return uniq[strut], distinct[strut]


def _join_through(keys, kind, position, size):
    """Struts ``keys (m, 5)`` with every node that joins exactly two struts and is no joint (of a kind in
    :data:`JOINTLESS_KINDS`, or with its two struts in line to :data:`STRAIGHT` radians) removed, and its
    two struts made one (module notes, step 3)."""
    ends = [tuple(k) for k in keys.tolist()]
    while True:
        arms = _arms(ends, len(kind))
        for c, pair in enumerate(arms):
            if len(pair) == 2 and (kind[c] in JOINTLESS_KINDS or _straight(c, pair, position, size)):
                break
        else:
            return np.array(ends, dtype=np.int64).reshape(-1, 5)
        (p, sp), (q, sq) = pair
        ends = [e for e in ends if c not in e[:2]] + [_edge_key(p, q, sq - sp)]


def _arms(ends, n):
    """For each node, its struts as ``(other end, shift of the other end)``; a strut from a node to its own
    image counts twice, so such a node is never removed (it has more than two arms or a loop)."""
    arms = [[] for _ in range(n)]
    for u, w, *shift in ends:
        shift = np.array(shift)
        arms[u].append((w, shift))
        arms[w].append((u, -shift))
        if u == w:
            arms[u].append(None)
    return arms


def _straight(c, pair, position, size):
    """Whether the two struts at node ``c`` continue each other in a straight line."""
    (p, sp), (q, sq) = pair
    u = position[p] + size * sp - position[c]
    v = position[q] + size * sq - position[c]
    cos = u @ v / (np.linalg.norm(u) * np.linalg.norm(v))
    return cos <= -np.cos(STRAIGHT)


def _edge_key(u, w, shift):
    """``(lo, hi, shift of hi relative to lo)`` of the strut from ``u`` to ``w + shift`` (``edge_keys`` order)."""
    shift = np.asarray(shift, dtype=np.int64)
    if (u, 0, 0, 0) > (w, *shift.tolist()):
        u, w, shift = w, u, -shift
    return (int(u), int(w), *[int(s) for s in shift])


def lattice_ranks(n, keys):
    """Connected components of ``n`` nodes joined by struts ``keys (m, 5)`` (``u, w, shift``) on the 3-torus,
    and for each the rank of the lattice of translations it connects to itself by (3: it spans the tiling;
    less: a layer, a rod, a closed ring), as :func:`._quotient.components` does for shells.

    Returns
    -------
    labels : (n,) int
    ranks : (n_components,) int
    """
    graph = coo_matrix((np.ones(len(keys)), (keys[:, 0], keys[:, 1])), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    adjacent = [[] for _ in range(n)]
    for u, w, *shift in keys.tolist():
        adjacent[u].append((w, np.array(shift)))
        adjacent[w].append((u, -np.array(shift)))
    lift = [None] * n
    cycles = [[] for _ in range(count)]
    for root in range(n):
        if lift[root] is not None:
            continue
        lift[root] = np.zeros(3, dtype=np.int64)
        queue = [root]
        while queue:
            u = queue.pop()
            for w, shift in adjacent[u]:
                if lift[w] is None:
                    lift[w] = lift[u] + shift
                    queue.append(w)
                elif np.any(lift[w] != lift[u] + shift):
                    cycles[labels[u]].append(lift[u] + shift - lift[w])
    ranks = np.array([np.linalg.matrix_rank(np.array(c, dtype=float)) if c else 0 for c in cycles], dtype=np.int64)
    return labels, ranks


def build_struts(cell, exclude_self=True, merge_tolerance=None):
    """:meth:`UnitCell.strut_network` (module notes)."""
    if not isinstance(exclude_self, (bool, np.bool_)):
        raise ValueError(f"exclude_self must be True or False, got {exclude_self!r}")
    shell = cell.shell_mesh(exclude_self=False, merge_tolerance=merge_tolerance)
    mesh = shell._mesh
    keys, distinct = _strut_edges(mesh, shell._group_copies, cell.copies)
    if exclude_self:
        keys = keys[distinct]
    if len(keys) == 0:
        raise ValueError("exclude_self removes every strut: all Voronoi edges bound only faces between copies "
                         "of one site (e.g. a cell with a single site); use exclude_self=False")
    keys = _join_through(keys, mesh.kind, mesh.position, cell.size)
    labels, ranks = lattice_ranks(len(mesh.position), keys)
    spans = ranks[labels[keys[:, 0]]] == 3
    if not np.any(spans):
        raise ValueError(f"no piece of the strut network spans the tiling in all three directions (ranks "
                         f"{sorted(set(ranks[labels[keys[:, 0]]].tolist()))}): it has no stiffness")
    pieces = np.unique(labels[keys[:, 0]])
    stats = {"pieces": int(np.sum(ranks[pieces] == 3)), "dropped_pieces": int(np.sum(ranks[pieces] < 3)),
             "dropped_struts": int(np.sum(~spans))}
    keys = keys[spans]
    used = np.unique(keys[:, :2])
    renumber = np.full(len(mesh.position), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    ends = np.column_stack([renumber[keys[:, 0]], renumber[keys[:, 1]], keys[:, 2:]])
    return StrutNetwork(shell, used, ends, bool(exclude_self), stats)
