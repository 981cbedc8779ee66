"""Periodic homogenization of strut frames: rigid joints, 3D corotational Euler–Bernoulli beams (issue 24).

A frame cell is a :class:`PeriodicFrame` (nodes, struts between them, periodic twins: the arrays of
``StrutNetwork``, or of any object with them) with circular struts of radius ``r`` (one, or one per
strut) of an isotropic material (:class:`Material`'s ``E`` and ``nu``; its thickness is not used).

The beam model
--------------
Every node carries a position and a rotation ``R = cay(g)`` (Cayley map of the vector ``g``, which is
the rotation vector to second order and is rational, so exact Hessians come cheap; it covers joint
rotations below 180 degrees). A strut from node ``i`` to node ``j`` has, at rest, length ``L0`` and an
orthonormal frame ``(t0, n0, b0)`` along it; both ends carry that frame, turned by their node's
rotation: ``n_i = R_i n0``, ``b_i = R_i b0``. With the current chord ``c = x_j - x_i``, ``L = |c|``,
``t = c / L``, the strut's energy is that of a linear Euler–Bernoulli beam in the frame that follows
the chord (*corotational*; shear deformation neglected, fine for slender struts ``r << L``):

    U = EA (L - L0)^2 / (2 L0)                                      axial
      + (2 EI / L0) (a_i^2 + a_i a_j + a_j^2 + b_i^2 + b_i b_j + b_j^2)   bending, both planes
      + GJ phi^2 / (2 L0)                                           torsion

with the end rotations relative to the chord ``a_e = t . n_e``, ``b_e = t . b_e`` and the twist
``phi = (b_i . n_j - n_i . b_j) / 2`` (sines of the angles: exact for large rigid rotations of the
strut, the linear beam for small deformations relative to it); ``A = pi r^2``, ``I = pi r^4 / 4``,
``J = 2 I``, ``G = E / (2 (1 + nu))``. Linearized it is exactly the 12x12 Euler–Bernoulli stiffness;
with one element per strut it does not buckle a strut under compression (no P-delta inside a strut).

Homogenization is :class:`~starvoronoi.mechanics.Homogenization`'s, inherited: the same ``F = Q T Q^T``
parametrization, exact elimination of the stretch constraint, Newton solver, linear condensation, with
node rotations as three more degrees of freedom per free node (rows ``nf .. 2 nf - 1`` of ``y``).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from starvoronoi._checks import dataclass_copy, integer_array, positive_number
from starvoronoi.mechanics import _array_jets as jets
from starvoronoi.mechanics.energy import Evaluation
from starvoronoi.mechanics.gauge import gauge_rotation
from starvoronoi.mechanics.homogenization import Homogenization
from starvoronoi.mechanics.material import Material
from starvoronoi.mechanics.shell_cell import PERIODICITY_TOLERANCE
from starvoronoi.mechanics.solvers import NewtonOptions


# ----------------------------------------------------------------------------- rotations


def cayley(g):
    """Rotation matrices ``(m, 3, 3)`` of Cayley vectors ``g (m, 3)``: ``R = I + 2/(1 + |h|^2) ([h] + [h]^2)``,
    ``h = g / 2``."""
    h = 0.5 * np.asarray(g, dtype=float)
    k = np.zeros(h.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -h[..., 2], h[..., 1], -h[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    s = 2.0 / (1.0 + np.sum(h * h, axis=-1))
    return np.eye(3) + s[..., None, None] * (k + k @ k)


def cayley_vector(R):
    """Inverse of :func:`cayley` (rotations by less than 180 degrees)."""
    R = np.asarray(R, dtype=float)
    axial = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    return 2.0 * axial / (1.0 + np.trace(R, axis1=-2, axis2=-1))[..., None]


def _cayley_entries(g):
    """The entries ``R[k][l]`` of ``cay(g)`` for 3-component ``g`` (per-element arrays or jets)."""
    h = [0.5 * c for c in g]
    hh = [[h[k] * h[l] for l in range(3)] for k in range(3)]
    norm2 = hh[0][0] + hh[1][1] + hh[2][2]
    s = 2.0 / (1.0 + norm2)
    skew = [[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]]
    # [h]^2 = h h^T - |h|^2 I
    return [[float(k == l) + s * (skew[k][l] + hh[k][l] - (norm2 if k == l else 0.0)) for l in range(3)]
            for k in range(3)]


def _node_rotations(g, n=None, offset=0, hessian=True):
    """:func:`_cayley_entries` of the rotation variables ``g (m, 3)``: plain arrays, or (with ``n``) jets over
    ``n`` element variables of which these are ``offset .. offset + 2`` (computed over the three, then
    embedded: a rotation depends on its own node's variables only)."""
    if n is None:
        return _cayley_entries(list(g.T))
    entries = _cayley_entries(jets.Jet.variables(g, hessian))
    return [[entry.embedded(n, offset) for entry in row] for row in entries]


def _apply(R, v):
    """``R v`` for entries ``R[k][l]`` and a 3-component ``v``."""
    return [R[k][0] * v[0] + R[k][1] * v[1] + R[k][2] * v[2] for k in range(3)]


def _cross(u, v):
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


# ----------------------------------------------------------------------------- the cell


@dataclass(frozen=True, eq=False)
class PeriodicFrame:
    """Struts in one periodic unit cell (the cube of side ``size``).

    Parameters
    ----------
    nodes : (nv, 3) array_like
        Rest positions of every strut end, m, images included.
    edges : (m, 2) array_like of int
        Node indices of each strut.
    size : float
        Cell side ``a``, m.
    periodic_source, periodic_shift : (nv,), (nv, 3) array_like of int
        ``nodes[v] = nodes[periodic_source[v]] + size * periodic_shift[v]``; free nodes are their own source.

    Raises
    ------
    ValueError
        Wrong shapes, indices out of range, sources that are not free, shifts that disagree with the
        positions, a strut of zero length.
    """

    nodes: np.ndarray
    edges: np.ndarray
    size: float
    periodic_source: np.ndarray
    periodic_shift: np.ndarray

    def __post_init__(self):
        nodes = np.ascontiguousarray(self.nodes, dtype=np.float64)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or len(nodes) == 0 or not np.all(np.isfinite(nodes)):
            raise ValueError(f"nodes must be a finite (nv, 3) array, nv > 0, got shape {nodes.shape}")
        nv = len(nodes)
        size = positive_number(self.size, "size")
        edges = integer_array(self.edges, "edges", 2)
        if edges.shape[1:] != (2,) or len(edges) == 0 or edges.min() < 0 or edges.max() >= nv:
            raise ValueError(f"edges must be a (m, 2) array of node indices in [0, {nv}), m > 0")
        source = integer_array(self.periodic_source, "periodic_source", 1)
        shift = integer_array(self.periodic_shift, "periodic_shift", 2)
        if source.shape != (nv,) or shift.shape != (nv, 3) or source.min() < 0 or source.max() >= nv:
            raise ValueError(f"periodic_source must be ({nv},) node indices and periodic_shift ({nv}, 3)")
        if np.any(source[source] != source):
            raise ValueError("every periodic_source must be a free node (its own source)")
        off = np.linalg.norm(nodes - nodes[source] - size * shift, axis=1)
        if off.max() > PERIODICITY_TOLERANCE * size:
            v = int(np.argmax(off))
            raise ValueError(f"node {v} is not at its source {source[v]} plus size * shift {shift[v].tolist()}")
        lengths = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)
        if lengths.min() <= 1e-12 * size:
            raise ValueError(f"strut {int(np.argmin(lengths))} has zero length")
        for name, value in (("nodes", nodes), ("edges", edges), ("size", size),
                            ("periodic_source", source), ("periodic_shift", shift)):
            object.__setattr__(self, name, value)

    @classmethod
    def from_network(cls, network):
        """A validated copy of any object with the five attributes (e.g. a ``StrutNetwork``)."""
        return dataclass_copy(cls, network, "a periodic frame")

    # the names Homogenization reads
    @property
    def rest_vertices(self):
        return self.nodes

    @property
    def volume(self):
        """Cell volume ``a^3``, m^3."""
        return self.size**3

    @property
    def lengths(self):
        """``(m,)`` rest strut lengths, m."""
        return np.linalg.norm(self.nodes[self.edges[:, 1]] - self.nodes[self.edges[:, 0]], axis=1)


