"""What the shell and frame homogenizations return: stretch results, stiffness profiles, stress-strain curves and
rest-position sensitivities (plain frozen dataclasses)."""

from dataclasses import dataclass, field

import numpy as np

from starvoronoi.mechanics.directions import unit_vector
from starvoronoi.mechanics.gauge import gauge_basis


@dataclass(frozen=True, eq=False)
class StretchResult:
    """Equilibrium of a stretch test (math.md §6).

    Attributes
    ----------
    direction : (3,) float array
        Unit stretch direction ``d``.
    strain : float
        Prescribed ``eps``.
    energy : float
        Elastic energy of the cell (stretch + bend, constraint term excluded), J.
    stretch_energy, bending_energy : float
        Its two parts, J.
    stress : float
        Directional stress ``dU/deps / V`` (Pa): the energy's derivative with respect to
        the stretch ``|F d|`` at equilibrium, per cell volume.
    F : (3, 3) float array
        Deformation gradient, in the gauge where ``F d = |F d| d`` (module docstring).
    x : (nv, 3) float array
        Equilibrium positions of all mesh vertices, m (consistent with ``F``).
    iterations : int
        Newton steps.
    residual : float
        Largest gradient entry, scaled by ``a / (k_s a^2)`` for positions and
        ``1 / (k_s a^2)`` for strains.
    converged : bool
        Residual below tolerance, reached by full Newton steps with a positive definite
        exact Hessian (factorized at the last iterate or an earlier one of the final
        contraction), or a last such Newton step below tolerance (see
        :class:`NewtonOptions`): a stable equilibrium. Never trust the other fields when
        False; ``message`` says what happened.
    constraint : str
        ``"exact"`` or ``"penalty"``.
    penalty : float
        The penalty weight used, J (0 for ``"exact"``).
    constraint_error : float
        ``|d^T F^T F d - (1 + eps)^2| / (1 + eps)^2``.
    message : str
        Why Newton's method stopped.
    timings : dict
        Time (s) in assembly, factorization, solves and line search; factorization count.
    dofs : (n_dofs,) float array
        The solution ``q`` in this test's gauge (module docstring), e.g. to start a
        nearby test from (``stretch(..., initial=result.dofs)``).
    """

    direction: np.ndarray
    strain: float
    energy: float
    stretch_energy: float
    bending_energy: float
    stress: float
    F: np.ndarray
    x: np.ndarray
    iterations: int
    residual: float
    converged: bool
    constraint: str
    penalty: float
    constraint_error: float
    message: str
    timings: dict = field(repr=False)
    dofs: np.ndarray = field(repr=False)

    @property
    def basis(self):
        """The gauge basis ``Q = [d, t1, t2]`` (see :func:`gauge_basis`)."""
        return gauge_basis(self.direction)

    def strain_along(self, u):
        """Engineering strain ``|F u| - 1`` along the unit vector ``u``."""
        return float(np.linalg.norm(self.F @ unit_vector(u, "u")) - 1.0)

    def poisson_ratio(self, u):
        """``-strain_along(u) / strain`` (e.g. ``nu_xy`` for ``d = x``, ``u = y``)."""
        return -self.strain_along(u) / self.strain

    @property
    def transverse_strains(self):
        """Strains ``(|F t1| - 1, |F t2| - 1)`` along the two other gauge axes (``y, z`` for ``d = x``)."""
        Q = self.basis
        return np.array([self.strain_along(Q[:, 1]), self.strain_along(Q[:, 2])])


@dataclass(frozen=True, eq=False)
class StiffnessProfile:
    """Energies of stretch tests over many directions at one strain.

    Attributes
    ----------
    directions : (n, 3) float array
        Unit directions.
    strain : float
    energy : (n,) float array
        Equilibrium energy per direction, J (``nan`` where not converged).
    converged : (n,) bool array
    iterations : (n,) int array
        Newton steps per direction (0 for the linear profile).
    """

    directions: np.ndarray
    strain: float
    energy: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray


@dataclass(frozen=True, eq=False)
class StressStrainCurve:
    """Stretch tests along one direction over increasing strains (continuation).

    Attributes
    ----------
    direction : (3,) float array
    strain : (n,) float array
    energy : (n,) float array
        J; ``nan`` where not converged.
    sqrt_energy : (n,) float array
        ``sqrt(U)``, the paper's stress proxy, J^1/2.
    stress : (n,) float array
        ``dU/deps / V``, Pa.
    F : (n, 3, 3) float array
    converged : (n,) bool array
    results : tuple of StretchResult
    """

    direction: np.ndarray
    strain: np.ndarray
    energy: np.ndarray
    sqrt_energy: np.ndarray
    stress: np.ndarray
    F: np.ndarray
    converged: np.ndarray
    results: tuple = field(repr=False)


@dataclass(frozen=True, eq=False)
class StretchSensitivities:
    """Derivatives of a stretch result with respect to the rest positions ``X (nv, 3)``.

    Attributes
    ----------
    energy : (nv, 3) float array
        ``dU/dX``, N.
    F : (3, 3, nv, 3) float array
        ``dF/dX``, 1/m.
    """

    energy: np.ndarray
    F: np.ndarray
