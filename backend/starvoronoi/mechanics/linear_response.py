"""The linear (small-strain) response of a cell: the rest Hessian condensed onto the strains (paper §4.3).

Condensing the rest Hessian ``[[K_yy, K_yt], [K_yt^T, K_tt]]`` of :class:`~.cell_system.CellSystem` onto the
strain dofs gives ``V C = K_tt - K_yt^T K_yy^-1 K_yt``; ``W = -K_yy^-1 K_yt`` are the fluctuation modes.
"""

import numpy as np

from starvoronoi.mechanics.cell_system import CellSystem
from starvoronoi.mechanics.gauge import strain_parametrization
from starvoronoi.mechanics.solvers import Factorization
from starvoronoi.mechanics.tensors import TensorMeasures


class LinearResponse(CellSystem, TensorMeasures):
    """Elasticity tensor and fluctuation modes of a cell (once, cached), and the moduli of that tensor."""

    def _condensed(self):
        """``(C, W)``: elasticity tensor ``(6, 6)`` Pa and the fluctuation modes ``W (3 nf, 6)`` (m per unit strain)."""
        if self._condensation is None:
            pmat = strain_parametrization(np.eye(3))
            ev = self.shell_energy.evaluate(self._rest_free, np.eye(3), pmat, order=2)
            hessian, _ = self._mask(ev.hessian.tocsr(), self._gauge_dofs)
            n = 3 * self._nf
            k_yy = hessian[:n, :n]
            k_yt = hessian[:n, n:].toarray()
            k_tt = hessian[n:, n:].toarray()
            fac = Factorization(k_yy)
            if not fac.positive_definite:
                raise np.linalg.LinAlgError("the rest Hessian is singular: the structure has a mechanism")
            W = -fac.solve(k_yt)
            schur = k_tt + k_yt.T @ W
            C = 0.5 * (schur + schur.T) / self.volume
            self._condensation = (C, W)
        return self._condensation

    def fluctuation_modes(self):
        """The linear cell response ``W (3 nf, 6)``, m per unit strain: column ``k`` is the displacement of
        the free vertices (rows ``x0, y0, z0, x1, ...``) that minimizes the rest energy under unit Voigt
        strain ``k``; what :meth:`elasticity_tensor` condenses the Hessian with."""
        return self._condensed()[1].copy()

    def elasticity_tensor(self):
        """Homogenized elasticity tensor ``C (6, 6)``, Pa.

        Voigt order xx, yy, zz, yz, xz, xy with engineering shear strains, so the energy
        density of a small strain is ``e^T C e / 2``; from the rest Hessian condensed onto
        the strain degrees of freedom.

        Raises
        ------
        numpy.linalg.LinAlgError
            If the rest Hessian of the vertex positions is singular (a mechanism).
        """
        return self._condensed()[0].copy()
