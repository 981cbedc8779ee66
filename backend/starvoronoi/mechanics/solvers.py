"""Sparse factorization with an inertia check, and Newton's method with line search.

The linear solver is SciPy's SuperLU in symmetric mode (a symmetric fill-reducing
ordering, diagonal pivots only). For a symmetric matrix factored that way the signs of
``U``'s diagonal are the signs of its eigenvalues (Sylvester's law of inertia), so each
factorization also certifies whether the Hessian is positive definite.

Chosen by measurement (``benchmarks/mechanics.py``, figures in ``benchmarks/README.md``;
the paper's 3-site cell, 1.1k dofs, one thread): SuperLU symmetric mode 25 ms; SuperLU's
default (COLAMD, partial pivoting) 1.8x slower; CHOLMOD through cholespy 0.76x and QDLDL
0.64-0.72x, not worth a dependency; CHOLMOD through scikit-sparse not installable by pip
alone; MKL PARDISO (pypardiso) 0.12x when refactorizing after one symbolic analysis, but
~0.9 GB of MKL and a private phase API for a third of a stretch test's time: not adopted.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh, splu


def lowest_mode(matrix, metric, shift=1e-8):
    """Eigenvector of the most negative eigenvalue of ``matrix v = lambda diag(metric) v``, or None if none is negative.

    Shift-invert Lanczos around ``-sigma diag(metric)``, with the smallest
    ``sigma = shift * 100^k`` that makes the shifted matrix positive definite: every
    eigenvalue then lies above ``-sigma``, and the nearest one is the lowest.

    Parameters
    ----------
    matrix : (n, n) scipy.sparse matrix
        Symmetric.
    metric : (n,) float array
        Positive weights of the eigenproblem.
    shift : float
        First relative shift tried.

    Returns
    -------
    (n,) float array or None
    """
    metric_matrix = sp.diags(metric)
    sigma = shift
    while sigma < 1e8:
        fac = Factorization(matrix + sigma * metric_matrix)
        if fac.positive_definite:
            break
        sigma *= 100.0
    else:
        return None
    if sigma == shift:
        return None  # positive definite up to the first shift: nothing to escape along
    n = matrix.shape[0]
    inverse = LinearOperator((n, n), matvec=fac.solve, dtype=np.float64)
    values, vectors = eigsh(matrix, k=1, M=metric_matrix, sigma=-sigma, OPinv=inverse, which="LM")
    return vectors[:, 0] if values[0] < 0 else None


class Factorization:
    """A sparse LU factorization of a symmetric matrix that knows whether the matrix is positive definite.

    Parameters
    ----------
    matrix : (n, n) scipy.sparse matrix
        Symmetric.

    Attributes
    ----------
    positive_definite : bool
        True when every pivot is positive (certified by the inertia of the symmetric
        factorization); False for singular, indefinite or pivoted factorizations.
    """

    def __init__(self, matrix):
        if sp.issparse(matrix) and matrix.format == "csr":
            # Symmetric: the CSR arrays of A are the CSC arrays of A^T = A, no conversion needed.
            matrix = sp.csc_matrix((matrix.data, matrix.indices, matrix.indptr), shape=matrix.shape)
        matrix = sp.csc_matrix(matrix)
        try:
            self._lu = splu(
                matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True, Equil=False)
            )
        except RuntimeError:  # exactly singular
            self._lu = None
            self.positive_definite = False
            return
        symmetric_pivots = np.array_equal(self._lu.perm_r, self._lu.perm_c)
        self.positive_definite = bool(symmetric_pivots and np.all(self._lu.U.diagonal() > 0))

    def solve(self, rhs):
        """``matrix^-1 rhs`` for ``rhs (n,)`` or ``(n, r)``."""
        if self._lu is None:
            raise np.linalg.LinAlgError("the matrix is singular")
        return self._lu.solve(np.asarray(rhs, dtype=np.float64))


@dataclass(frozen=True)
class NewtonOptions:
    """Settings of :func:`minimize`.

    Attributes
    ----------
    tolerance : float
        Converged when the scaled gradient's largest entry is at most this (see
        :func:`minimize`) and the last step used a positive definite exact Hessian, or
        when a Newton step with a positive definite exact Hessian moves no dof by more
        than this many dof scales and lowers the energy by at most ``tolerance^2``
        energy scales (then that step is the last). The second test is needed on meshes
        with needle triangles: their stiffness ``|H|`` puts a rounding floor
        ``~ |H| ulp(q)`` under the gradient that can lie above any fixed tolerance.
    max_iterations : int
        Newton steps before giving up.
    armijo : float
        Sufficient-decrease constant of the backtracking line search.
    max_backtracks : int
        Step halvings before the line search gives up.
    initial_shift : float
        Smallest diagonal shift, relative to the Hessian's own diagonal, tried when the
        exact Hessian is not positive definite (see :func:`minimize`).
    max_saddle_escapes : int
        Times a stationary point whose Hessian is indefinite (e.g. a flat wall past its
        buckling load) may be left along a direction of negative curvature.
    saddle_step : float
        Largest dof move of the first escape trial, in dof scales (m: cell sizes).
    reuse_contraction : float
        A positive definite factorization is kept for the next step while each full step
        taken with it shrinks the residual by at least this factor (0 refactorizes every
        step). Near the solution this trades factorizations for cheap solves.
    """

    tolerance: float = 1e-9
    max_iterations: int = 100
    armijo: float = 1e-4
    max_backtracks: int = 40
    initial_shift: float = 1e-8
    max_saddle_escapes: int = 5
    saddle_step: float = 0.05
    reuse_contraction: float = 0.1


MAX_SHIFT = 1e4
"""Largest relative diagonal shift: ``H + 1e4 |diag H|`` not positive definite means a broken Hessian."""


@dataclass
class NewtonResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    q : (n,) float array
        Final iterate.
    energy : float
        Objective there.
    iterations : int
        Newton steps taken.
    residual : float
        Largest scaled gradient entry at ``q``.
    converged : bool
    message : str
        Why the iteration stopped.
    timings : dict
        Seconds spent in ``"assembly"``, ``"factorization"``, ``"solve"`` and
        ``"line_search"``, and the count of ``"factorizations"``.
    """

    q: np.ndarray
    energy: float
    iterations: int
    residual: float
    converged: bool
    message: str
    timings: dict = field(default_factory=dict)


