"""The step rules of :func:`starvoronoi.design.optimize.optimize`, one module per algorithm.

- :mod:`.gauss_newton`: one bounded Levenberg-Marquardt (damped Gauss-Newton) step;
- :mod:`.mma`: one bounded nlopt MMA / CCSAQ run;
- :mod:`.trust_region`: :class:`~.trust_region.TrustRegion`, the two alternating inside per-kind trust boxes;
- :mod:`.adam`: :class:`~.adam.Adam`, moments, schedule, jumps and plateau restarts;
- :mod:`.hops`: basin hops from the best design, shared by both rules.

A rule is what the driver (:mod:`starvoronoi.design.optimize`) calls; it holds the settings, and everything it
changes lives in the :class:`~starvoronoi.design.optimize.OptimizerState` (so a checkpoint is exact).
"""

from typing import Protocol


class StepRule(Protocol):
    """What the driver needs of an algorithm."""

    kinds: tuple
    """The step kinds whose trust boxes ``state.moves`` holds; the first is the first step."""

    def initial_moves(self):
        """``state.moves`` at the start and after a hop."""

    def start(self, state, evaluation):
        """Set up the rule's own part of the state at the first point (its ``evaluation``)."""

    def restart(self, state, evaluation):
        """The same after a hop to a new point (the driver has reset the moves, damping and next step)."""

    def iterate(self, evaluate, state):
        """One iteration in place; ``(kind, accepted)`` for the history record."""

    def stop_reason(self, state):
        """The rule's own reason to stop after an iteration (``"converged"``, ``"no_progress"``), or None."""
