"""Bound-constrained least-squares optimization (paper §3.5): the driver, its settings, state and evaluator.

The variables ``z`` live in the unit box ``[0, 1]^n`` (:class:`~starvoronoi.design.parameters.DesignSpace`).
The steps are a *step rule* (:mod:`starvoronoi.design.steps`), picked by ``settings.algorithm``:
:class:`~starvoronoi.design.steps.trust_region.TrustRegion` (nlopt's MMA or CCSAQ steps alternating with
Levenberg-Marquardt, i.e. damped Gauss-Newton, steps, each inside its trust box) or
:class:`~starvoronoi.design.steps.adam.Adam`. One *iteration* is one call of the rule, or a hop
(:mod:`starvoronoi.design.steps.hops`: basin hopping from the best design when the rule stalls, ``hops`` times
at most). An objective with inequality constraints (``Evaluation.constrained``) gives them to the MMA/CCSAQ
steps (:mod:`starvoronoi.design.steps.mma`); its ``objective`` includes their squared hinges, which is what every
step compares. Evaluations that fail (no valid shell, a mechanism, a stretch test that does not converge, see
:class:`EvaluationError`) count as rejected points. The best design (``state.best_z``) is kept throughout.

Stopping rules (``state.stop_reason``): ``max_iterations``; ``objective_tolerance`` (objective at most that);
the rule's own (``converged``: relative stagnation over ``patience`` iterations, or Adam's rate below
``min_move``; ``no_progress``: every trust box in use shrank below ``min_move``), which a hop overrides while
hops remain; ``stopped`` (``should_stop()`` returned True).
"""

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from starvoronoi.design.measure import EvaluationError
from starvoronoi.design.steps.adam import Adam, AdamMoments
from starvoronoi.design.steps.hops import hop
from starvoronoi.design.steps.mma import NLOPT_ALGORITHMS
from starvoronoi.design.steps.trust_region import TrustRegion

ALGORITHMS = (*NLOPT_ALGORITHMS, "adam")


