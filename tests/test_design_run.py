"""Design jobs: configuration checks, a short run that lowers the objective, result files, stop and resume
(exactly the uninterrupted run), damaged checkpoints, the output folder's lock, and the ``starvoronoi optimize``
command."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from starvoronoi._folder_lock import FolderInUse, locked_folder
from starvoronoi.design import build, load_config, run_optimization, validate_config
from starvoronoi.progress import Callbacks

SMALL = {
    "name": "small",
    "cell": {"sites": 2, "metric": "octahedron", "seed": 3},
    "objective": {"type": "auxetic_l1"},
    "optimizer": {"max_iterations": 3},
    "output": {"plots": False},
}
"""Two sites with octahedra: ~240 shell vertices, a fraction of a second per evaluation."""


def with_changes(base, **tables):
    config = json.loads(json.dumps(base))
    for table, values in tables.items():
        config.setdefault(table, {}).update(values)
    return config


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A 3-iteration run (with plots) and its progress calls."""
    out = tmp_path_factory.mktemp("run")
    calls = []
    result = run_optimization(with_changes(SMALL, output={"plots": True}), out,
                              progress=Callbacks(lambda x, m, iteration, objective: calls.append(
                                  (iteration, objective, m))))
    return out, result, calls


def test_a_short_run_lowers_the_objective(finished):
    out, result, calls = finished
    assert result["status"] == "finished" and result["stop_reason"] == "max_iterations"
    objectives = [h["objective"] for h in result["history"]]
    assert objectives[-1] < objectives[0]
    assert result["objective"]["final"] == objectives[-1] < result["objective"]["initial"]
    # the reported final design really has that objective (measured afresh)
    assert result["report"]["final"]["objective"] == pytest.approx(result["objective"]["final"], rel=1e-6)
    assert result["report"]["initial"]["objective"] == pytest.approx(result["objective"]["initial"], rel=1e-6)


def test_progress_once_per_iteration(finished):
    _, result, calls = finished
    assert [c[0] for c in calls] == [0, 1, 2, 3]
    assert [c[1] for c in calls] == [h["objective"] for h in result["history"]]
    assert all(isinstance(c[2], str) and c[2] for c in calls)


def test_result_file_and_outputs(finished):
    out, result, _ = finished
    assert json.loads((out / "result.json").read_text()) == result
    for name in ("initial.obj", "final.obj", "initial_2x2x2.obj", "final_2x2x2.obj", "objective_history.png",
                 "transverse_strains.png", "checkpoint.json", "progress.log"):
        assert (out / name).stat().st_size > 0, name
    assert len((out / "progress.log").read_text().splitlines()) == 4
    final = result["properties"]["final"]
    assert 0 < final["relative_density"] < 1
    assert set(final["poisson_ratios"]) == {"xy", "xz", "yx", "yz", "zx", "zy"}
    # the objective's own measurement and the property stretch along x are the same test
    assert final["poisson_ratios"]["xy"] == pytest.approx(result["report"]["final"]["poisson_xy"], rel=1e-6)
    assert len(result["parameters"]["final"]["sites"]) == 2
    assert len(result["parameters"]["final"]["radii"][0]) == 6


def test_an_existing_run_is_not_overwritten(finished):
    out, _, _ = finished
    with pytest.raises(ValueError, match="already holds a run"):
        run_optimization(SMALL, out)


def test_resume_refuses_another_configuration(finished):
    out, _, _ = finished
    with pytest.raises(ValueError, match=r"\[cell\]"):
        run_optimization(with_changes(SMALL, cell={"seed": 4}), out, resume=True)