def _scaled_residual(energy, gradient, dof_scale, energy_scale):
    """``max |gradient * dof_scale| / energy_scale``, ``inf`` where the energy is not finite."""
    return float(np.max(np.abs(gradient * dof_scale)) / energy_scale) if np.isfinite(energy) else np.inf


def _newton_step_within(step, slope, dof_scale, energy_scale, tolerance):
    """Whether a Newton step moves every dof by at most ``tolerance`` dof scales and its decrement is below ``tolerance^2``.

    ``-slope = g^T H^-1 g`` is twice the energy above the equilibrium (the Newton
    decrement); ``tolerance^2 energy_scale`` is what a scaled gradient of ``tolerance``
    leaves on a Hessian of unit scaled stiffness.
    """
    return bool(np.max(np.abs(step) / dof_scale) <= tolerance and -slope <= tolerance**2 * energy_scale)


def minimize(objective, q0, dof_scale, energy_scale, options=NewtonOptions()):
    """Minimize a smooth function by Newton's method with a backtracking line search.

    Each step uses the exact Hessian if its factorization is positive definite. Otherwise
    it uses the exact Hessian plus ``mu diag(|H_ii|)`` for the smallest
    ``mu = initial_shift * 10^k`` that is positive definite, starting a decade below the
    last shift that worked (a Levenberg-Marquardt step): unlike a per-element
    positive semidefinite projection, this keeps the negative curvature of a buckling
    mode, so the step follows that mode instead of creeping along it, and scaling by the
    diagonal shifts a stiff needle triangle's dofs as much as a soft wall's, relative to
    their stiffness. A positive definite exact factorization is reused while it keeps
    contracting the residual (``NewtonOptions.reuse_contraction``). A stationary point
    whose Hessian is indefinite is left along the lowest mode (:func:`lowest_mode`).

    Parameters
    ----------
    objective : callable
        ``objective(q, order) -> (energy, gradient, hessian)``; ``order`` 0 needs only
        the energy, 1 also the gradient, 2 all three (gradient zero and Hessian identity
        on fixed dofs).
    q0 : (n,) float array
        Start.
    dof_scale : (n,) float array
        Typical magnitude of each dof (m for positions, 1 for strains): the residual is
        ``max |gradient * dof_scale| / energy_scale``.
    energy_scale : float
        Typical energy, J.
    options : NewtonOptions

    Returns
    -------
    NewtonResult
    """
    newton = _Newton(objective, dof_scale, energy_scale, options)
    q = np.array(q0, dtype=np.float64)
    energy, gradient, hessian = newton.evaluate(q)
    certified = False  # whether the last step was a full one with a positive definite exact Hessian
    kept = None  # a positive definite exact factorization still worth reusing
    shift = 0.0  # the last relative diagonal shift that made the Hessian positive definite
    message = "maximum number of iterations reached"
    converged = False
    iterations = 0
    escapes = 0
    residual = np.inf
    while True:
        previous = residual
        residual = _scaled_residual(energy, gradient, dof_scale, energy_scale)
        if not np.isfinite(residual):
            message = "energy or gradient not finite"
            break
        if kept is not None and not (certified and residual <= options.reuse_contraction * previous):
            kept = None
        fac = None
        if residual <= options.tolerance and not certified:
            fac = newton.factorize(hessian)
            certified = fac.positive_definite
            if not certified:
                lower = newton.escape(q, energy, hessian) if escapes < options.max_saddle_escapes else None
                if lower is None:
                    message = "stationary point whose Hessian is not positive definite (not a strict minimum)"
                    break
                escapes += 1
                q = lower
                energy, gradient, hessian = newton.evaluate(q)
                continue
        if residual <= options.tolerance and certified:
            converged, message = True, "converged"
            break
        if iterations >= options.max_iterations:
            break
        fac = fac or kept or newton.factorize(hessian)
        exact = fac.positive_definite
        kept = fac if exact and options.reuse_contraction > 0 else None
        if not exact:
            fac, shift = newton.shifted(hessian, max(options.initial_shift, 0.1 * shift))
        if fac is None:
            message = "could not make the Hessian positive definite"
            break
        step, slope = newton.step(fac, gradient)
        if exact and _newton_step_within(step, slope, dof_scale, energy_scale, options.tolerance):
            # The correction to the equilibrium is below tolerance in every dof and in energy,
            # though the gradient may not be: it cannot be resolved below ~|H| ulp(q), which
            # stiff (needle) elements lift above any fixed tolerance.
            q = q + step
            iterations += 1
            energy, gradient, _ = objective(q, 1)
            residual = _scaled_residual(energy, gradient, dof_scale, energy_scale)
            converged, message = True, "converged (Newton correction below tolerance)"
            break
        alpha = newton.line_search(q, energy, step, slope, exact)
        if alpha is None:
            message = "line search failed"
            break
        q = q + alpha * step
        iterations += 1
        certified = exact and alpha == 1.0
        energy, gradient, hessian = newton.evaluate(q)
    return NewtonResult(
        q=q, energy=float(energy), iterations=iterations, residual=residual, converged=converged,
        message=message, timings=newton.timings,
    )


