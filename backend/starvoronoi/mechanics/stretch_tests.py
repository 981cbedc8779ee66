"""Nonlinear stretch tests of a cell (paper Eq. 8, §3.5): one equilibrium, profiles over directions, and
stress-strain curves by continuation."""

import numpy as np

from starvoronoi._checks import real_array, real_number
from starvoronoi.mechanics.directions import unit_vector, unit_vectors
from starvoronoi.mechanics.gauge import gauge_basis, strain_parametrization
from starvoronoi.mechanics.linear_response import LinearResponse
from starvoronoi.mechanics.solvers import minimize
from starvoronoi.mechanics.stretch_results import StiffnessProfile, StressStrainCurve, StretchResult
from starvoronoi.mechanics.tensors import VOIGT, uniaxial_compliance, voigt_dyad

DEFAULT_PENALTY = 1e3
"""The paper's constraint penalty ``k`` (J), for ``constraint="penalty"``."""


def _strain(value, name="strain"):
    """``value`` as a float if it is a finite number > -1 (the stretch ``1 + eps`` must stay positive)."""
    return real_number(value, name, "a finite number > -1", lambda eps: np.isfinite(eps) and eps > -1.0)


class StretchTests(LinearResponse):
    """:meth:`stretch`, :meth:`stiffness_profile` and :meth:`stress_strain`, started from the linear response."""

    def _linear_guess(self, direction, strain, basis):
        """Degrees of freedom of the linear (small-strain) response to the stretch test, in the gauge of ``basis``."""
        try:
            C, W = self._condensed()
            dyad, e = uniaxial_compliance(C, direction)
            e *= strain / (dyad @ e)  # uniaxial stress along d with d^T e d = strain
        except np.linalg.LinAlgError:
            W, e = np.zeros((3 * self._nf, 6)), strain * voigt_dyad(direction)
        T = np.eye(3)
        for m, (i, j) in enumerate(VOIGT):
            T[i, j] += e[m]
        y = self._rest_free + (W @ e).reshape(self._nf, 3)
        return self._regauge(y, T, basis)

    def stretch(self, direction, strain, constraint="exact", penalty=DEFAULT_PENALTY, initial=None):
        """Equilibrium of the stretch test ``d^T F^T F d = (1 + strain)^2`` (paper Eq. 8).

        Parameters
        ----------
        direction : (3,) array_like
            Stretch direction ``d`` (normalized here).
        strain : float
            ``eps > -1``.
        constraint : {"exact", "penalty"}
            ``"exact"`` eliminates the constraint (it holds to rounding); ``"penalty"``
            adds the paper's ``penalty (d^T F^T F d - (1 + eps)^2)^2``.
        penalty : float
            Penalty weight ``k``, J (``"penalty"`` only).
        initial : (n_dofs,) array_like, optional
            Starting degrees of freedom in this direction's gauge (e.g. a nearby
            result's ``dofs``); by default the linear response.

        Returns
        -------
        StretchResult
        """
        d = unit_vector(direction)
        strain = _strain(strain)
        if constraint not in ("exact", "penalty"):
            raise ValueError(f'constraint must be "exact" or "penalty", got {constraint!r}')
        if constraint == "penalty":
            penalty = real_number(penalty, "penalty", "positive", lambda k: np.isfinite(k) and k > 0)
        basis = gauge_basis(d)
        pmat = strain_parametrization(basis)
        target = (1.0 + strain) ** 2
        n_dofs = self.shell_energy.n_dofs
        if initial is None:
            q0 = self._linear_guess(d, strain, basis)
        else:
            q0 = real_array(initial, "initial", f"a ({n_dofs},) array")
        if q0.shape != (n_dofs,):
            raise ValueError(f"initial must have shape ({n_dofs},), got {q0.shape}")
        q0 = self._impose_stretch(q0, 1.0 + strain, d)
        fixed = self._fixed_dofs(constraint)
        objective = self._objective(pmat, fixed, penalty if constraint == "penalty" else 0.0, target)
        newton = minimize(objective, q0, self._dof_scale, self._energy_scale, self.options)
        y, F = self._split(newton.q, pmat)
        ev = self.shell_energy.evaluate(y, F, pmat, order=1)
        stretched = float(np.linalg.norm(F @ d))
        return StretchResult(
            direction=d,
            strain=float(strain),
            energy=ev.energy,
            stretch_energy=ev.stretch,
            bending_energy=ev.bend,
            stress=float(ev.gradient[3 * self._nf] / self.volume),
            F=F,
            x=self.shell_energy.positions(y, F),
            iterations=newton.iterations,
            residual=newton.residual,
            converged=newton.converged,
            constraint=constraint,
            penalty=float(penalty) if constraint == "penalty" else 0.0,
            constraint_error=abs(stretched**2 - target) / target,
            message=newton.message,
            timings=newton.timings,
            dofs=newton.q,
        )

    def stiffness_profile(self, directions, strain=0.01, linear=False, constraint="exact"):
        """Stretch-test energy over many directions (paper §3.5).

        Parameters
        ----------
        directions : (n, 3) or (3,) array_like
            Nonzero, finite (normalized here); e.g. :func:`sphere_directions` or :func:`spherical_direction`.
        strain : float
            ``eps > -1``, for both paths; the paper uses 0.01.
        linear : bool
            Use the linear limit ``U = V E(d) eps^2 / 2`` instead of nonlinear equilibria.
        constraint : {"exact", "penalty"}

        Returns
        -------
        StiffnessProfile
        """
        d = unit_vectors(directions).reshape(-1, 3)
        strain = _strain(strain)
        if linear:
            energy = 0.5 * self.volume * self.youngs_modulus(d) * strain**2
            n = d.shape[0]
            return StiffnessProfile(d, float(strain), energy, np.ones(n, bool), np.zeros(n, np.int64))
        results = [self.stretch(di, strain, constraint=constraint) for di in d]
        converged = np.array([r.converged for r in results])
        energy = np.array([r.energy if r.converged else np.nan for r in results])
        return StiffnessProfile(d, float(strain), energy, converged, np.array([r.iterations for r in results]))

    def stress_strain(self, direction, strains=None, constraint="exact", max_refinements=4):
        """Stress–strain curve along one direction by continuation (paper §3.5).

        Each strain starts from the secant extrapolation of the two previous equilibria;
        a step whose Newton iteration fails is split in two (up to ``max_refinements``
        times) before the point is reported as not converged.

        Parameters
        ----------
        direction : (3,) array_like
        strains : (n,) array_like, optional
            Non-empty, strictly monotonic, each ``> -1``; default ``linspace(0, 0.2, 21)``.
        constraint : {"exact", "penalty"}
        max_refinements : int

        Returns
        -------
        StressStrainCurve
        """
        d = unit_vector(direction)
        if strains is None:
            strains = np.linspace(0.0, 0.2, 21)
        else:
            requirement = "a non-empty 1-D sequence of strictly monotonic finite numbers > -1"
            given, strains = strains, real_array(strains, "strains", requirement)
            if strains.ndim != 1 or strains.size == 0:
                raise ValueError(f"strains must be {requirement}, got {given!r}")
            for i, eps in enumerate(strains.tolist()):
                _strain(eps, f"strains[{i}]")
        steps = np.diff(strains)
        if strains.size > 1 and not (np.all(steps > 0) or np.all(steps < 0)):
            raise ValueError(f"strains must be strictly monotonic, got {strains.tolist()!r}")
        history = []  # (strain, dofs) of converged equilibria, most recent last

        def predict(eps):
            if not history:
                return None
            if len(history) == 1:
                return history[-1][1]
            (e0, q0), (e1, q1) = history[-2], history[-1]
            return q1 + (q1 - q0) * (eps - e1) / (e1 - e0)

        def solve(eps, depth):
            result = self.stretch(d, eps, constraint=constraint, initial=predict(eps))
            if result.converged or depth >= max_refinements or not history:
                return result
            middle = solve(0.5 * (history[-1][0] + eps), depth + 1)
            if not middle.converged:
                return result
            history.append((middle.strain, middle.dofs))
            return solve(eps, depth + 1)

        results = []
        for eps in strains:
            result = solve(float(eps), 0)
            if result.converged:
                history.append((result.strain, result.dofs))
            results.append(result)
        converged = np.array([r.converged for r in results])
        energy = np.array([r.energy if r.converged else np.nan for r in results])
        return StressStrainCurve(
            direction=d,
            strain=strains,
            energy=energy,
            sqrt_energy=np.sqrt(np.maximum(energy, 0.0)),
            stress=np.array([r.stress if r.converged else np.nan for r in results]),
            F=np.array([r.F for r in results]),
            converged=converged,
            results=tuple(results),
        )
