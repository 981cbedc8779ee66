"""One bounded nlopt MMA (or CCSAQ) run of the design optimizer.

A fresh nlopt ``LD_MMA`` run (Svanberg's globally convergent MMA with conservative inner iterations) or
``LD_CCSAQ``, limited to ``mma_evaluations`` evaluations, on the trust box. nlopt starts the conservativeness
parameter ``rho`` at 1 in objective units (its ``rho_init`` parameter is ignored in 2.7), so the objective is
divided by Svanberg's initial ``rho``, ``0.1 / n sum_j |dL/dz_j| (hi_j - lo_j)``. nlopt keeps no state worth
resuming between runs, so restarting it each iteration makes a checkpoint exact.

Constraints: for an objective with inequality constraints (``Evaluation.constrained``, ``constraints =
"nlopt"``) the run minimizes the objective's unconstrained part subject to ``c(z) <= 0``
(``add_inequality_mconstraint``, tolerance :data:`CONSTRAINT_TOLERANCE`), MMA's own way of handling
constraints (Svanberg 2002, from infeasible starts too). Its points are compared by the full objective, the
part plus the constraints' squared hinges, as every step's are: a feasible point by the part alone.
"""

import nlopt
import numpy as np

NLOPT_ALGORITHMS = {"mma": nlopt.LD_MMA, "ccsaq": nlopt.LD_CCSAQ}
"""nlopt algorithms of the first-order steps that alternate with Gauss-Newton."""

CONSTRAINT_TOLERANCE = 1e-6
"""nlopt's feasibility tolerance of each constraint (their values are in units of their own tolerance)."""

FAILED_CONSTRAINT = 1e3
"""Constraint value reported to nlopt at a point that could not be evaluated (infeasible, as the objective is
infinite there)."""


def mma_step(evaluate, state, settings, box):
    """One nlopt MMA/CCSAQ run from the current point within ``box = (lo, hi)``; ``(z, objective)`` of its best
    point if that is better, or None."""
    n = len(state.z)
    lo, hi = box
    current = evaluate(state.z)
    constrained = current.constrained is not None
    # nlopt starts MMA's conservativeness parameter rho at 1 in objective units; scaling the objective by
    # Svanberg's (2002) initial rho, 0.1 / n sum_j |df/dz_j| (hi_j - lo_j), gives his choice for any scale
    reference = 0.1 * np.sum(np.abs(_minimized(current, constrained).gradient) * (hi - lo)) / n
    if not reference > 0:
        if not constrained:
            return None  # a stationary point: nothing to gain from a first-order step
        reference = 1.0  # (the constraints may still be violated)
    best = [None, state.objective]

    def f(x, grad):
        evaluation = evaluate(x)
        if evaluation is None:
            # a failed point is one where the approximation was not conservative: MMA's inner iteration
            # then raises rho and tries a shorter step (its gradient is never used)
            grad[:] = 0.0
            return np.inf
        if evaluation.objective < best[1]:
            best[0], best[1] = np.array(x), evaluation.objective
        part = _minimized(evaluation, constrained)
        if grad.size:
            grad[:] = part.gradient / reference
        return part.objective / reference

    opt = nlopt.opt(NLOPT_ALGORITHMS[settings.algorithm], n)
    opt.set_lower_bounds(lo)
    opt.set_upper_bounds(hi)
    opt.set_min_objective(f)
    if constrained:
        k = len(current.constrained.values)

        def constraints(result, x, grad):
            evaluation = evaluate(x)
            if evaluation is None:
                result[:] = FAILED_CONSTRAINT
                if grad.size:
                    grad[:] = 0.0
                return
            result[:] = evaluation.constrained.values
            if grad.size:
                grad[:] = evaluation.constrained.jacobian

        opt.add_inequality_mconstraint(constraints, np.full(k, CONSTRAINT_TOLERANCE))
    opt.set_maxeval(settings.mma_evaluations + 1)  # the first evaluation is the (cached) current point
    try:
        opt.optimize(state.z.copy())
    except nlopt.RoundoffLimited:
        pass  # keep the best point seen
    if best[0] is None:
        return None
    return best[0], best[1]


def _minimized(evaluation, constrained):
    """What nlopt minimizes: the evaluation, or its part without the constraints' penalties."""
    return evaluation.constrained if constrained else evaluation
