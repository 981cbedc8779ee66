"""One bounded Levenberg-Marquardt (damped Gauss-Newton) step of the design optimizer.

Minimize ``|J d + r|^2 + lambda |D d|^2`` within the trust box (SciPy's bounded linear least squares;
``D^2 = diag(J^T J)``, Marquardt's scaling). A step that does not lower the objective is retried with ten times
the damping (``lm_tries`` times); success divides the damping by ten.
"""

import numpy as np
from scipy.optimize import lsq_linear


def gauss_newton_step(evaluate, state, settings, box):
    """Levenberg-Marquardt trials from the current point within ``box = (lo, hi)``; ``(z, objective)`` of an
    accepted one, or None (also when the evaluations carry no residuals)."""
    current = evaluate(state.z)
    if current.residuals is None:
        return None
    J, r = current.jacobian, current.residuals
    lo, hi = box
    scale = np.sqrt(np.maximum(np.sum(J * J, axis=0), 1e-12 * max(np.sum(J * J), 1e-300)))
    for _ in range(settings.lm_tries):
        damped = np.vstack([J, np.sqrt(state.damping) * np.diag(scale)])
        rhs = np.concatenate([-r, np.zeros(len(scale))])
        step = lsq_linear(damped, rhs, bounds=(lo - state.z, hi - state.z), method="bvls").x
        trial = np.clip(state.z + step, lo, hi)
        evaluation = evaluate(trial)
        if evaluation is not None and evaluation.objective < state.objective:
            state.damping = max(state.damping / 10.0, 1e-12)
            return trial, evaluation.objective
        state.damping = min(state.damping * 10.0, 1e12)
    return None