@pytest.mark.parametrize("algorithm", ["mma", "adam"])
def test_stop_and_resume_continue_like_one_run(tmp_path, algorithm):
    """Stop after the second iteration's checkpoint (should_stop, the in-progress iteration is discarded as by
    a kill), resume in a fresh call: the same iterates and final design as one uninterrupted run."""
    config = with_changes(SMALL, optimizer={"max_iterations": 4, "algorithm": algorithm})
    straight = run_optimization(config, tmp_path / "straight")
    seen = []
    stopped = run_optimization(config, tmp_path / "split", progress=Callbacks(
        lambda x, m, iteration, objective: seen.append(iteration), lambda: len(seen) > 2))
    assert stopped["status"] == "stopped" and stopped["iterations"] == 2
    assert "properties" not in stopped and (tmp_path / "split" / "final.obj").exists()
    resumed = run_optimization(config, tmp_path / "split", resume=True)
    assert resumed["status"] == "finished" and resumed["iterations"] == 4
    assert without_seconds(resumed["history"]) == without_seconds(straight["history"])  # evaluations too
    assert resumed["evaluations"] == straight["evaluations"]
    assert resumed["z"] == straight["z"]
    assert resumed["parameters"]["final"] == straight["parameters"]["final"]


def without_seconds(history):
    return [{key: value for key, value in record.items() if key != "seconds"} for record in history]


def test_resume_can_extend_the_iteration_limit(finished, tmp_path):
    done, result, _ = finished
    out = tmp_path / "extended"
    shutil.copytree(done, out)
    extended = run_optimization(with_changes(SMALL, optimizer={"max_iterations": 4}, output={"plots": True}),
                                out, resume=True)
    assert extended["iterations"] == 4
    assert extended["history"][:4] == result["history"]


MULTI = with_changes(SMALL, optimizer={"max_iterations": 2, "starts": 3})
"""Three starts (seeds 3, 4, 5) of two iterations."""


@pytest.fixture(scope="module")
def multi(tmp_path_factory):
    out = tmp_path_factory.mktemp("multi")
    messages = []
    return out, run_optimization(MULTI, out, progress=Callbacks(lambda x, m, **details: messages.append(m))), messages


def test_multi_start_runs_each_seed_and_keeps_the_best(multi):
    out, result, messages = multi
    starts = result["starts"]
    assert [s["seed"] for s in starts] == [3, 4, 5] and [s["start"] for s in starts] == [0, 1, 2]
    singles = [json.loads((out / f"start_{k}" / "result.json").read_text()) for k in range(3)]
    for summary, single in zip(starts, singles, strict=True):
        assert single["config"]["cell"]["seed"] == summary["seed"] and single["iterations"] == 2
        assert summary["objective"] == {"initial": single["objective"]["initial"],
                                        "final": single["objective"]["final"]}
        assert summary["poisson_ratios"] == single["properties"]["final"]["poisson_ratios"]
    finals = [single["objective"]["final"] for single in singles]
    assert len(set(finals)) == 3  # the seeds give different designs
    best = int(np.argmin(finals))
    assert result["best_start"] == best
    assert result["parameters"] == singles[best]["parameters"] and result["history"] == singles[best]["history"]
    assert result["config"]["optimizer"]["starts"] == 3
    assert result["total_seconds"] == pytest.approx(sum(single["seconds"] for single in singles))
    assert json.loads((out / "result.json").read_text()) == result
    assert (out / "final.obj").read_bytes() == (out / f"start_{best}" / "final.obj").read_bytes()
    assert sum(m.startswith("start 2/3 (seed 4): ") for m in messages) == 3  # its start and two iterations


def test_multi_start_stop_and_resume_continue_like_one_run(multi, tmp_path):
    """Stopped (as by a kill) in the second start: the resume keeps the first, continues the second from its
    checkpoint and runs the third; everything as in the uninterrupted run."""
    _, straight, _ = multi
    seen = []
    stopped = run_optimization(MULTI, tmp_path, progress=Callbacks(lambda x, m, **details: seen.append(m),
                                                                   lambda: len(seen) > 4))
    assert stopped["status"] == "stopped" and [s["status"] for s in stopped["starts"]] == ["finished", "stopped"]
    first = (tmp_path / "start_0" / "result.json").read_text()
    resumed = run_optimization(MULTI, tmp_path, resume=True)
    assert (tmp_path / "start_0" / "result.json").read_text() == first  # not run again
    assert resumed["best_start"] == straight["best_start"]
    for a, b in zip(resumed["starts"], straight["starts"], strict=True):
        assert {k: v for k, v in a.items() if k != "seconds"} == {k: v for k, v in b.items() if k != "seconds"}
    assert resumed["z"] == straight["z"] and resumed["parameters"] == straight["parameters"]
    assert without_seconds(resumed["history"]) == without_seconds(straight["history"])
    with pytest.raises(ValueError, match="already holds a run"):
        run_optimization(MULTI, tmp_path)


