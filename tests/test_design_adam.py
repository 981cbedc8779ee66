"""The Adam optimizer (``algorithm = "adam"``) on closed-form problems in the unit box: a smooth minimum, a
staircase whose walls stop the monotone steps, a region that cannot be evaluated, plateaus, hops, resume."""

import json

import numpy as np
import pytest

from starvoronoi.design.measure import EvaluationError
from starvoronoi.design.optimize import Evaluation, Evaluator, OptimizerSettings, OptimizerState, optimize
from starvoronoi.design.steps.adam import ADAM_JUMP_AFTER
from test_design_optimize import coupled_quadratic as quadratic
from test_design_optimize import two_wells

CENTER = np.array([0.3, 0.7])
"""The minimum of :func:`quadratic`, and the staircase's."""


def staircase(z, width=0.05, height=0.2):
    """``u^2 + height frac(u / width)`` in the distance ``u = |z - CENTER|``: every piece slopes down towards
    CENTER, and every wall between pieces is a step up of ``height``, more than ``u^2`` falls across a piece
    anywhere in the box. The piece's gradient is exact (no residuals: Gauss-Newton does not apply)."""
    d = z - CENTER
    u = float(np.hypot(*d))
    value = u * u + height * ((u / width) % 1.0)
    slope = 2.0 * u + height / width
    return Evaluation(value, slope * d / max(u, 1e-300))


def run(evaluate, z0, **settings):
    return optimize(Evaluator(evaluate), np.array(z0, dtype=float), OptimizerSettings(algorithm="adam", **settings))


def test_a_smooth_minimum_is_reached_and_the_run_converges():
    state = run(quadratic, (0.9, 0.1), max_iterations=3000, learning_rate=0.05, plateau=20, min_move=1e-5)
    assert state.stop_reason == "converged" and state.adam.rate < 1e-5
    np.testing.assert_allclose(state.best_z, CENTER, atol=1e-4)
    assert state.best_objective == min(h["objective"] for h in state.history)
    assert state.best_objective == pytest.approx(quadratic(state.best_z).objective)
    assert {h["step"] for h in state.history[1:]} <= {"adam", "restart"}
    assert state.evaluations == sum(h["evaluations"] for h in state.history)


def test_adam_runs_across_walls_that_stop_the_monotone_steps():
    start = (0.9, 0.1)
    monotone = optimize(Evaluator(staircase), np.array(start), OptimizerSettings(max_iterations=300))
    assert monotone.stop_reason in ("converged", "no_progress")
    assert np.hypot(*(monotone.best_z - CENTER)) > 0.5  # stalled at one of the first walls
    state = run(staircase, start, max_iterations=3000, learning_rate=0.02, plateau=30)
    assert state.stop_reason == "converged"
    assert np.hypot(*(state.best_z - CENTER)) < 1e-3
    assert state.best_objective < 1e-2 * monotone.best_objective
    # Adam moved uphill across the walls: the objective is not monotone, the best is kept
    objectives = np.array([h["objective"] for h in state.history])
    assert np.any(np.diff(objectives) > 0)
    assert state.best_objective == objectives.min()


def test_failures_halve_the_move_then_jump_and_nothing_unevaluable_is_accepted():
    """The gradient leads into ``x < 0.5``, where nothing can be evaluated: trials there halve the move until it
    is below 1/64 of the rate, then the iteration jumps to a random point within the rate, and the run goes on to
    the best point on the boundary, (0.5, 0.54) (where the gradient of the quadratic is normal to it)."""
    calls = {"failed": 0}

    def fragile(z):
        if z[0] < 0.5:
            calls["failed"] += 1
            raise EvaluationError("no shell")
        return quadratic(z)

    seen = []  # (step, accepted, z, move, rate) after every iteration
    state = optimize(Evaluator(fragile), np.array([0.9, 0.1]),
                     OptimizerSettings(algorithm="adam", max_iterations=600, learning_rate=0.02, plateau=25),
                     on_iteration=lambda s: seen.append((s.history[-1]["step"], s.history[-1]["accepted"], s.z.copy(),
                                                         s.moves["adam"], s.adam.rate)))
    assert calls["failed"] > 0 and state.adam.jumps > 0
    assert all(z[0] >= 0.5 for _, _, z, _, _ in seen)
    np.testing.assert_allclose(state.best_z, [0.5, 0.54], atol=0.01)
    for (step, accepted, z, move, rate), before in zip(seen[1:], seen[:-1]):
        if step == "adam" and not accepted:
            assert np.array_equal(z, before[2]) and move == 0.5 * before[3]
        if step == "jump":
            assert before[3] < 2 * ADAM_JUMP_AFTER * rate and move == rate  # failures halved it below 1/64
            # a jump's draws may all fail too: then the point stays
            assert 0 < np.max(np.abs(z - before[2])) <= rate if accepted else np.array_equal(z, before[2])
    assert any(step == "jump" and accepted for step, accepted, _, _, _ in seen)