class _Newton:
    """The parts of one :func:`minimize` run: timed evaluation, factorizations (exact or shifted), the solve,
    the saddle escape and the line search, sharing the objective, scales, options and ``timings``."""

    def __init__(self, objective, dof_scale, energy_scale, options):
        self.objective, self.dof_scale, self.energy_scale, self.options = objective, dof_scale, energy_scale, options
        self.timings = dict(assembly=0.0, factorization=0.0, solve=0.0, line_search=0.0, factorizations=0)
        # Diagonal scale in the units of the Hessian: energy_scale / dof_scale^2.
        self.shift_diagonal = energy_scale / dof_scale**2

    def evaluate(self, q):
        """``(energy, gradient, hessian)`` at ``q``, timed as assembly."""
        start = time.perf_counter()
        out = self.objective(q, 2)
        self.timings["assembly"] += time.perf_counter() - start
        return out

    def factorize(self, matrix):
        start = time.perf_counter()
        fac = Factorization(matrix)
        self.timings["factorization"] += time.perf_counter() - start
        self.timings["factorizations"] += 1
        return fac

    def shifted(self, hessian, mu):
        """``(factorization, mu)`` of ``H + mu diag(|H_ii|)`` for the smallest positive definite ``mu >= mu`` tried."""
        floor = self.options.initial_shift * self.shift_diagonal
        metric = sp.diags(np.maximum(np.abs(hessian.diagonal()), floor))
        while mu <= MAX_SHIFT:
            fac = self.factorize(hessian + mu * metric)
            if fac.positive_definite:
                return fac, mu
            mu *= 10.0
        return None, mu

    def step(self, fac, gradient):
        """The Newton step ``-H^-1 g`` of a factorization and its slope ``g . step``."""
        start = time.perf_counter()
        step = -fac.solve(gradient)
        self.timings["solve"] += time.perf_counter() - start
        return step, float(gradient @ step)

    def escape(self, q, energy, hessian):
        """A lower point along the Hessian's lowest (negative-curvature) mode, or None."""
        start = time.perf_counter()
        direction = lowest_mode(hessian, self.shift_diagonal)
        self.timings["saddle_escape"] = self.timings.get("saddle_escape", 0.0) + time.perf_counter() - start
        if direction is None:
            return None
        direction = direction / np.max(np.abs(direction) / self.dof_scale)
        alpha = self.options.saddle_step
        for _ in range(self.options.max_backtracks):
            trials = [q + alpha * direction, q - alpha * direction]
            values = [self.objective(trial, 0)[0] for trial in trials]
            best = int(np.nanargmin(values)) if np.any(np.isfinite(values)) else 0
            if np.isfinite(values[best]) and values[best] < energy - 1e-12 * (abs(energy) + self.energy_scale):
                return trials[best]
            alpha *= 0.5
        return None

    def line_search(self, q, energy, step, slope, exact):
        """Armijo backtracking along ``step`` (a shifted full step is extended while the energy drops); the step
        length, or None if no length is accepted."""
        start = time.perf_counter()
        objective, options = self.objective, self.options
        alpha, accepted = 1.0, False
        # Below this the energy difference drowns in rounding: a positive definite Newton step is trusted.
        negligible = -slope < 1e-13 * (abs(energy) + self.energy_scale)
        for _ in range(options.max_backtracks):
            trial, _, _ = objective(q + alpha * step, 0)
            if np.isfinite(trial) and (trial <= energy + options.armijo * alpha * slope or (negligible and alpha == 1.0)):
                accepted = True
                break
            alpha *= 0.5
        if accepted and not exact and alpha == 1.0:
            # A shifted step along negative curvature is too short by (mu - |lambda|) / mu:
            # go on doubling while the energy keeps dropping (the mode grows geometrically).
            for _ in range(options.max_backtracks):
                longer, _, _ = objective(q + 2.0 * alpha * step, 0)
                if not (np.isfinite(longer) and longer < trial):
                    break
                alpha, trial = 2.0 * alpha, longer
        self.timings["line_search"] += time.perf_counter() - start
        return alpha if accepted else None
