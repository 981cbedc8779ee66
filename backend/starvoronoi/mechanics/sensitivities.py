"""Derivatives of stretch results with respect to the rest positions, by the adjoint of equilibrium (paper Eq. 13)."""

import numpy as np

from starvoronoi.mechanics.cell_system import CellSystem
from starvoronoi.mechanics.gauge import gauge_basis, strain_parametrization
from starvoronoi.mechanics.solvers import Factorization
from starvoronoi.mechanics.stretch_results import StretchSensitivities


class RestSensitivities(CellSystem):
    """:meth:`hessian`, :meth:`mixed_hessian`, :meth:`rest_gradient` and :meth:`sensitivities` of a stretch result."""

    def _state(self, result):
        """``(pmat, fixed dofs)`` of the stretch test a result came from."""
        basis = gauge_basis(result.direction)
        pmat = strain_parametrization(basis)
        fixed = self._fixed_dofs(result.constraint)
        return pmat, fixed

    def hessian(self, result):
        """Hessian ``d^2U/dq^2 (n_dofs, n_dofs)`` (CSR) of the result's stretch test at its solution.

        Includes the penalty term for ``constraint="penalty"``; rows and columns of fixed
        dofs (gauge vertices, and ``T11`` for ``"exact"``) are zero but for a positive diagonal.
        """
        pmat, fixed = self._state(result)
        target = (1.0 + result.strain) ** 2
        _, _, hessian = self._objective(pmat, fixed, result.penalty, target)(result.dofs, 2)
        return hessian

    def _rest_terms(self, result):
        """``(rest_gradient (nv, 3), mixed (n_dofs, 3 nv) COO)`` at the result, mixed rows of fixed dofs zeroed."""
        pmat, fixed = self._state(result)
        y, F = self._split(result.dofs, pmat)
        rest_gradient, mixed = self.shell_energy.rest_derivatives(y, F, pmat, self.shell_energy.topology.gauge)
        keep = np.ones(mixed.shape[0])
        keep[fixed] = 0.0
        mixed.data *= keep[mixed.row]
        return rest_gradient, mixed

    def mixed_hessian(self, result):
        """``d^2U / dq dX (n_dofs, 3 nv)`` (CSR) at the result: rows ``q`` (fixed dofs zero), columns ``3 v + c``.

        The gauge vertices, held at their rest positions, move with ``X``; their effect
        is included.
        """
        return self._rest_terms(result)[1].tocsr()

    def rest_gradient(self, result, dL_dx=None, dL_dF=None):
        """Total derivative ``dL/dX (nv, 3)`` of an objective ``L(x, F)`` of a stretch result, through equilibrium.

        Uses the implicit function theorem, ``dq/dX = -H^-1 d^2U/dq dX`` (paper Eq. 13),
        applied by one adjoint solve.

        Parameters
        ----------
        result : StretchResult
            A converged result of this homogenization.
        dL_dx : (nv, 3) array_like, optional
            Partial derivative with respect to the result's positions ``x``.
        dL_dF : (3, 3) array_like, optional
            Partial derivative with respect to the result's ``F``.

        Returns
        -------
        (nv, 3) float array
        """
        _, mixed = self._rest_terms(result)
        return self._adjoint(result, mixed, [self._objective_gradient(result, dL_dx, dL_dF)])[0]

    def _objective_gradient(self, result, dL_dx, dL_dF):
        """``(dL/dq, explicit dL/dX)`` of ``L(x, F)``; gauge vertices follow their rest positions."""
        pmat, _ = self._state(result)
        nv = self.shell.rest_vertices.shape[0]
        top = self.shell_energy.topology
        g = np.zeros(self.shell_energy.n_dofs)
        explicit = np.zeros((nv, 3))
        if dL_dx is not None:
            dL_dx = np.asarray(dL_dx, dtype=np.float64).reshape(nv, 3)
            gy = np.zeros((self._nf, 3))
            np.add.at(gy, top.vertex_free, dL_dx)
            g[: 3 * self._nf] = gy.ravel()
            moment = dL_dx.T @ self.shell.periodic_shift  # sum_v dL/dx_v shift_v^T
            g[3 * self._nf :] += self.shell.size * (pmat.T @ moment.ravel())
            explicit[top.free[top.gauge]] += gy[top.gauge]
        if dL_dF is not None:
            g[3 * self._nf :] += pmat.T @ np.asarray(dL_dF, dtype=np.float64).ravel()
        return g, explicit

    def _adjoint(self, result, mixed, terms):
        """``explicit - (H^-1 dL/dq)^T d^2U/dq dX`` for each ``(dL/dq, explicit)`` in ``terms``."""
        if not result.converged:
            raise ValueError("sensitivities need a converged stretch result")
        fac = Factorization(self.hessian(result))
        if not fac.positive_definite:
            raise np.linalg.LinAlgError("the Hessian at the result is not positive definite")
        _, fixed = self._state(result)
        rhs = np.column_stack([g for g, _ in terms])
        rhs[fixed] = 0.0
        adjoint = fac.solve(rhs).reshape(rhs.shape)
        total = -(mixed.T @ adjoint).T
        return [explicit + total[i].reshape(-1, 3) for i, (_, explicit) in enumerate(terms)]

    def sensitivities(self, result):
        """Derivatives of a converged stretch result's energy and ``F`` with respect to the rest positions.

        One factorization of the Hessian at the result and one adjoint solve per output
        (the energy and the free strain parameters of ``F``).

        Parameters
        ----------
        result : StretchResult

        Returns
        -------
        StretchSensitivities
        """
        pmat, fixed = self._state(result)
        y, F = self._split(result.dofs, pmat)
        elastic_gradient = self.shell_energy.evaluate(y, F, pmat, order=1).gradient
        rest_gradient, mixed = self._rest_terms(result)
        fixed = set(fixed.tolist())
        free_t = [m for m in range(6) if 3 * self._nf + m not in fixed]
        terms = [(elastic_gradient, rest_gradient)]
        for m in free_t:
            unit = np.zeros(self.shell_energy.n_dofs)
            unit[3 * self._nf + m] = 1.0
            terms.append((unit, np.zeros_like(rest_gradient)))
        derivatives = self._adjoint(result, mixed, terms)
        nv = rest_gradient.shape[0]
        dF = np.zeros((9, nv, 3))
        for m, dt in zip(free_t, derivatives[1:]):
            dF += pmat[:, m, None, None] * dt[None]
        return StretchSensitivities(energy=derivatives[0], F=dF.reshape(3, 3, nv, 3))