def strut_radii(radius, lengths):
    """``radius`` (one, or one per strut) as an ``(m,)`` array, checked against the strut ``lengths``.

    Raises
    ------
    ValueError
        A radius that is not a positive finite number, the wrong number of radii, or a radius larger
        than half its strut (the struts would not be slender beams; their ends would overlap).
    """
    r = np.asarray(radius, dtype=float) if not isinstance(radius, bool) else np.array(np.nan)
    m = len(lengths)
    if r.ndim > 1 or (r.ndim == 1 and len(r) != m):
        raise ValueError(f"radius must be one number or one per strut ({m}), got shape {r.shape}")
    r = np.broadcast_to(r, (m,)).copy()
    bad = ~(np.isfinite(r) & (r > 0))
    if bad.any():
        raise ValueError(f"radius must be positive, got {r[np.argmax(bad)]!r} (m)")
    ratio = r / lengths
    if ratio.max() > 0.5:
        e = int(np.argmax(ratio))
        raise ValueError(f"radius {r[e]:.4g} m is larger than half the shortest strut: strut {e} is "
                         f"{lengths[e]:.4g} m long")
    return r


@dataclass(frozen=True, eq=False)
class FrameTopology:
    """Free nodes and rigid-translation gauge, in :class:`Homogenization`'s row layout (``2 nf`` rows:
    positions, then rotations).

    Attributes
    ----------
    free : (nf,) int array
        Node indices of the free nodes.
    vertex_free : (nv,) int array
        For each node, its source's index in ``free``.
    component : (2 nf,) int array
        Connected component of each row's node (through the struts, across the periodic identification).
    gauge : (nc,) int array
        One free node per component, held at its rest position.
    """

    free: np.ndarray
    vertex_free: np.ndarray
    component: np.ndarray
    gauge: np.ndarray


