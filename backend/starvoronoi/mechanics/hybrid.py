"""Shell–strut hybrids: a periodic shell with beams on chosen edges, simulated together (issue 24).

The struts of a :class:`~starvoronoi.mechanics.frame.PeriodicFrame` (e.g. ``cell.strut_network()``) sit on
vertices of a :class:`~starvoronoi.mechanics.shell_cell.PeriodicShell` (e.g. ``cell.shell_mesh()``): every
strut node is matched, modulo the lattice, to the shell vertex at its position, so a strut end *is* that
shell vertex (its position and its periodic twins). The unknowns are the shell's free vertex positions,
then one Cayley rotation vector per shell vertex that carries struts (rigid joints, :mod:`.frame`), then
the six strain parameters; the energy is the shell's (membrane + hinges) plus the frame's (axial +
bending + torsion), each evaluated by its own model and added through index maps. The shell's vertices
carry no rotation: the beams are rigidly joined to each other at a node, and to the shell only through
the node's position.

Homogenization (stretch tests, elasticity tensor, sensitivities w.r.t. the shell's rest vertices) is
:class:`~starvoronoi.mechanics.Homogenization`'s, as for the frame.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from starvoronoi.mechanics.energy import Evaluation, ShellEnergy
from starvoronoi.mechanics.frame import FrameEnergy, NodeRotations, PeriodicFrame, strut_radii
from starvoronoi.mechanics.homogenization import Homogenization
from starvoronoi.mechanics.material import Material
from starvoronoi.mechanics.shell_cell import PERIODICITY_TOLERANCE, PeriodicShell
from starvoronoi.mechanics.solvers import NewtonOptions


MATCH_TOLERANCE = 1e3 * PERIODICITY_TOLERANCE
"""Largest distance (x cell size) between a strut node and the shell vertex it is matched to."""


def _nearest_vertices(shell, frame):
    """For each free node of ``frame``: the shell's nearest free vertex modulo the lattice (mesh index), the
    lattice shift from it (``node = vertex + size * shift`` when they match) and the distance."""
    a = shell.size
    if abs(frame.size - a) > PERIODICITY_TOLERANCE * a:
        raise ValueError(f"the struts' cell size {frame.size:.6g} m is not the shell's {a:.6g} m")
    free = np.flatnonzero(shell.periodic_source == np.arange(len(shell.periodic_source)))
    nodes = frame.nodes[np.flatnonzero(frame.periodic_source == np.arange(len(frame.nodes)))]
    tree = cKDTree(np.mod(shell.rest_vertices[free] + 0.5 * a, a), boxsize=a)
    distance, nearest = tree.query(np.mod(nodes + 0.5 * a, a))
    vertex = free[nearest]
    return vertex, np.rint((nodes - shell.rest_vertices[vertex]) / a).astype(np.int64), distance


def strut_vertices(shell, frame):
    """For each free node of ``frame``, the shell's free vertex at its position modulo the lattice and the
    lattice shift between them: ``(vertex (nfn,) mesh index, shift (nfn, 3) int)`` with
    ``frame node = shell.rest_vertices[vertex] + size * shift``.

    Raises
    ------
    ValueError
        A different cell size, or a strut node that is no shell vertex.
    """
    vertex, shift, distance = _nearest_vertices(shell, frame)
    a = shell.size
    far = np.flatnonzero(distance > MATCH_TOLERANCE * a)
    if far.size:
        node = frame.nodes[np.flatnonzero(frame.periodic_source == np.arange(len(frame.nodes)))[far[0]]]
        raise ValueError(f"strut node {far[0]} at {np.round(node / a, 6).tolist()} a is no vertex of "
                         f"the shell (nearest at {distance[far[0]] / a:.3g} a): struts must lie on the shell")
    return vertex, shift


def struts_on_shell(shell, network):
    """``(frame, keep)``: the :class:`PeriodicFrame` of the struts of ``network`` whose both ends are shell
    vertices (an ``exclude_self`` shell lacks the Voronoi vertices where only excluded faces meet its walls'
    edges: struts ending there do not lie on its edges), and the ``(m,)`` mask of those struts."""
    frame = PeriodicFrame.from_network(network)
    _, _, distance = _nearest_vertices(shell, frame)
    free_index = np.cumsum(frame.periodic_source == np.arange(len(frame.nodes))) - 1
    on_shell = distance[free_index[frame.periodic_source]] <= MATCH_TOLERANCE * shell.size
    keep = on_shell[frame.edges].all(axis=1)
    if not keep.any():
        raise ValueError("no strut has both ends on the shell's vertices")
    used = np.unique(frame.edges[keep])
    nodes = np.union1d(used, frame.periodic_source[used])  # with the sources of the images used
    renumber = np.full(len(frame.nodes), -1, dtype=np.int64)
    renumber[nodes] = np.arange(len(nodes))
    kept = PeriodicFrame(frame.nodes[nodes], renumber[frame.edges[keep]], frame.size,
                         renumber[frame.periodic_source[nodes]], frame.periodic_shift[nodes])
    return kept, keep


@dataclass(frozen=True, eq=False)
class HybridTopology:
    """Rows of ``y`` of a hybrid: the shell's free vertices (``free``, ``vertex_free`` as the shell's), then
    the rotations of the shell vertices that carry struts; ``component`` of every row (through triangles
    and struts) and one gauge vertex (index into ``free``) per component."""

    free: np.ndarray
    vertex_free: np.ndarray
    component: np.ndarray
    gauge: np.ndarray


class HybridEnergy:
    """The shell energy plus the frame energy of struts on its vertices (module notes), with
    :class:`ShellEnergy`'s interface (``stretch`` = membrane + axial, ``bend`` = hinges + bending + torsion).

    Parameters
    ----------
    shell : PeriodicShell
    frame : PeriodicFrame
        Struts whose nodes are shell vertices (:func:`strut_vertices`).
    material : Material
    radii : (m,) float array
    """

    def __init__(self, shell, frame, material, radii):
        self.shell_part = ShellEnergy(shell, material)
        top = self.shell_part.topology
        ns = top.free.size
        vertex, shift = strut_vertices(shell, frame)
        # the frame re-expressed on the shell: free nodes = the shell vertices struts use, images of them
        # (a free node no strut ends at, possible in any PeriodicFrame, would carry a rotation nothing holds)
        used = np.zeros(len(vertex), dtype=bool)
        used[(np.cumsum(frame.periodic_source == np.arange(len(frame.nodes))) - 1)[frame.periodic_source[
            frame.edges.ravel()]]] = True
        if not used.all():
            raise ValueError(f"strut node {int(np.argmin(used))} ends no strut")
        carried, inverse = np.unique(vertex, return_inverse=True)
        nu = len(carried)
        node_source = inverse[frame.periodic_source]
        node_shift = frame.periodic_shift + shift[np.cumsum(frame.periodic_source == np.arange(len(frame.nodes)))[
            frame.periodic_source] - 1]
        X = shell.rest_vertices
        rest = np.vstack([X[carried], X[carried][node_source] + shell.size * node_shift])
        self.frame = PeriodicFrame(rest, frame.edges + nu, shell.size,
                                   np.concatenate([np.arange(nu), node_source]),
                                   np.vstack([np.zeros((nu, 3), dtype=np.int64), node_shift]))
        self.frame_part = FrameEnergy(self.frame, material, radii)
        self.rest_lengths = self.frame_part.rest_lengths
        carried_free = top.vertex_free[carried]  # rows of the carried vertices' positions
        self.n_free = ns + nu
        self.n_dofs = 3 * self.n_free + 6
        k = np.arange(3)
        t_rows = 3 * self.n_free + np.arange(6)
        self._shell_dofs = np.concatenate([np.arange(3 * ns), t_rows])
        self._frame_dofs = np.concatenate([(3 * carried_free[:, None] + k).ravel(), 3 * ns + np.arange(3 * nu), t_rows])
        self._frame_rows = np.concatenate([carried_free, ns + np.arange(nu)])  # y rows of the frame's y rows
        self._carried_free = carried_free
        # rest derivatives of the frame's nodes go to the shell vertex each is an image of
        self._node_vertex = np.concatenate([carried, carried[node_source]])
        self._nv = len(X)
        self.topology = self._topology(top, carried_free, self.frame_part._ends)

    @staticmethod
    def _topology(top, carried_free, strut_ends):
        """Components through the shell's triangles and the struts (shell free vertex indices)."""
        ns = top.free.size
        first = np.unique(top.component, return_index=True)[1]
        rows = np.concatenate([np.arange(ns), carried_free[strut_ends[:, 0]]])
        cols = np.concatenate([first[top.component], carried_free[strut_ends[:, 1]]])
        graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(ns, ns))
        _, labels = connected_components(graph, directed=False)
        _, gauge = np.unique(labels, return_index=True)
        return HybridTopology(free=top.free, vertex_free=top.vertex_free,
                              component=np.concatenate([labels, labels[carried_free]]), gauge=gauge)

    def positions(self, y, F):
        """Deformed positions of all shell vertices ``(nv, 3)``."""
        return self.shell_part.positions(y[: self.shell_part.n_free], F)

    def _parts(self, y):
        y = np.asarray(y, dtype=np.float64)
        return y[: self.shell_part.n_free], y[self._frame_rows]

    def evaluate(self, y, F, pmat, order=2):
        """Energy and, for ``order`` 1 and 2, gradient and Hessian (CSR) at ``(y (n_free, 3), F)``."""
        ys, yf = self._parts(y)
        shell = self.shell_part.evaluate(ys, F, pmat, order)
        frame = self.frame_part.evaluate(yf, F, pmat, order)
        gradient = hessian = None
        if order >= 1:
            gradient = np.zeros(self.n_dofs)
            np.add.at(gradient, self._shell_dofs, shell.gradient)
            np.add.at(gradient, self._frame_dofs, frame.gradient)
        if order >= 2:
            hessian = self._embedded([(shell.hessian, self._shell_dofs), (frame.hessian, self._frame_dofs)],
                                     (self.n_dofs, self.n_dofs)).tocsr()
            hessian.sort_indices()
        return Evaluation(stretch=shell.stretch + frame.stretch, bend=shell.bend + frame.bend, gradient=gradient,
                          hessian=hessian)

    @staticmethod
    def _embedded(parts, shape, columns=None):
        """Sum of sparse ``parts`` ``(matrix, row map)`` with rows (and, without ``columns``, columns) renumbered
        by the map; ``columns`` gives one column map per part instead."""
        rows, cols, vals = [], [], []
        for i, (matrix, row_map) in enumerate(parts):
            m = matrix.tocoo()
            rows.append(row_map[m.row])
            cols.append((row_map if columns is None else columns[i])[m.col])
            vals.append(m.data)
        return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=shape)

    def rest_derivatives(self, y, F, pmat, gauge=()):
        """As :meth:`ShellEnergy.rest_derivatives`, w.r.t. the shell's rest vertices ``X (nv, 3)`` (a strut
        node follows the shell vertex it is an image of)."""
        ys, yf = self._parts(y)
        gauge = np.asarray(gauge, dtype=np.int64)
        shell_gradient, shell_mixed = self.shell_part.rest_derivatives(ys, F, pmat, gauge)
        frame_index = np.full(self.shell_part.n_free, -1, dtype=np.int64)
        frame_index[self._carried_free] = np.arange(len(self._carried_free))
        frame_gauge = frame_index[gauge]
        frame_gradient, frame_mixed = self.frame_part.rest_derivatives(yf, F, pmat, frame_gauge[frame_gauge >= 0])
        rest_gradient = shell_gradient.copy()
        np.add.at(rest_gradient, self._node_vertex, frame_gradient)
        node_cols = (3 * self._node_vertex[:, None] + np.arange(3)).ravel()
        mixed = self._embedded([(shell_mixed, self._shell_dofs), (frame_mixed, self._frame_dofs)],
                               (self.n_dofs, 3 * self._nv), columns=[np.arange(3 * self._nv), node_cols])
        return rest_gradient, mixed