def test_multi_start_configuration_errors(tmp_path, finished):
    with pytest.raises(ValueError, match="optimizer.starts"):
        validate_config(with_changes(SMALL, optimizer={"starts": 0}))
    fixed = with_changes(SMALL, cell={"sites": [[0.0, 0.0, 0.0], [0.005, 0.005, 0.005]], "euler": [[0.0] * 3] * 2},
                         optimizer={"starts": 2})
    with pytest.raises(ValueError, match="optimizer.starts > 1 needs a random initial design"):
        validate_config(fixed)
    single_run, _, _ = finished
    with pytest.raises(ValueError, match="single-start run"):
        run_optimization(MULTI, single_run, resume=True)


def test_profile_and_stress_strain_runs_write_their_plots(tmp_path):
    profile = with_changes(SMALL, optimizer={"max_iterations": 1}, output={"plots": True, "surface_resolution": 4})
    profile["objective"] = {"type": "profile", "target": "axial", "directions": 6, "model": "linear"}
    result = run_optimization(profile, tmp_path / "profile")
    assert (tmp_path / "profile" / "stiffness_profile.png").stat().st_size > 0
    report = result["report"]["final"]
    assert set(report) >= {"nonlinear", "linear", "correlation_with_youngs_modulus", "rms_deviation"}
    # at 1 % strain the nonlinear profile follows V E(d) eps^2 / 2 closely (paper Table 4)
    assert report["correlation_with_youngs_modulus"] > 0.95
    curve = with_changes(SMALL, optimizer={"max_iterations": 1}, output={"plots": True})
    curve["objective"] = {"type": "stress_strain", "target": "plateau", "strains": 3, "max_strain": 0.06,
                          "plateau_strain": 0.03}
    result = run_optimization(curve, tmp_path / "curve")
    assert (tmp_path / "curve" / "stress_strain.png").stat().st_size > 0
    assert len(result["report"]["final"]["energies"]) == 3