def _rest_frames(chord, helper):
    """``(L0, t0, n0, b0)`` of struts from their rest chords ``X_j - X_i`` (3 components, arrays or jets):
    length, and the right-handed frame of the tangent and ``n0``, the part of the fixed unit vectors
    ``helper (m, 3)`` normal to it (the energy does not depend on which normal: sections are circular)."""
    L0 = jets.sqrt(_dot(chord, chord))
    t0 = [c / L0 for c in chord]
    along = _dot([helper[:, k] for k in range(3)], t0)
    n0 = [helper[:, k] - along * t0[k] for k in range(3)]
    norm = jets.sqrt(_dot(n0, n0))
    n0 = [c / norm for c in n0]
    return L0, t0, n0, _cross(t0, n0)


CHORD = np.zeros((9, 12))
"""The chord-and-rotations variables ``(x_j - x_i, g_i, g_j)`` of an element as a linear map of its
``(x_i, x_j, g_i, g_j)``: the energy depends on positions only through the chord."""
CHORD[:3, :3], CHORD[:3, 3:6], CHORD[3:, 6:] = -np.eye(3), np.eye(3), np.eye(6)


def _chord_variables(z):
    """``(m, 9)`` :data:`CHORD` variables of element variables ``z (m, 12)``."""
    return z @ CHORD.T