def test_a_plateau_returns_to_the_best_with_half_the_rate():
    seen = []  # (step, z, best_z, rate) after every iteration
    state = optimize(Evaluator(staircase), np.array([0.9, 0.1]),
                     OptimizerSettings(algorithm="adam", max_iterations=3000, learning_rate=0.02, plateau=30),
                     on_iteration=lambda s: seen.append((s.history[-1]["step"], s.z.copy(), s.best_z.copy(),
                                                         s.adam.rate)))
    restarts = [i for i, (step, _, _, _) in enumerate(seen) if step == "restart"]
    assert len(restarts) >= 5
    for i in restarts:
        step, z, best_z, rate = seen[i]
        assert np.array_equal(z, best_z) and np.array_equal(best_z, seen[i - 1][2])
        assert rate == 0.5 * seen[i - 1][3]
        # the 30 iterations up to it found no new best
        assert all(np.array_equal(seen[k][2], best_z) for k in range(i - 30, i + 1))
    assert seen[-1][3] < OptimizerSettings().min_move


def test_restarts_come_after_exactly_plateau_iterations_without_a_new_best_jumps_included():
    def fragile(z):
        if z[0] < 0.5:
            raise EvaluationError("no shell")
        return staircase(z)

    plateau = 15
    state = run(fragile, (0.9, 0.1), max_iterations=400, learning_rate=0.02, plateau=plateau)
    steps = [h["step"] for h in state.history]
    assert "jump" in steps and "restart" in steps
    best, without = state.history[0]["objective"], 0
    for h in state.history[1:]:
        without = 0 if h["objective"] < best else without + 1
        best = min(best, h["objective"])
        assert (h["step"] == "restart") == (without == plateau)
        if h["step"] == "restart":
            assert h["objective"] == best
            without = 0


def test_hops_restart_adam_near_the_best():
    plain = run(two_wells, (0.1, 0.1), max_iterations=5000, learning_rate=0.01, plateau=20)
    assert plain.stop_reason == "converged" and plain.best_z[0] < 0.5  # in the near well
    hopped = run(two_wells, (0.1, 0.1), max_iterations=5000, learning_rate=0.01, plateau=20, hops=10,
                 hop_size=1.0, objective_tolerance=1e-8)
    hops = [h for h in hopped.history if h["step"] == "hop"]
    assert 1 <= len(hops) == hopped.hops
    assert all(h["moves"] == {"adam": 0.01} for h in hops)
    assert hopped.best_objective < 1e-3 * plain.best_objective
    np.testing.assert_allclose(hopped.best_z, [0.8, 0.5], atol=1e-3)


def test_stop_and_resume_gives_the_same_continuation():
    """Stopped mid-iteration (like a kill), the state round-tripped through JSON (moments included): the same
    iterates as one uninterrupted run, across failures, jumps and restarts."""
    def fragile(z):
        if z[0] < 0.5:
            raise EvaluationError("no shell")
        return staircase(z)

    settings = OptimizerSettings(algorithm="adam", max_iterations=400, learning_rate=0.02, plateau=15)
    straight = optimize(Evaluator(fragile), np.array([0.9, 0.1]), settings)
    assert {"adam", "jump", "restart"} <= {h["step"] for h in straight.history}
    steps = [h["step"] for h in straight.history]
    for cut in (steps.index("jump") + 1, steps.index("restart") + 2):
        seen = []
        stopped = optimize(Evaluator(fragile, lambda: len(seen) > cut), np.array([0.9, 0.1]), settings,
                           on_iteration=lambda s: seen.append(s.iteration))
        assert stopped.stop_reason == "stopped"
        saved = json.loads(json.dumps(stopped.to_dict()))
        resumed = optimize(Evaluator(fragile), settings=settings, state=OptimizerState.from_dict(saved))
        assert [(h["step"], h["objective"], h["moves"]) for h in resumed.history] == \
            [(h["step"], h["objective"], h["moves"]) for h in straight.history]
        np.testing.assert_array_equal(resumed.best_z, straight.best_z)
        np.testing.assert_array_equal(resumed.adam.m, straight.adam.m)


@pytest.mark.parametrize("bad, message", [
    ({"learning_rate": 0.0}, "optimizer.learning_rate"),
    ({"learning_rate": 1.5}, "optimizer.learning_rate"),
    ({"learning_rate": True}, "optimizer.learning_rate"),
    ({"learning_rate": 1e-3, "min_move": 1e-3, "initial_move": 1e-3}, "above min_move"),
    ({"plateau": 0}, "optimizer.plateau"),
])
def test_bad_adam_settings_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        OptimizerSettings(algorithm="adam", **bad)
