"""Basin hops of the design optimizer, and the seeded random jumps they (and Adam) make.

The rebuilt shell makes the objective piecewise smooth: it jumps where the mesh changes combinatorics, and
both kinds of trust-region step stall at such a wall although the gradient of the current piece still points
downhill. With ``hops > 0`` a stall (``converged`` or ``no_progress``) is not the end: the next iteration (step
``"hop"``) jumps from the best design found so far to a point drawn uniformly within ``hop_size`` of it in every
variable (clipped to the box; up to ``lm_tries`` draws until one can be evaluated), resets the trust boxes and
the damping, and descent continues from there, ``hops`` times at most. The draws come from
``numpy.random.default_rng((hop_seed, hop))``, so a run and its resumed continuation hop identically. The best
design (``state.best_z``) is kept throughout; without hops it is the current one. For Adam, hops restart it at
``learning_rate`` from near the best.
"""

import numpy as np


def jump(evaluate, state, center, size, rng, tries):
    """Move to the first of ``tries`` seeded random points within ``size`` of ``center`` that can be evaluated;
    its evaluation, or None (the state is left as it was)."""
    for _ in range(tries):
        trial = np.clip(center + rng.uniform(-size, size, len(center)), 0.0, 1.0)
        evaluation = evaluate(trial)
        if evaluation is not None:
            state.z, state.objective = trial, evaluation.objective
            return evaluation
    return None


def hop(evaluate, state, settings, rule):
    """Jump from the best point to a seeded random one near it and restart ``rule`` there (module notes); True
    if one was evaluated."""
    rng = np.random.default_rng((settings.hop_seed, state.hops))
    state.hops += 1
    state.moves = rule.initial_moves()
    state.damping = settings.damping
    state.next_step = rule.kinds[0]
    evaluation = jump(evaluate, state, state.best_z, settings.hop_size, rng, settings.lm_tries)
    if evaluation is not None:
        rule.restart(state, evaluation)
    return evaluation is not None
