"""Energy, gradient and sparse Hessian of a periodic shell (math.md §6).

Degrees of freedom ``q = [y (nf, 3) raveled, t (6,)]``: the positions of the free
vertices (m) and six strain parameters with ``vec(F) = pmat @ t`` (``pmat`` chooses how
``F`` is parametrized, see :mod:`.homogenization`). The Hessian is a block sparse
(3x3 blocks) matrix over ``nf + 2`` block nodes, the last two holding ``t``; its
pattern is fixed once (from the elements' block pairs, sorted and deduplicated: the
COO-to-CSR step done a single time), and each assembly only adds into the blocks and
gathers them into the CSR data of that pattern.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from starvoronoi.mechanics import _shell_kernels as kernels
from starvoronoi.mechanics.shell_cell import topology as periodic_topology


@dataclass(frozen=True)
class Evaluation:
    """The energy of one configuration and, on request, its derivatives.

    Attributes
    ----------
    stretch, bend : float
        Membrane and bending energies, J.
    gradient : (n_dofs,) float array or None
        ``dU/dq`` (N for positions, J for ``t``).
    hessian : (n_dofs, n_dofs) scipy.sparse.csr_matrix or None
        ``d^2U/dq^2``, with its fixed pattern (explicit zeros included).
    """

    stretch: float
    bend: float
    gradient: np.ndarray = None
    hessian: sp.csr_matrix = None

    @property
    def energy(self):
        """Total elastic energy, J."""
        return self.stretch + self.bend


def _element_nodes(elements, n_free):
    """Block nodes ``(ne, k + 2)`` of each element: its slots' free vertices, then the ``t`` blocks (-1 if unshifted)."""
    ne, k = elements.source.shape
    shifted = np.any(elements.shift != 0, axis=(1, 2))
    nodes = np.full((ne, k + 2), -1, dtype=np.int64)
    nodes[:, :k] = elements.source
    nodes[shifted, k] = n_free
    nodes[shifted, k + 1] = n_free + 1
    return nodes


def hinge_parameters(material):
    """The hinge kernels' parameters ``(k, rule)`` of ``material.bending`` (see :mod:`._shell_kernels`)."""
    if material.bending == "kirchhoff":
        return np.array([0.5 * material.flexural_rigidity, kernels.KIRCHHOFF_HINGE])
    return np.array([material.bending_stiffness, kernels.PAPER_HINGE])


