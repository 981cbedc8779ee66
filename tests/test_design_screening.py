"""Multi-start screening (``optimizer.screen_iterations``, ``optimizer.keep``): the best starts after the
screening are continued exactly as unscreened runs, the progress fraction spans both phases, and a run
stopped in either phase resumes to the uninterrupted result."""

import json

import numpy as np
import pytest

from starvoronoi.design import run_optimization, validate_config
from starvoronoi.progress import Callbacks

SCREENED = {
    "name": "screened",
    "cell": {"sites": 2, "metric": "octahedron", "seed": 3},
    "objective": {"type": "auxetic_l1"},
    "optimizer": {"max_iterations": 3, "starts": 3, "screen_iterations": 1, "keep": 1},
    "output": {"plots": False},
}
"""Three starts (seeds 3, 4, 5) screened after one iteration; the best one goes on to three."""


def with_optimizer(base, **values):
    config = json.loads(json.dumps(base))
    config["optimizer"].update(values)
    return config


@pytest.fixture(scope="module")
def screened(tmp_path_factory):
    out = tmp_path_factory.mktemp("screened")
    calls = []

    def record(x, m, iteration, objective):  # the fraction and the message of each report
        calls.extend([("fraction", x, iteration), ("progress", iteration, m)])

    result = run_optimization(SCREENED, out, progress=Callbacks(record))
    return out, result, calls


def test_the_best_screened_start_is_continued_like_an_unscreened_run(screened, tmp_path):
    out, result, _ = screened
    singles = [json.loads((out / f"start_{k}" / "result.json").read_text()) for k in range(3)]
    after_one = [min(h["objective"] for h in single["history"][:2]) for single in singles]
    best = int(np.argmin(after_one))
    assert [s["kept"] for s in result["starts"]] == [k == best for k in range(3)]
    assert [s["screen_objective"] for s in result["starts"]] == after_one
    assert [single["iterations"] for single in singles] == [3 if k == best else 1 for k in range(3)]
    assert result["best_start"] == best and result["parameters"] == singles[best]["parameters"]
    # the same seed run straight to three iterations without screening
    straight = run_optimization(with_optimizer(SCREENED, starts=1, screen_iterations=0,
                                               max_iterations=3) | {"cell": {**SCREENED["cell"], "seed": 3 + best}},
                                tmp_path / "straight")
    assert [h["objective"] for h in singles[best]["history"]] == [h["objective"] for h in straight["history"]]
    assert singles[best]["z"] == straight["z"]


def test_progress_fraction_covers_both_phases(screened):
    _, result, calls = screened
    fractions = [(x, i) for kind, x, i in calls if kind == "fraction"]
    iterations = [i for kind, i, _ in calls if kind == "progress"]
    assert [i for _, i in fractions] == iterations == [0, 1] * 3 + [2, 3]
    # units: 3 starts x 1 screening iteration, then the kept one's 2 further iterations: 5 in all
    assert [x for x, _ in fractions] == pytest.approx([0, 1 / 5, 1 / 5, 2 / 5, 2 / 5, 3 / 5, 4 / 5, 1.0])
    best = result["best_start"]
    assert all(m.startswith(f"start {best + 1}/3 ") for kind, _, m in calls[-4:] if kind == "progress")


@pytest.mark.parametrize("stop_after", [3, 6])  # in the screening (second start), in the continuation
def test_a_stopped_screened_run_resumes_to_the_same_result(screened, tmp_path, stop_after):
    _, straight, _ = screened
    seen = []
    stopped = run_optimization(SCREENED, tmp_path, progress=Callbacks(
        lambda x, m, iteration, objective: seen.append(iteration), lambda: len(seen) > stop_after))
    assert stopped["status"] == "stopped"
    resumed = run_optimization(SCREENED, tmp_path, resume=True)
    assert resumed["status"] == "finished" and resumed["best_start"] == straight["best_start"]
    for a, b in zip(resumed["starts"], straight["starts"], strict=True):
        assert {k: v for k, v in a.items() if k != "seconds"} == {k: v for k, v in b.items() if k != "seconds"}
    assert resumed["z"] == straight["z"]
    assert [h["objective"] for h in resumed["history"]] == [h["objective"] for h in straight["history"]]


def test_screening_configuration_errors():
    for values, problem in (({"starts": 1}, "starts > 1"), ({"keep": 3}, "keep < starts"),
                            ({"keep": 0}, "1 <= keep"), ({"screen_iterations": 3}, "screen_iterations < max"),
                            ({"screen_iterations": -1}, "screen_iterations")):
        with pytest.raises(ValueError, match=problem):
            validate_config(with_optimizer(SCREENED, **values))
    validate_config(with_optimizer(SCREENED, screen_iterations=0, keep=5))  # no screening: keep is unused