class FrameEnergy:
    """The corotational beam energy of a periodic frame (module notes), with :class:`ShellEnergy`'s interface.

    Parameters
    ----------
    frame : PeriodicFrame
    material : Material
    radii : (m,) float array
    """

    def __init__(self, frame, material, radii):
        self.frame = frame
        a, nv = frame.size, len(frame.nodes)
        free = np.flatnonzero(frame.periodic_source == np.arange(nv))
        vertex_free = np.full(nv, -1, dtype=np.int64)
        vertex_free[free] = np.arange(len(free))
        vertex_free = vertex_free[frame.periodic_source]
        nf = len(free)
        self.n_free = 2 * nf
        self.n_dofs = 6 * nf + 6
        ends = vertex_free[frame.edges]
        graph = sp.coo_matrix((np.ones(len(ends)), (ends[:, 0], ends[:, 1])), shape=(nf, nf))
        _, labels = connected_components(graph, directed=False)
        _, gauge = np.unique(labels, return_index=True)
        self.topology = FrameTopology(free=free, vertex_free=vertex_free, component=np.tile(labels, 2), gauge=gauge)
        self._ends = ends
        self._shift = frame.periodic_shift[frame.edges].astype(float)  # (m, 2, 3)
        rest = frame.nodes[frame.edges]
        self._rest_chord = rest[:, 1] - rest[:, 0]
        self._helper = np.eye(3)[np.argmin(np.abs(self._rest_chord), axis=1)]  # the axis least along each strut
        self._frames = _rest_frames(list(self._rest_chord.T), self._helper)
        self.rest_lengths = self._frames[0]
        E = material.youngs_modulus
        G = E / (2.0 * (1.0 + material.poisson_ratio))
        inertia = np.pi * radii**4 / 4.0
        self.axial_stiffness = E * np.pi * radii**2  # EA, N
        self.bending_stiffness = E * inertia  # EI, N m^2
        self.torsion_stiffness = G * 2.0 * inertia  # GJ, N m^2
        # global dofs of each element's 12 local variables (x_i, x_j, g_i, g_j), then the 6 strain parameters
        k = np.arange(3)
        pos = 3 * ends[:, :, None] + k
        rot = 3 * nf + pos
        self._dofs = np.concatenate([pos.reshape(-1, 6), rot.reshape(-1, 6), np.broadcast_to(6 * nf + np.arange(6),
                                                                                             (len(ends), 6))], axis=1)
        self._rows = np.repeat(self._dofs, 18, axis=1).ravel()
        self._cols = np.tile(self._dofs, (1, 18)).ravel()
        self._a = a

    def positions(self, y, F):
        """Deformed positions of all nodes ``(nv, 3)`` from the position rows of ``y`` and ``F``."""
        top, fr = self.topology, self.frame
        return y[: len(top.free)][top.vertex_free] + fr.size * fr.periodic_shift @ np.asarray(F).T

    def _local(self, y, F):
        """``(m, 12)`` element variables ``x_i, x_j, g_i, g_j``."""
        nf = len(self.topology.free)
        x = y[:nf][self._ends] + self._a * self._shift @ np.asarray(F).T  # (m, 2, 3)
        g = y[nf:][self._ends]
        return np.concatenate([x.reshape(-1, 6), g.reshape(-1, 6)], axis=1)

    def _energies(self, c, Ri, Rj, frames=None):
        """``(axial, bending + torsion)`` per element from the chords ``c = x_j - x_i`` (3 arrays or jets) and
        node rotations ``Ri, Rj`` (:func:`_node_rotations`), and the rest ``frames`` (:func:`_rest_frames`;
        default the frame's own)."""
        L0, _, n0, b0 = self._frames if frames is None else frames
        length = jets.sqrt(_dot(c, c))
        ni, bi = _apply(Ri, n0), _apply(Ri, b0)
        nj, bj = _apply(Rj, n0), _apply(Rj, b0)
        a_i, a_j = _dot(c, ni) / length, _dot(c, nj) / length
        b_i, b_j = _dot(c, bi) / length, _dot(c, bj) / length
        twist = 0.5 * (_dot(bi, nj) - _dot(ni, bj))
        stretch = length - L0
        axial = (0.5 * self.axial_stiffness) * (stretch * stretch) / L0
        bend = (2.0 * self.bending_stiffness) * (a_i * a_i + a_i * a_j + a_j * a_j + b_i * b_i + b_i * b_j
                                                 + b_j * b_j) / L0
        torsion = (0.5 * self.torsion_stiffness) * (twist * twist) / L0
        return axial, bend + torsion

    def _strain_map(self, pmat):
        """``(m, 12, 6)``: derivative of the element variables w.r.t. the strain parameters ``t``."""
        p = pmat.reshape(3, 3, 6)  # F[k, l] = p[k, l] . t
        d = self._a * np.einsum("klm,eil->eikm", p, self._shift)  # (m, 2, 3, 6)
        out = np.zeros((len(self._ends), 12, 6))
        out[:, :6] = d.reshape(-1, 6, 6)
        return out

    def evaluate(self, y, F, pmat, order=2):
        """Energy and, for ``order`` 1 and 2, gradient and Hessian (CSR) at ``(y (2 nf, 3), F)``; as
        :meth:`ShellEnergy.evaluate`, with ``stretch`` the axial and ``bend`` the bending and torsion energy."""
        y = np.asarray(y, dtype=np.float64)
        z = _chord_variables(self._local(y, F))
        if order == 0:
            axial, bend = self._energies(list(z[:, :3].T), _node_rotations(z[:, 3:6]), _node_rotations(z[:, 6:]))
            return Evaluation(stretch=float(axial.sum()), bend=float(bend.sum()))
        hessian = order >= 2
        c = jets.Jet.variables(z, hessian)[:3]
        axial, bend = self._energies(c, _node_rotations(z[:, 3:6], 9, 3, hessian),
                                     _node_rotations(z[:, 6:], 9, 6, hessian))
        total = axial + bend
        g = total.grad @ CHORD
        B = self._strain_map(np.asarray(pmat, dtype=np.float64))
        grad = np.concatenate([g, (g[:, None, :] @ B)[:, 0]], axis=1)  # (m, 18)
        gradient = np.zeros(self.n_dofs)
        np.add.at(gradient, self._dofs.ravel(), grad.ravel())
        hessian = None
        if order >= 2:
            H = CHORD.T @ total.hess @ CHORD
            HB = H @ B
            full = np.empty((len(H), 18, 18))
            full[:, :12, :12] = H
            full[:, :12, 12:] = HB
            full[:, 12:, :12] = HB.transpose(0, 2, 1)
            full[:, 12:, 12:] = B.transpose(0, 2, 1) @ HB
            hessian = sp.coo_matrix((full.ravel(), (self._rows, self._cols)), shape=(self.n_dofs,) * 2).tocsr()
        return Evaluation(stretch=float(axial.val.sum()), bend=float(bend.val.sum()), gradient=gradient,
                          hessian=hessian)

    def rest_derivatives(self, y, F, pmat, gauge=()):
        """Derivatives with respect to the rest positions ``X (nv, 3)`` of all nodes, as
        :meth:`ShellEnergy.rest_derivatives`: ``(rest_gradient (nv, 3), mixed (n_dofs, 3 nv) COO)``; the
        ``gauge`` free nodes are held at their rest positions, so the struts they end move with ``X`` too."""
        top, nv = self.topology, len(self.frame.nodes)
        z = np.concatenate([_chord_variables(self._local(np.asarray(y, dtype=float), F)), self._rest_chord], axis=1)
        variables = jets.Jet.variables(z)  # chord, rotations, rest chord
        frames = _rest_frames(variables[9:12], self._helper)
        axial, bend = self._energies(variables[:3], _node_rotations(z[:, 3:6], 12, 3), _node_rotations(z[:, 6:9], 12, 6),
                                     frames)
        total = axial + bend
        B = self._strain_map(np.asarray(pmat, dtype=np.float64))
        rest_cols = (3 * self.frame.edges[:, :, None] + np.arange(3)).reshape(-1, 6)
        rest_chord = CHORD[:3, :6]  # the rest chord X_j - X_i, as of the current one
        H = CHORD.T @ total.hess[:, :9, :9] @ CHORD  # (m, 12, 12) local
        g = total.grad[:, :9] @ CHORD
        blocks = [(CHORD.T @ total.hess[:, :9, 9:] @ rest_chord, rest_cols,
                   np.arange(len(rest_cols)))]
        rest_gradient = np.zeros(3 * nv)
        np.add.at(rest_gradient, rest_cols.ravel(), (total.grad[:, 9:] @ rest_chord).ravel())
        # a gauge node's position is its rest position: its struts' ends follow X there
        gauge_node = np.full(len(top.free), -1, dtype=np.int64)
        gauge = np.asarray(gauge, dtype=np.int64)
        gauge_node[gauge] = top.free[gauge]
        for end in range(2):
            e = np.flatnonzero(gauge_node[self._ends[:, end]] >= 0)
            cols = 3 * gauge_node[self._ends[e, end]][:, None] + np.arange(3)
            blocks.append((H[e, :, 3 * end:3 * end + 3], cols, e))
            np.add.at(rest_gradient, cols.ravel(), g[e, 3 * end:3 * end + 3].ravel())
        rows, columns, values = [], [], []
        for M, cols, e in blocks:  # M (k, 12, c): node dofs' rows, then the strain parameters' (B^T M)
            full = np.concatenate([M, np.einsum("eim,eic->emc", B[e], M)], axis=1)  # (k, 18, c)
            rows.append(np.repeat(self._dofs[e][:, :, None], cols.shape[1], axis=2).ravel())
            columns.append(np.repeat(cols[:, None, :], 18, axis=1).ravel())
            values.append(full.ravel())
        mixed = sp.coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(columns))),
                              shape=(self.n_dofs, 3 * nv))
        return rest_gradient.reshape(nv, 3), mixed


