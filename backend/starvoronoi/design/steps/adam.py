"""Adam (Kingma & Ba 2015) as the design optimizer's step rule (``algorithm = "adam"``).

Each iteration moves from the current point by ``move * m_hat / sqrt(v_hat)`` (running means of the gradient and
of its square), whether or not the objective falls, so a descent runs on across the walls instead of stalling at
them; the best design is kept. The move starts at ``learning_rate`` (unit box, per variable). A failed
evaluation halves it and tries again from the same point; an accepted one grows it by 1.2 up to the rate. When
failures in a row have halved it below 1/64 of the rate (seven from the full rate: a gradient that leads straight
into designs with no stable equilibrium, which auxetic targets approach), the iteration jumps instead to a seeded
random point within the rate of the current one and forgets the direction (``m``, which builds up again over
about ten iterations). After ``plateau`` iterations without a new best the run returns to the best design with
half the rate (step ``"restart"``); ``converged`` means the rate fell below ``min_move``. Hops, if asked for,
then restart Adam at ``learning_rate`` from near the best. Gauss-Newton, the trust boxes and the relative
stagnation rule do not apply.
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi.design.steps.hops import jump

ADAM_BETAS = (0.9, 0.999)
"""Decay rates of Adam's first and second moments (Kingma & Ba's defaults)."""

ADAM_GROWTH = 1.2
"""Growth of Adam's move after an accepted trial, back up to the rate after failures halved it."""

ADAM_JUMP_AFTER = 1.0 / 64.0
"""Move (fraction of the rate) below which failed Adam trials give way to a random jump (the seventh failure
in a row from the full rate)."""


@dataclass
class AdamMoments:
    """Adam's running moments of the unit-box gradient and its schedule (module notes).

    Attributes
    ----------
    m, v : (n,) float arrays
        Running means of the gradient and of its square.
    rate : float
        Current learning rate (unit box): the largest move.
    count : int
        Gradients averaged in (the bias corrections).
    since_best : int
        Iterations since the last new best design.
    jumps : int
        Random jumps made after repeated failures.
    """

    m: np.ndarray
    v: np.ndarray
    rate: float
    count: int = 0
    since_best: int = 0
    jumps: int = 0

    def __post_init__(self):
        self.m = np.array(self.m, dtype=float)
        self.v = np.array(self.v, dtype=float)

    def add(self, gradient):
        """Average one gradient in."""
        beta_m, beta_v = ADAM_BETAS
        self.m = beta_m * self.m + (1.0 - beta_m) * gradient
        self.v = beta_v * self.v + (1.0 - beta_v) * gradient * gradient
        self.count += 1

    def forget_direction(self):
        """Zero the first moment, keeping the count: after a jump the steps grow back over about ten
        iterations as the new direction builds up (the second moment keeps each variable's scale)."""
        self.m[:] = 0.0

    def direction(self):
        """``m_hat / sqrt(v_hat)``: about unit size in each variable the gradient has moved."""
        beta_m, beta_v = ADAM_BETAS
        m_hat = self.m / (1.0 - beta_m**self.count)
        root_v = np.sqrt(self.v / (1.0 - beta_v**self.count))
        return m_hat / (root_v + 1e-12 * np.max(root_v) + 1e-300)


def _restart(adam, evaluation, rate=None):
    """Adam from a new point: no direction yet; with a ``rate``, a new schedule (that rate, no plateau yet)."""
    adam.forget_direction()
    adam.add(evaluation.gradient)
    if rate is not None:
        adam.rate, adam.since_best = rate, 0


class Adam:
    """The Adam step rule (module notes; the driver's ``StepRule``): its moments are ``state.adam``."""

    kinds = ("adam",)

    def __init__(self, settings):
        self.settings = settings

    def initial_moves(self):
        return {"adam": self.settings.learning_rate}

    def start(self, state, evaluation):
        state.adam = AdamMoments(np.zeros(len(state.z)), np.zeros(len(state.z)), rate=self.settings.learning_rate)
        state.adam.add(evaluation.gradient)

    def restart(self, state, evaluation):
        _restart(state.adam, evaluation, self.settings.learning_rate)

    def iterate(self, evaluate, state):
        kind, moved = self._step(evaluate, state)
        if self._after_step(evaluate, state):
            kind = "restart"
        return kind, moved

    def stop_reason(self, state):
        return "converged" if state.adam.rate < self.settings.min_move else None

    def _step(self, evaluate, state):
        """One Adam trial from the current point (module notes); the step's kind and whether it moved."""
        settings, adam = self.settings, state.adam
        trial = np.clip(state.z - state.moves["adam"] * adam.direction(), 0.0, 1.0)
        evaluation = evaluate(trial)
        if evaluation is not None:
            state.z, state.objective = trial, evaluation.objective
            adam.add(evaluation.gradient)
            state.moves["adam"] = min(adam.rate, ADAM_GROWTH * state.moves["adam"])
            return "adam", True
        state.moves["adam"] *= 0.5
        if state.moves["adam"] >= ADAM_JUMP_AFTER * adam.rate:
            return "adam", False
        # the seed's third entry keeps these draws apart from the hops' (hop_seed, hop)
        rng = np.random.default_rng((settings.hop_seed, adam.jumps, 1))
        adam.jumps += 1
        evaluation = jump(evaluate, state, state.z, adam.rate, rng, settings.lm_tries)
        state.moves["adam"] = adam.rate
        if evaluation is None:
            return "jump", False
        _restart(adam, evaluation)  # a jump is part of the plateau it may not end
        return "jump", True

    def _after_step(self, evaluate, state):
        """Count iterations without a new best; after ``plateau`` of them, return to the best with half the rate."""
        adam = state.adam
        adam.since_best = 0 if state.objective < state.best_objective else adam.since_best + 1
        if adam.since_best < self.settings.plateau:
            return False
        evaluation = evaluate(state.best_z)
        if evaluation is None:  # cannot happen to a point that was evaluated before, unless rounding differs
            adam.rate, adam.since_best = 0.5 * adam.rate, 0
        else:
            state.z, state.objective = state.best_z.copy(), state.best_objective
            _restart(adam, evaluation, 0.5 * adam.rate)
        state.moves["adam"] = adam.rate
        return True