class HybridHomogenization(NodeRotations, Homogenization):
    """Periodic homogenization of a shell with struts on its vertices (module notes).

    Everything :class:`Homogenization` offers (:meth:`stretch`, :meth:`stiffness_profile`,
    :meth:`stress_strain`, :meth:`elasticity_tensor`, :meth:`youngs_modulus`, :meth:`poisson_ratio`,
    :meth:`sensitivities` and :meth:`rest_gradient` w.r.t. the shell's rest vertices; chain them with
    ``ShellMesh.jacobian()``), for the shell and the struts together. Stretch results' ``x`` are the
    shell's vertices.

    Parameters
    ----------
    shell : ShellMesh or PeriodicShell or object with its attributes
    network : StrutNetwork or PeriodicFrame or object with its attributes
        Struts whose every node is a vertex of the shell (e.g. ``cell.strut_network()`` and
        ``cell.shell_mesh()`` of one cell with one ``merge_tolerance``).
    material : Material
        The shell's material (its thickness) and the struts' ``E`` and ``nu``.
    radius : float or (m,) array_like
        Strut radius, m (one, or one per strut).
    options : NewtonOptions

    Raises
    ------
    ValueError
        Bad shell or network arrays, a strut node that is no shell vertex, a radius that is not positive
        or larger than half its strut, a material that is not a ``Material``.
    """

    def __init__(self, shell, network, material=Material(), radius=None, options=NewtonOptions()):
        if not isinstance(material, Material):
            raise ValueError(f"material must be a Material, got {type(material).__name__}")
        if radius is None:
            raise ValueError("radius (m) is required: the struts' circular cross-section")
        self.shell = PeriodicShell.from_mesh(shell)
        network = PeriodicFrame.from_network(network)
        self.radii = strut_radii(radius, network.lengths)
        self.material = material
        self.options = options
        energy = HybridEnergy(self.shell, network, material, self.radii)
        self.frame = energy.frame
        ns, nu = energy.shell_part.n_free, energy.n_free - energy.shell_part.n_free
        a = self.shell.size
        rest = np.vstack([self.shell.rest_vertices[energy.topology.free], np.zeros((nu, 3))])
        # the smaller of the shell's and the struts' energy scales, so both parts' equilibria are resolved
        scale = min(material.stretch_stiffness * a**2, float(np.mean(energy.frame_part.bending_stiffness)) / a)
        self._set_energy(energy, rest, scale, np.concatenate([np.full(3 * ns, a), np.ones(3 * nu + 6)]))
        self._rotation_start = ns

    def relative_density(self):
        """Shell area times thickness plus ``sum pi r^2 L``, over ``a^3`` (overlaps double-counted)."""
        X, tri = self.shell.rest_vertices, self.shell.triangles
        area = 0.5 * np.linalg.norm(np.cross(X[tri[:, 1]] - X[tri[:, 0]], X[tri[:, 2]] - X[tri[:, 0]]), axis=1).sum()
        struts = np.sum(np.pi * self.radii**2 * self.frame.lengths)
        return float((area * self.material.thickness + struts) / self.volume)