class NodeRotations:
    """Stretch-test gauge for systems whose rows of ``y`` from ``_rotation_start`` on are node rotations
    (Cayley vectors), not positions: the frame's and the hybrid's."""

    def _impose_stretch(self, q, stretch, direction):
        """:meth:`Homogenization._impose_stretch` on the positions; rotations are left as they are."""
        out = super()._impose_stretch(q, stretch, direction)
        rotations = slice(3 * self._rotation_start, 3 * self._nf)
        out[rotations] = q[rotations]
        return out

    def _regauge(self, y, F, basis):
        """:meth:`Homogenization._regauge` on the positions; node rotations composed with the gauge rotation."""
        q = super()._regauge(y, F, basis)
        rotation, _ = gauge_rotation(F, basis)
        start = self._rotation_start
        q[3 * start:3 * self._nf] = cayley_vector(rotation.T @ cayley(y[start:])).ravel()
        return q

    def elastic_energy(self, x, F=np.eye(3), rotations=None):
        """``(stretch, bend)`` energy (J; a frame's axial and bending + torsion) of vertices or nodes at
        ``x (nv, 3)`` (only the free ones' rows are read), lattice vectors ``F a``, and the node rotations
        (Cayley vectors, one row per rotation row of ``y``; default none)."""
        top = self.shell_energy.topology
        n = self._nf - self._rotation_start
        g = np.zeros((n, 3)) if rotations is None else np.asarray(rotations, dtype=float)
        y = np.vstack([np.asarray(x, dtype=float)[top.free], g])
        ev = self.shell_energy.evaluate(y, np.asarray(F, dtype=float), np.zeros((9, 6)), order=0)
        return ev.stretch, ev.bend