@pytest.mark.parametrize("change, message", [
    ({"cell": {"colour": 1}}, "cell.colour"),
    ({"cell": {"metric": "sphere"}}, "cell.metric"),
    ({"cell": {"sites": "three"}}, "cell.sites"),
    ({"cell": {"lattice": "hcp"}}, "cell.lattice"),
    ({"mesh": {"exclude_self": 1}}, "mesh.exclude_self"),
    ({"parameters": {"site_move": 3.0}}, "site_move"),
    ({"parameters": {"sites": False, "euler": False, "radii": False}}, "no parameter group"),
    ({"optimizer": {"algorithm": "bfgs"}}, "optimizer.algorithm"),
    ({"objective": {"type": "auxetic_l3"}}, "objective.type"),
    ({"objective": {"type": "profile", "target": "round"}}, "objective.target"),
    ({"objective": {"type": "profile", "directions": 0}}, "directions"),
    ({"objective": {"type": "profile", "directions": 1}}, "objective.directions must be at least 2"),
    ({"mesh": {"target_edge_length": -0.1}}, "mesh.target_edge_length must be 0"),
    ({"mesh": {"target_edge_length": float("nan")}}, "mesh.target_edge_length must be 0"),
    ({"mesh": {"merge_tolerance": -0.01}}, r"mesh.merge_tolerance must be in \[0, 0.05\]"),
    ({"mesh": {"merge_tolerance": float("nan")}}, r"mesh.merge_tolerance must be in \[0, 0.05\]"),
    ({"mesh": {"merge_tolerance": 0.9}}, r"mesh.merge_tolerance must be in \[0, 0.05\]"),
    ({"parameters": {"radius_bounds": [0.5, float("inf")]}}, "radius_bounds must satisfy 0 < low <= 1 <= high < inf"),
    ({"newton": {"tolerance": float("inf")}}, "newton.tolerance must be a positive finite number"),
    ({"cell": {"sites": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "euler": [[0.0] * 3] * 2}},
     r"cell: the initial design: sites 0 and 1 coincide"),
    ({"objective": {"type": "auxetic_l1", "strain": 0.5, "wobble": 2}}, "objective.wobble"),
    ({"material": {"poisson_ratio": 0.7}}, "poisson_ratio"),
    ({"output": {"surface_model": "cubic"}}, "surface_model"),
    ({"extra": {}}, "extra"),
    ({"cell": {"sites": [[0.02, 0.0, 0.0], [0.001, 0.0, 0.0]], "euler": [[0.0] * 3] * 2}},
     r"cell.sites\[0\] = \[0.02, 0.0, 0.0\] lies more than a cell size outside the cell \[-0.005, 0.005\]\^3 "
     r"\(cell.size = 0.01 m\): give the site in the cell \(its periodic image there is \[0.0, 0.0, 0.0\]\)"),
    ({"cell": {"sites": [[0.0, 0.0], [0.001, 0.0, 0.0]]}}, r"cell.sites\[0\] must be \[x, y, z\]"),
    ({"cell": {"sites": 1_000_000_000}}, "cell.sites must be from 1 to 1000, got 1000000000"),
    ({"cell": {"sites": 0}}, "cell.sites must be from 1 to 1000, got 0"),
    ({"output": {"tiling": 1000}}, "output.tiling must be from 1 to 8"),
    ({"output": {"tiling": 0}}, "output.tiling must be from 1 to 8"),
    ({"output": {"surface_resolution": 1000}}, "output.surface_resolution must be from 2 to 32"),
    ({"optimizer": {"max_iterations": -1}},
     r"optimizer.max_iterations must be a non-negative integer \(0: evaluate the initial design only\), got -1"),
    ({"objective": {"type": "profile", "directions": 10**6}}, "objective.directions must be at most 1000"),
    ({"objective": {"type": "stress_strain", "strains": 10**4}}, "objective.strains must be at most 100"),
])
def test_bad_configurations_name_the_key(change, message):
    config = json.loads(json.dumps(SMALL))
    for table, values in change.items():
        if table == "objective":
            config["objective"] = values
        else:
            config.setdefault(table, {}).update(values)
    with pytest.raises(ValueError, match=message):
        validate_config(config)


def test_every_sample_configuration_loads():
    files = sorted((Path(__file__).parents[1] / "sample_files" / "design").glob("*.toml"))
    assert len(files) == 13  # the paper's 8, isotropic stiffest at 3 densities, 2 strut designs
    for path in files:
        config = load_config(path)
        assert config["name"] == path.stem