@dataclass(frozen=True)
class OptimizerSettings:
    """Settings of :func:`optimize` (module notes). Moves are in unit-box coordinates."""

    algorithm: str = "mma"
    max_iterations: int = 30
    gauss_newton: bool = True
    alternate: bool = True
    mma_evaluations: int = 3
    initial_move: float = 0.05
    min_move: float = 1e-3
    max_move: float = 0.3
    damping: float = 1e-3
    lm_tries: int = 2
    objective_tolerance: float = 0.0
    relative_tolerance: float = 1e-4
    patience: int = 6
    hops: int = 0
    hop_size: float = 0.1
    hop_seed: int = 0
    learning_rate: float = 0.01
    plateau: int = 1000

    def __post_init__(self):
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"optimizer.algorithm must be one of {sorted(ALGORITHMS)}, got {self.algorithm!r}")
        for name in ("mma_evaluations", "lm_tries", "patience", "plateau"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"optimizer.{name} must be a positive integer, got {value!r}")
        for name, meaning in (("max_iterations", " (0: evaluate the initial design only)"), ("hops", ""),
                              ("hop_seed", "")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"optimizer.{name} must be a non-negative integer{meaning}, got {value!r}")
        if isinstance(self.hop_size, bool) or not 0 < self.hop_size <= 1:
            raise ValueError(f"optimizer.hop_size must be in (0, 1] (unit box), got {self.hop_size!r}")
        if not 0 < self.min_move <= self.initial_move <= self.max_move <= 1:
            raise ValueError("optimizer moves must satisfy 0 < min_move <= initial_move <= max_move <= 1, got "
                             f"{self.min_move}, {self.initial_move}, {self.max_move}")
        if isinstance(self.learning_rate, bool) or not 0 < self.learning_rate <= 1 or (
                self.algorithm == "adam" and self.learning_rate <= self.min_move):
            raise ValueError(f"optimizer.learning_rate must be in (0, 1] (unit box), and above min_move = "
                             f"{self.min_move} for Adam, got {self.learning_rate!r}")
        for name in ("damping", "objective_tolerance", "relative_tolerance"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"optimizer.{name} must be a non-negative number, got {value!r}")


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One evaluated point: objective, gradient and (for Gauss-Newton) residuals and their Jacobian.

    Attributes
    ----------
    objective : float
    gradient : (n,) float array
        ``dL/dz``.
    residuals : (m,) float array or None
        ``r`` with ``objective = r . r``.
    jacobian : (m, n) float array or None
        ``dr/dz``.
    data : object
        Whatever the evaluator wants to keep (e.g. the measurements).
    constrained : ConstrainedParts or None
        The objective without its constraints' penalties and the constraints, for steps that take
        constraints (nlopt's MMA/CCSAQ); ``objective`` is then that part plus the penalties.
    """

    objective: float
    gradient: np.ndarray
    residuals: np.ndarray = None
    jacobian: np.ndarray = None
    data: object = None
    constrained: object = None


@dataclass(frozen=True, eq=False)
class ConstrainedParts:
    """An objective's part without constraint penalties and its inequality constraints ``c <= 0``.

    Attributes
    ----------
    objective : float
    gradient : (n,) float array
        Its ``d/dz``.
    values : (k,) float array
        Constraint values ``c``.
    jacobian : (k, n) float array
        ``dc/dz``.
    """

    objective: float
    gradient: np.ndarray
    values: np.ndarray
    jacobian: np.ndarray


@dataclass
class OptimizerState:
    """Everything the next iteration depends on (the checkpoint).

    Attributes
    ----------
    z : (n,) float array
        Current point.
    objective : float
        Its objective.
    best_z : (n,) float array
        The best point found (the current one until a hop moves away from it).
    best_objective : float
        Its objective.
    hops : int
        Hops made (module notes).
    adam : AdamMoments or None
        Adam's moments (``algorithm = "adam"``).
    iteration : int
        Completed iterations.
    moves : dict
        Trust-box half-width of each step kind, ``{"gn": ..., "mma": ...}``.
    damping : float
        Levenberg-Marquardt damping.
    next_step : str
        ``"gn"`` or ``"mma"``.
    evaluations : int
        Objective evaluations so far.
    history : list of dict
        One record per iteration (plus the start): ``iteration, objective, step, accepted, moves,
        evaluations, seconds`` (``objective`` is the current point's).
    stop_reason : str or None
    """

    z: np.ndarray
    objective: float
    iteration: int = 0
    moves: dict = field(default_factory=dict)
    damping: float = 1e-3
    next_step: str = "gn"
    evaluations: int = 0
    history: list = field(default_factory=list)
    stop_reason: str = None
    best_z: np.ndarray = None
    best_objective: float = None
    hops: int = 0
    adam: AdamMoments = None

    def __post_init__(self):
        self.z = np.array(self.z, dtype=float)
        if isinstance(self.adam, dict):
            self.adam = AdamMoments(**self.adam)
        self.best_z = self.z.copy() if self.best_z is None else np.array(self.best_z, dtype=float)
        if self.best_objective is None:
            self.best_objective = self.objective

    def keep_if_best(self):
        """Record the current point as the best if it is."""
        if self.objective < self.best_objective:
            self.best_z, self.best_objective = self.z.copy(), self.objective

    def to_dict(self):
        out = asdict(self)
        out["z"] = self.z.tolist()
        out["best_z"] = self.best_z.tolist()
        if self.adam is not None:
            out["adam"] = {**out["adam"], "m": self.adam.m.tolist(), "v": self.adam.v.tolist()}
        return out

    @classmethod
    def from_dict(cls, data):
        return cls(**data)  # checkpoints written before hops existed lack the best_* keys: the current point


class Stop(Exception):
    """Raised inside an iteration when ``should_stop()`` asks to stop (the iteration is discarded)."""


_NOT_IN_MEMORY = object()
"""Cache value of a point evaluated before a checkpoint whose evaluation was not saved (:meth:`Evaluator.restore`)."""


class Evaluator:
    """Caches evaluations of ``evaluate(z) -> Evaluation`` by the exact point and counts them.

    ``EvaluationError`` results are cached too (as None), so a failed point is not tried twice; the latest
    such error is ``last_error`` (what a failed start reports). The cached points (not their evaluations) go
    into a checkpoint (:meth:`cached_points`) and come back with :meth:`restore`, so that a resumed run counts
    the same evaluations as an uninterrupted one: a point the uninterrupted run finds in its cache is evaluated
    again after a resume, but not counted.
    """

    def __init__(self, evaluate, should_stop=None, cache_size=8):
        self._evaluate = evaluate
        self.should_stop = should_stop
        self._cache = {}
        self._cache_size = cache_size
        self.count = 0
        self.last_error = None

    def poll(self):
        """Raise :class:`Stop` if ``should_stop()`` says so."""
        if self.should_stop is not None and self.should_stop():
            raise Stop()

    def _value(self, z):
        try:
            return self._evaluate(np.array(z, dtype=float))
        except EvaluationError as error:
            self.last_error = error
            return None

    def __call__(self, z):
        key = np.asarray(z, dtype=float).tobytes()
        if key not in self._cache:
            self.poll()
            self.count += 1
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = self._value(z)
        elif self._cache[key] is _NOT_IN_MEMORY:  # counted before the checkpoint: evaluated again, in its place
            self.poll()
            self._cache[key] = self._value(z)
        return self._cache[key]

    def cached_points(self):
        """``[[z, evaluated], ...]``, oldest first: the cache's points and whether each could be evaluated."""
        return [[np.frombuffer(key).tolist(), value is not None] for key, value in self._cache.items()]

    def restore(self, points):
        """Take back the cache's points of :meth:`cached_points` (failed ones stay failed without a new try)."""
        self._cache = {np.asarray(z, dtype=float).tobytes(): _NOT_IN_MEMORY if evaluated else None
                       for z, evaluated in points[-self._cache_size:]}


def step_rule(settings, state=None):
    """The step rule (:mod:`starvoronoi.design.steps`) of ``settings.algorithm``, or of the checkpointed ``state``
    (which has Adam's moments or not): a resumed run goes on with the rule it was started with."""
    adam = settings.algorithm == "adam" if state is None else state.adam is not None
    return Adam(settings) if adam else TrustRegion(settings)


def start(evaluate, z0, settings, rule):
    """The initial state at ``z0`` (``EvaluationError`` if the start cannot be evaluated)."""
    t0 = time.perf_counter()
    evaluation = evaluate(z0)
    if evaluation is None:
        reason = getattr(evaluate, "last_error", None)
        raise EvaluationError("the initial design cannot be evaluated" + (f": {reason}" if reason else ""))
    state = OptimizerState(z=np.array(z0, dtype=float), objective=evaluation.objective,
                           moves=rule.initial_moves(), damping=settings.damping,
                           next_step=rule.kinds[0], evaluations=1)
    rule.start(state, evaluation)
    state.history.append({"iteration": 0, "objective": evaluation.objective, "step": "start", "accepted": True,
                          "moves": dict(state.moves), "evaluations": 1, "seconds": time.perf_counter() - t0})
    return state


def _record(evaluator, state, settings, rule, kind, accepted, t0, before):
    state.iteration += 1
    state.evaluations += evaluator.count - before
    state.keep_if_best()
    state.history.append({"iteration": state.iteration, "objective": state.objective, "step": kind,
                          "accepted": accepted, "moves": dict(state.moves), "evaluations": evaluator.count - before,
                          "seconds": time.perf_counter() - t0})
    decide(state, settings, rule)


def iterate(evaluator, state, settings, rule):
    """One iteration in place (module notes): a hop when one is due, else one of the rule's; returns the state."""
    t0 = time.perf_counter()
    before = evaluator.count
    if state.next_step == "hop":
        kind, accepted = "hop", hop(evaluator, state, settings, rule)
    else:
        kind, accepted = rule.iterate(evaluator, state)
    _record(evaluator, state, settings, rule, kind, accepted, t0, before)
    return state


STALLS = ("converged", "no_progress")
"""Stop reasons that a hop overrides while hops remain."""


def decide(state, settings, rule):
    """Set ``state.stop_reason`` after an iteration, or schedule a hop instead of stopping at a stall."""
    state.stop_reason = stop_reason(state, settings, rule)
    if state.stop_reason in STALLS and state.hops < settings.hops:
        state.stop_reason, state.next_step = None, "hop"


def stop_reason(state, settings, rule):
    """Why to stop after the last iteration, or None (module notes)."""
    if state.best_objective <= settings.objective_tolerance:
        return "objective_tolerance"
    if state.iteration >= settings.max_iterations:
        return "max_iterations"
    if state.next_step == "hop" and state.hops < settings.hops:
        return None  # a hop is due (scheduled before a resume that may have raised max_iterations)
    return rule.stop_reason(state)


def optimize(evaluator, z0=None, settings=OptimizerSettings(), state=None, on_iteration=None):
    """Minimize from ``z0`` (or continue ``state``) until a stopping rule holds.

    Parameters
    ----------
    evaluator : Evaluator
        Wraps ``evaluate(z) -> Evaluation`` (which may raise ``EvaluationError``) and ``should_stop``, polled
        before every iteration and every evaluation: when it returns True the current iteration is discarded
        and the run ends with ``stop_reason = "stopped"``.
    z0 : (n,) array_like, optional
        Start in ``[0, 1]^n`` (when ``state`` is None).
    settings : OptimizerSettings
    state : OptimizerState, optional
        A checkpointed state to continue from.
    on_iteration : callable, optional
        ``on_iteration(state)`` after the start and every completed iteration (checkpoint, progress).

    Returns
    -------
    OptimizerState
        Its ``best_z`` and ``best_objective`` are the result.
    """
    rule = step_rule(settings, state)
    if state is None:
        state = start(evaluator, z0, settings, rule)
        if on_iteration is not None:
            on_iteration(state)
    decide(state, settings, rule)
    while state.stop_reason is None:
        snapshot = OptimizerState.from_dict(state.to_dict())
        try:
            evaluator.poll()
            iterate(evaluator, state, settings, rule)
        except Stop:
            state = snapshot
            state.stop_reason = "stopped"
            break
        if on_iteration is not None:
            on_iteration(state)
    return state
