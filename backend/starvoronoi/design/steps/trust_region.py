"""Gauss-Newton and MMA steps alternating inside trust boxes (paper §3.5): the default step rule.

One iteration is one step of the current kind, tried inside that kind's trust box ``|z' - z| <= move``.
Iterations alternate GN and MMA as in the paper (``alternate = False``: every iteration tries GN first, MMA only
as its fallback); a GN step that fails falls back to MMA in the same iteration. A step is accepted only if it
lowers the objective. Each kind keeps its own trust box (a rough landscape can defeat one kind at a scale where
the other still works): an accepted step grows it by 1.5 (up to ``max_move``), a rejected one halves it.

Stopping rules: ``converged`` (relative decrease below ``relative_tolerance`` over the last ``patience``
iterations since the start or the last hop); ``no_progress`` (every trust box in use shrank below ``min_move``).
"""

import numpy as np

from starvoronoi.design.steps.gauss_newton import gauss_newton_step
from starvoronoi.design.steps.mma import mma_step

STEPS = {"gn": gauss_newton_step, "mma": mma_step}


def trust_box(z, move):
    """``(lo, hi)``: the box ``|z' - z| <= move`` within the unit box."""
    return np.maximum(0.0, z - move), np.minimum(1.0, z + move)


class TrustRegion:
    """The Gauss-Newton / MMA step rule (module notes; the driver's ``StepRule``)."""

    def __init__(self, settings):
        self.settings = settings
        self.kinds = ("gn", "mma") if settings.gauss_newton else ("mma",)

    def initial_moves(self):
        return {kind: self.settings.initial_move for kind in self.kinds}

    def start(self, state, evaluation):
        """Nothing beyond the driver's state: the moves and the damping."""

    def restart(self, state, evaluation):
        """Nothing beyond the driver's reset of the moves and the damping."""

    def iterate(self, evaluate, state):
        settings = self.settings
        outcome = None
        tried = ("gn", "mma") if state.next_step == "gn" else ("mma",)  # a failed Gauss-Newton step falls back to MMA
        for step in tried:
            outcome = STEPS[step](evaluate, state, settings, trust_box(state.z, state.moves[step]))
            grow = 1.5 if outcome is not None else 0.5
            state.moves[step] = min(settings.max_move, grow * state.moves[step])
            if outcome is not None:
                state.z, state.objective = outcome
                break
        kind = "+".join(tried[:tried.index(step) + 1])  # the kinds actually tried
        if settings.gauss_newton and settings.alternate:
            state.next_step = "mma" if state.next_step == "gn" else "gn"
        return kind, outcome is not None

    def stop_reason(self, state):
        settings = self.settings
        if max(state.moves.values()) < settings.min_move:
            return "no_progress"
        since = max([i for i, h in enumerate(state.history) if h["step"] == "hop"], default=0)
        past = [h["objective"] for h in state.history[since:]]
        if len(past) > settings.patience:
            old = past[-1 - settings.patience]
            if old - state.objective <= settings.relative_tolerance * abs(old):
                return "converged"
        return None