def test_load_config_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[cell\nsites = 3\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config(bad)
    bad.write_text("[cell]\nsites = 3\n")
    with pytest.raises(ValueError, match="objective.type"):
        load_config(bad)


def test_the_command_line(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text('name = "cli"\n[cell]\nsites = 2\nmetric = "octahedron"\nseed = 3\n'
                      '[objective]\ntype = "auxetic_l2"\n[optimizer]\nmax_iterations = 1\n[output]\nplots = false\n')
    out = tmp_path / "out"
    command = [sys.executable, "-m", "starvoronoi.cli", "optimize", str(config), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("start: objective") and lines[1].startswith("iteration 1:")
    assert "finished (max_iterations)" in lines[-1]
    assert json.loads((out / "result.json").read_text())["iterations"] == 1
    again = subprocess.run(command, capture_output=True, text=True)
    assert again.returncode == 2 and "already holds a run" in again.stderr
    resumed = subprocess.run(command + ["--resume"], capture_output=True, text=True)
    assert resumed.returncode == 0 and "finished (max_iterations)" in resumed.stdout


def test_zero_iterations_evaluate_the_initial_design_only(tmp_path):
    result = run_optimization(with_changes(SMALL, optimizer={"max_iterations": 0}), tmp_path)
    assert result["status"] == "finished" and result["stop_reason"] == "max_iterations"
    assert result["iterations"] == 0 and result["evaluations"] == 1 and len(result["history"]) == 1
    assert result["parameters"]["final"] == result["parameters"]["initial"]
    assert result["objective"]["final"] == result["objective"]["initial"]


def damage(state):
    """Ways a checkpoint's state gets broken, and the problem the error must name."""
    n = len(state["z"])
    return [
        ({k: v for k, v in state.items() if k != "z"}, r"malformed optimizer state: .*'z'"),
        ({**state, "colour": 1}, r"malformed optimizer state: .*'colour'"),
        ({**state, "z": state["z"][:-1]}, rf"state.z is not {n} numbers in \[0, 1\]"),
        ({**state, "z": "abc"}, "malformed optimizer state"),
        ({**state, "objective": "low"}, "state.objective is 'low'"),
        ({**state, "history": state["history"][:2]}, "state.history does not hold the start and 3 iterations"),
        ({**state, "history": [{}] + state["history"][1:]}, r"state.history\[0\] lacks \['accepted'"),
    ]


def test_a_damaged_checkpoint_is_named_with_what_is_wrong(finished, tmp_path):
    done, _, _ = finished
    out = tmp_path / "damaged"
    shutil.copytree(done, out)
    checkpoint = out / "checkpoint.json"
    good = json.loads(checkpoint.read_text())
    named = rf"{checkpoint} is damaged \("
    for content, problem in [(b"\xff\xfe garbage", "not JSON: 'utf-8' codec"),
                             (checkpoint.read_bytes()[:100], "not JSON: "),
                             (b"[1, 2]", "holds a list, not a JSON object"),
                             (json.dumps({**good, "state": None}).encode(), "no state table")]:
        checkpoint.write_bytes(content)
        with pytest.raises(ValueError, match=named + problem):
            run_optimization(SMALL, out, resume=True)
    for state, problem in damage(good["state"]):
        checkpoint.write_text(json.dumps({**good, "state": state}))
        with pytest.raises(ValueError, match=named + problem + r".*\); restore it, or delete it"):
            run_optimization(SMALL, out, resume=True)
    checkpoint.write_text(json.dumps({**good, "cache": [[[0.5], True]]}))
    with pytest.raises(ValueError, match=named + "a cached point is not"):
        run_optimization(SMALL, out, resume=True)
    assert not (out / "run.lock").exists()  # every refusal released the folder


def test_a_folder_in_use_is_refused_and_a_killed_runs_lock_is_stale(tmp_path):
    """A process holding the folder (as a run does) makes a second run refuse, naming its pid; once that
    process is killed its lock file is left behind, and the next run takes it over."""
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from starvoronoi._folder_lock import locked_folder\n"
                               f"with locked_folder({str(out)!r}):\n    print('locked', flush=True); time.sleep(600)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "locked\n"
        with pytest.raises(ValueError, match=rf"{out} is in use by another run \(pid and host {holder.pid} "):
            run_optimization(with_changes(SMALL, optimizer={"max_iterations": 0}), out)
        assert not (out / "checkpoint.json").exists()
    finally:
        holder.kill()
        holder.wait()
    assert (out / "run.lock").read_text().split()[0] == str(holder.pid)  # stale: its owner is gone
    result = run_optimization(with_changes(SMALL, optimizer={"max_iterations": 0}), out)
    assert result["status"] == "finished" and not (out / "run.lock").exists()


def test_one_process_cannot_run_twice_in_one_folder(tmp_path):
    with locked_folder(tmp_path):
        with pytest.raises(FolderInUse, match=rf"pid and host {os.getpid()} "):
            run_optimization(SMALL, tmp_path)


def test_a_runs_final_design_is_a_valid_start():
    """Sites a run moved out of the cell (fig4_l2's final design: 0.504 a from the centre) are accepted as given
    sites, and kept as they are."""
    stored = json.loads((Path(__file__).parents[1] / "sample_files" / "design" / "results" / "fig4_l2" /
                         "result.json").read_text())
    final = stored["parameters"]["final"]
    size = stored["config"]["cell"]["size"]
    assert np.abs(final["sites"]).max() > 0.5 * size
    config = json.loads(json.dumps(stored["config"]))
    config["cell"].update(sites=final["sites"], euler=final["euler"], radii=final["radii"])
    space = build(validate_config(config))["space"]
    np.testing.assert_array_equal(space.initial.sites, final["sites"])