class ShellEnergy:
    """The discrete shell energy of a periodic cell.

    Parameters
    ----------
    shell : PeriodicShell
    material : Material
    """

    def __init__(self, shell, material):
        self.shell = shell
        self.material = material
        self.topology = periodic_topology(shell)
        top = self.topology
        self.n_free = top.free.size
        self.n_dofs = 3 * self.n_free + 6
        self._params = {
            kernels.MEMBRANE: np.array([material.stretch_stiffness, material.poisson_ratio]),
            kernels.HINGE: hinge_parameters(material),
        }
        self._elements = {kernels.MEMBRANE: top.membranes, kernels.HINGE: top.hinges}
        self._constants = {
            kind: kernels.all_constants(np.ascontiguousarray(el.rest), kind, self._params[kind])
            for kind, el in self._elements.items()
        }
        self._build_pattern()

    def _build_pattern(self):
        """Block pattern (CSR over ``nf + 2`` block nodes) and each element's block-pair data indices."""
        nb = self.n_free + 2
        nodes = {kind: _element_nodes(el, self.n_free) for kind, el in self._elements.items()}
        codes = [np.arange(nb) * (nb + 1)]  # diagonal blocks, always present
        t_nodes = np.array([nb - 2, nb - 1])
        codes.append((t_nodes[:, None] * nb + t_nodes[None, :]).ravel())
        pair_codes = {}
        for kind, nd in nodes.items():
            r = nd[:, :, None]
            c = nd[:, None, :]
            valid = (r >= 0) & (c >= 0)
            pc = np.where(valid, r * nb + c, -1)
            pair_codes[kind] = pc
            codes.append(pc[valid])
        unique = np.unique(np.concatenate(codes))
        block_row = unique // nb
        block_col = unique % nb
        self._n_blocks = unique.size
        # The scalar CSR pattern: row 3 R + i holds, block by block in column order, 3 C + (0, 1, 2).
        blocks_in_row = np.bincount(block_row, minlength=nb)
        row_lengths = np.repeat(3 * blocks_in_row, 3)
        self._indptr = np.concatenate([[0], np.cumsum(row_lengths)]).astype(np.int64)
        first_block = np.concatenate([[0], np.cumsum(blocks_in_row)])[block_row]
        blk, i, c = np.meshgrid(np.arange(unique.size), np.arange(3), np.arange(3), indexing="ij")
        position = self._indptr[3 * block_row[blk] + i] + 3 * (blk - first_block[blk]) + c
        self._indices = np.empty(9 * unique.size, dtype=np.int64)
        self._indices[position.ravel()] = (3 * block_col[blk] + c).ravel()
        # csr data = block data (raveled) gathered in this order.
        self._gather = np.argsort(position.ravel())
        self._block_map = {}
        for kind, pc in pair_codes.items():
            bm = np.searchsorted(unique, pc)
            bm[pc < 0] = -1
            self._block_map[kind] = np.ascontiguousarray(bm, dtype=np.int64)

    # -------------------------------------------------------------------------------- evaluation

    def positions(self, y, F):
        """Deformed positions of all mesh vertices ``(nv, 3)`` from free positions ``y (nf, 3)`` and ``F``."""
        top = self.topology
        return y[top.vertex_free] + self.shell.size * self.shell.periodic_shift @ np.asarray(F).T

    def evaluate(self, y, F, pmat, order=2):
        """Energy and, for ``order`` 1 and 2, gradient and Hessian at ``(y, F)``.

        Parameters
        ----------
        y : (nf, 3) float array
            Free vertex positions, m.
        F : (3, 3) float array
            Deformation gradient; must equal ``reshape(pmat @ t, (3, 3))`` for the ``t``
            the derivatives are taken with respect to.
        pmat : (9, 6) float array
        order : int

        Returns
        -------
        Evaluation
        """
        y = np.ascontiguousarray(y, dtype=np.float64)
        F = np.ascontiguousarray(F, dtype=np.float64)
        pmat = np.ascontiguousarray(pmat, dtype=np.float64)
        gradient = np.zeros(self.n_dofs) if order >= 1 else np.zeros(0)
        data = np.zeros((self._n_blocks if order >= 2 else 0, 3, 3))
        energies = {}
        for kind, el in self._elements.items():
            energies[kind] = kernels.assemble(
                kind, el.source, el.shift, self._constants[kind], y, F, self.shell.size, pmat,
                order, self._block_map[kind], data, gradient,
            )
        hessian = None
        if order >= 2:
            n = 3 * (self.n_free + 2)
            hessian = sp.csr_matrix((data.reshape(-1)[self._gather], self._indices, self._indptr), shape=(n, n))
        return Evaluation(
            stretch=energies[kernels.MEMBRANE],
            bend=energies[kernels.HINGE],
            gradient=gradient if order >= 1 else None,
            hessian=hessian,
        )

    def rest_derivatives(self, y, F, pmat, gauge=()):
        """Derivatives with respect to the rest positions ``X (nv, 3)`` of all mesh vertices.

        Parameters
        ----------
        y, F, pmat
            As for :meth:`evaluate`.
        gauge : sequence of int
            Free vertices (indices into ``topology.free``) held at their rest positions:
            their slots move with ``X`` too.

        Returns
        -------
        rest_gradient : (nv, 3) float array
            Partial ``dU/dX`` at fixed free degrees of freedom, N.
        mixed : (n_dofs, 3 nv) scipy.sparse.coo_matrix
            ``d^2U / dq dX`` (columns ``3 v + c``), N/m or N, as the elements' entries with
            duplicates unsummed (products need no conversion; ``.tocsr()`` sums them).
        """
        top = self.topology
        nv = self.shell.rest_vertices.shape[0]
        gauge_vertex = np.full(self.n_free, -1, dtype=np.int64)
        gauge = np.asarray(gauge, dtype=np.int64)
        gauge_vertex[gauge] = top.free[gauge]
        rest_gradient = np.zeros(3 * nv)
        parts = []
        for kind, el in self._elements.items():
            ne, k = el.source.shape
            shifted = np.any(el.shift != 0, axis=(1, 2))
            n_gauge = np.sum(gauge_vertex[el.source] >= 0, axis=1)
            size = int(np.sum((3 * k + 6 * shifted) * 3 * (k + n_gauge)))
            rows = np.empty(size, dtype=np.int64)
            cols = np.empty(size, dtype=np.int64)
            vals = np.empty(size)
            count = kernels.assemble_rest(
                kind, el.source, el.shift, np.ascontiguousarray(el.rest), el.rest_vertex, self._constants[kind],
                self._params[kind], np.ascontiguousarray(y, dtype=np.float64), np.ascontiguousarray(F, dtype=np.float64),
                self.shell.size, np.ascontiguousarray(pmat, dtype=np.float64), gauge_vertex, rows, cols, vals,
                rest_gradient,
            )
            parts.append((rows[:count], cols[:count], vals[:count]))
        rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
        mixed = sp.coo_matrix((vals, (rows, cols)), shape=(self.n_dofs, 3 * nv))
        return rest_gradient.reshape(nv, 3), mixed