class FrameHomogenization(NodeRotations, Homogenization):
    """Periodic homogenization of a strut frame (module notes).

    Everything :class:`Homogenization` offers on a shell, on a frame: :meth:`stretch` (``energy``,
    ``stretch_energy`` = axial, ``bending_energy`` = bending + torsion, ``F``, ``converged``, ...),
    :meth:`stiffness_profile`, :meth:`stress_strain`, :meth:`elasticity_tensor` (Voigt xx, yy, zz, yz,
    xz, xy, engineering shear, Pa), :meth:`youngs_modulus`, :meth:`poisson_ratio`, and derivatives with
    respect to the rest node positions (:meth:`sensitivities`, :meth:`rest_gradient`; chain them with
    ``StrutNetwork.jacobian()`` for derivatives w.r.t. the cell's sites and metrics).

    Newton residuals are scaled by the bending energy scale ``EI / a`` (so bending-dominated equilibria
    are resolved as tightly as stretch-dominated ones); rounding of the stiff axial terms puts a floor of
    about ``4 (a / r)^2 (a / L_min) 1e-16`` under them (``1e-8`` for ``r = 0.002 a`` and struts of
    ``0.013 a``), so tolerances far below the default are met only through the Newton-correction test,
    if at all.

    Parameters
    ----------
    network : StrutNetwork or PeriodicFrame or object with ``nodes, edges, size, periodic_source, periodic_shift``
    material : Material
        ``E`` and ``nu`` of the struts (``thickness`` is not used).
    radius : float or (m,) array_like
        Strut radius, m: one for all, or one per strut (in ``network.edges`` order).
    options : NewtonOptions

    Raises
    ------
    ValueError
        Bad network arrays (:class:`PeriodicFrame`), a radius that is not positive or is larger than half
        its strut (:func:`strut_radii`), or a material that is not a ``Material``.
    """

    def __init__(self, network, material=Material(), radius=None, options=NewtonOptions()):
        if not isinstance(material, Material):
            raise ValueError(f"material must be a Material, got {type(material).__name__}")
        if radius is None:
            raise ValueError("radius (m) is required: the struts' circular cross-section")
        self.shell = self.frame = PeriodicFrame.from_network(network)
        self.radii = strut_radii(radius, self.frame.lengths)
        self.material = material
        self.options = options
        energy = FrameEnergy(self.frame, material, self.radii)
        free = energy.topology.free
        nf = len(free)
        a = self.frame.size
        # the bending energy scale EI/a: the smaller of the two, so bending-dominated frames converge as tightly
        self._set_energy(energy, np.vstack([self.frame.nodes[free], np.zeros((nf, 3))]),
                         float(np.mean(energy.bending_stiffness)) / a,
                         np.concatenate([np.full(3 * nf, a), np.ones(3 * nf + 6)]))
        self._rotation_start = nf

    def relative_density(self):
        """Solid volume fraction ``sum pi r^2 L / a^3`` (slender estimate: joint overlaps double-counted)."""
        return float(np.sum(np.pi * self.radii**2 * self.frame.lengths) / self.volume)
