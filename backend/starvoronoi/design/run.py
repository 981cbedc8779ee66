"""Design runs as jobs: configuration -> optimization with a checkpoint every iteration -> result files.

Output directory::

    checkpoint.json          optimizer state + normalized config + the optimizer's cached points, rewritten
                             atomically after every iteration
    run.lock                 while a run owns the directory (its pid and host; ``starvoronoi._folder_lock``)
    progress.log             one line per iteration
    result.json              status, stop reason, objective history, initial and final parameters, measured
                             properties (energies, Poisson's ratios, Young's moduli, relative density, and
                             stiffness per weight: Hill's E, E / (rho E_s), the Hashin-Shtrikman bound at rho,
                             the ratio to it, E_min / E_max; ``design.density``), the objective's figures
                             before and after
    initial.obj, final.obj   the cell's shell (or strut network, as polylines); initial_kxkxk.obj, final_kxkxk.obj
                             its k x k x k tiling
    objective_history.png    and, by objective: stiffness_profile.png, stress_strain.png, transverse_strains.png;
    specific_stiffness.png   E_H / E_s against rho of both designs with the HS bound (when both were measured)

A killed run resumes from its checkpoint (``resume=True``) and loses at most the iteration in progress; the
optimizer's state is all in the checkpoint and every evaluation is deterministic, so the continuation is the
one the uninterrupted run would have taken, to the per-iteration ``evaluations`` counts (the checkpoint lists
the points the evaluator had cached, :meth:`Evaluator.restore`); only the ``seconds`` differ. A damaged
checkpoint is a ``ValueError`` naming the file and what is wrong. One run at a time owns the directory: another
one started on it meanwhile is refused (``FolderInUse``, naming the owner's pid); the lock of a killed run is
stale and taken over. A stopped run (``progress.should_stop()``) writes ``result.json`` with status
``"stopped"``, the best design and its meshes, without the extra measurements.

Multi-start (``optimizer.starts = N > 1``): ``N`` complete runs from the initial designs of seeds
``cell.seed, cell.seed + 1, ...``, one after the other, each in its own ``DIR/start_k/`` with the files above.
``DIR/result.json`` is then the best start's result (lowest final objective; its files are copied to ``DIR``)
with ``best_start``, ``starts`` (a summary of every start) and ``total_seconds``; a stopped one's is the
interrupted start's. A resumed multi-start run reuses the finished starts (re-running one only if its
configuration changed, e.g. a raised ``max_iterations``) and continues the interrupted one from its checkpoint.

Screening (``optimizer.screen_iterations = s > 0``): every start first runs ``s`` iterations only; the
``optimizer.keep`` starts with the lowest objective by then are continued from their checkpoints to
``max_iterations`` (as a resume with a raised ``max_iterations``, so a kept start is exactly the run it would
have been without screening), the others end there. The summaries add ``screen_objective`` and ``kept``.
"""

import copy
import json
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from starvoronoi._folder_lock import locked_folder
from starvoronoi.design import plots
from starvoronoi.design.settings import DesignSettings, with_defaults
from starvoronoi.design.density import corrected_density, stiffness_report
from starvoronoi.design.measure import Curve, EvaluationError, build_shell, design_material, measure
from starvoronoi.design.objectives import PROFILE_TARGETS, STRESS_TARGETS, profile_target
from starvoronoi.design.optimize import Evaluator, OptimizerState, Stop, optimize
from starvoronoi.design.problem import DesignProblem
from starvoronoi.progress import Progress, as_progress

CHECKPOINT_FORMAT = 1
PROPERTY_STRAIN = 0.01
"""Strain of the axis stretch tests whose energies and Poisson's ratios are reported."""

RESUMABLE_TABLES = ("optimizer", "output")
"""Config tables that may differ when resuming: how to search and what to write, not what is optimized."""


def write_json(path, data):
    """Write JSON atomically: a temporary file in the same directory, flushed, then renamed over ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        json.dump(data, f, indent=1, allow_nan=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_json(path, what):
    """The JSON object in ``path`` (a file this package wrote); ``ValueError`` naming the file if it is damaged."""
    path = Path(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is damaged (not JSON: {error}); {what}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is damaged (holds a {type(data).__name__}, not a JSON object); {what}")
    return data


_RESTART = "restore it, or delete it to start the run afresh"

HISTORY_KEYS = frozenset({"iteration", "objective", "step", "accepted", "moves", "evaluations", "seconds"})


def read_checkpoint(path, n_free):
    """``(config, OptimizerState, cached points)`` of a checkpoint of a run with ``n_free`` variables.

    Raises
    ------
    ValueError
        Naming the file and what is wrong with it: not JSON, another format, missing or malformed entries.
    """
    saved = read_json(path, _RESTART)
    if saved.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} has format {saved.get('format')!r}, expected {CHECKPOINT_FORMAT}")
    missing = [key for key in ("config", "state") if not isinstance(saved.get(key), dict)]
    if missing:
        raise ValueError(f"{path} is damaged (no {missing[0]} table); {_RESTART}")
    try:
        state = OptimizerState.from_dict(saved["state"])
        cache = [[np.array(z, dtype=float), bool(ok)] for z, ok in saved.get("cache", [])]
    except (TypeError, ValueError) as error:  # missing, unknown or mistyped entries
        raise ValueError(f"{path} is damaged (malformed optimizer state: {error}); {_RESTART}") from None
    problem = _state_problem(state, n_free)
    if problem is None and any(z.shape != (n_free,) for z, _ in cache):
        problem = f"a cached point is not {n_free} numbers"
    if problem:
        raise ValueError(f"{path} is damaged ({problem}); {_RESTART}")
    return saved["config"], state, cache


def _state_problem(state, n_free):
    """What makes a checkpointed state unusable for a run with ``n_free`` variables, or None."""
    for name in ("z", "best_z"):
        z = getattr(state, name)
        if z.shape != (n_free,) or not np.all((z >= 0) & (z <= 1)):
            return f"state.{name} is not {n_free} numbers in [0, 1]"
    for name in ("objective", "best_objective", "damping", "iteration", "evaluations"):
        value = getattr(state, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                name in ("iteration", "evaluations") and not (isinstance(value, int) and value >= 0)):
            return f"state.{name} is {value!r}"
    if not isinstance(state.history, list) or len(state.history) != state.iteration + 1:
        return f"state.history does not hold the start and {state.iteration} iterations"
    for k, record in enumerate(state.history):
        if not isinstance(record, dict) or not HISTORY_KEYS <= set(record):
            return f"state.history[{k}] lacks {sorted(HISTORY_KEYS - set(record or {}))}"
    if not isinstance(state.moves, dict) or not all(isinstance(v, (int, float)) for v in state.moves.values()):
        return "state.moves is not a table of numbers"
    return None


def _comparable(config):
    return {table: value for table, value in config.items() if table not in RESUMABLE_TABLES}


def _check_resumable(saved, config):
    a, b = _comparable(with_defaults(saved)), _comparable(config)
    if a != b:
        tables = sorted(set(a) | set(b))
        differing = [t for t in tables if a.get(t) != b.get(t)]
        raise ValueError(f"the configuration differs from the checkpoint's in [{differing[0]}]; resume with the same "
                         f"configuration (only {' and '.join(f'[{t}]' for t in RESUMABLE_TABLES)} may change)")


def _jsonable(value):
    """Floats that JSON can hold (NaN and inf become None)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def code_version():
    """``starvoronoi`` version and, in a git checkout, its commit (``+dirty`` with local changes)."""
    from starvoronoi import __version__

    here = Path(__file__).parent
    try:
        commit = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=here, capture_output=True,
                                text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__} ({commit})" if commit else __version__


def progress_message(state):
    """One line about the last iteration."""
    last = state.history[-1]
    if last["step"] == "start":
        return f"start: objective {state.objective:.6g} ({last['seconds']:.1f} s)"
    verdict = "accepted" if last["accepted"] else "rejected"
    moves = ", ".join(f"{kind} {move:.3g}" for kind, move in last["moves"].items())
    notes = [f"hop {state.hops}"] if state.hops else []
    if state.adam is not None:
        notes = [f"rate {state.adam.rate:.3g}", f"{state.adam.jumps} jumps", *notes]
    best = f", best {state.best_objective:.6g} ({', '.join(notes)})" if notes else ""
    return (f"iteration {state.iteration}: objective {state.objective:.6g}{best} ({last['step']} {verdict}; moves "
            f"{moves}; {last['evaluations']} evaluations, {last['seconds']:.1f} s)")


def run_optimization(config, out_dir, resume=False, progress=None):
    """Run (or resume) a design optimization job (several, for ``optimizer.starts > 1``: module notes).

    Parameters
    ----------
    config : dict or str or Path or DesignSettings
        A configuration (:mod:`.settings`), the path of its TOML file, or its settings already read.
    out_dir : str or Path
        Output directory (created).
    resume : bool
        Continue from ``out_dir/checkpoint.json`` (a fresh start if there is none). Without it, an existing
        checkpoint is an error, so a finished run is never overwritten by accident.
    progress : starvoronoi.progress.Progress, optional
        Reported once per iteration (iteration 0 is the start; with several starts, the iterations of each,
        the message naming the start): the fraction is the share in [0, 1] of the whole run's iteration
        budget done (every start and phase: start ``k`` of ``N`` without screening covers
        ``[k / N, (k + 1) / N)``), the message the line of ``progress.log``, the details ``iteration`` and
        ``objective``. Its ``should_stop()`` is polled every iteration and before every evaluation; True
        stops cleanly (the checkpoint keeps the last completed iteration, ``result.json`` is written).

    Returns
    -------
    dict
        The contents of ``result.json``.

    Raises
    ------
    ValueError
        Bad configuration (key named), an existing run without ``resume``, a damaged checkpoint or one of
        another configuration, or a directory another run owns (``FolderInUse``).
    EvaluationError
        If the initial design cannot be evaluated.
    """
    settings = DesignSettings.read(config)
    progress = as_progress(progress)
    with locked_folder(out_dir):
        if settings.config["optimizer"]["starts"] > 1:
            return _run_starts(settings.config, Path(out_dir), resume, progress)
        iterations = settings.config["optimizer"]["max_iterations"]
        return _run_one(settings, out_dir, resume, _Phase(progress, "", 0, 0, iterations, iterations))


@dataclass(frozen=True)
class _Phase:
    """One run (or screening / continuation phase) of a whole design run: its iterations ``first`` to
    ``first + span`` are the units ``done`` to ``done + span`` of the ``total`` of all; its messages start
    with ``tag`` (which start it is)."""

    progress: Progress
    tag: str
    done: int
    first: int
    span: int
    total: int

    def report(self, iteration, objective, message):
        """Report iteration ``iteration`` (its objective value and ``progress.log`` line) to ``progress``."""
        units = self.done + min(max(iteration - self.first, 0), self.span)
        self.progress.report(units / max(self.total, 1), self.tag + message, iteration=iteration,
                             objective=objective)


def start_config(config, k, max_iterations=None):
    """The single-start configuration of start ``k`` of a multi-start one: seed ``cell.seed + k`` (and, for a
    screening phase, ``max_iterations``)."""
    single = copy.deepcopy(config)
    single["cell"]["seed"] = config["cell"]["seed"] + k
    single["optimizer"]["starts"] = 1
    single["optimizer"]["screen_iterations"] = 0
    single["optimizer"]["keep"] = 1
    if max_iterations is not None:
        single["optimizer"]["max_iterations"] = max_iterations
    return single


def start_summary(k, config, result):
    """One start's line in a multi-start ``result.json``."""
    summary = {"start": k, "seed": config["cell"]["seed"], "directory": f"start_{k}", "status": result["status"],
               "stop_reason": result["stop_reason"], "iterations": result.get("iterations", 0),
               "seconds": result.get("seconds", 0.0)}
    if "objective" in result:
        summary["objective"] = {"initial": result["objective"]["initial"], "final": result["objective"]["final"]}
    if "properties" in result:
        summary["poisson_ratios"] = result["properties"]["final"]["poisson_ratios"]
    return summary


def screen_objective(result, iterations):
    """The lowest objective a start's history reached by iteration ``iterations`` (its screening figure)."""
    return min(h["objective"] for h in result["history"] if h["iteration"] <= iterations)


def _run_starts(config, out, resume, progress):
    if (out / "checkpoint.json").exists():
        raise ValueError(f"{out} holds a single-start run (checkpoint.json): choose another directory")
    out.mkdir(parents=True, exist_ok=True)
    settings = config["optimizer"]
    n, full, screen = settings["starts"], settings["max_iterations"], settings["screen_iterations"]
    kept_count = settings["keep"] if screen else n
    first = screen or full  # iterations of the first phase
    total = n * first + kept_count * (full - first)
    results = {}

    def run_start(k, single, phase_done, phase_first, phase_span, reusable):
        directory = out / f"start_{k}"
        done = directory / "result.json"
        result = read_json(done, "delete it to run this start again") if resume and done.exists() else None
        reused = result is not None and reusable(result)
        if not reused:
            tag = f"start {k + 1}/{n} (seed {single['cell']['seed']}): "
            try:
                result = _run_one(DesignSettings.of(single), directory, resume or phase_first > 0,
                                  _Phase(progress, tag, phase_done, phase_first, phase_span, total))
            except EvaluationError as error:
                raise EvaluationError(f"{tag}{error}") from None
        results[k] = result
        return reused or result["status"] != "stopped"  # False: this call was stopped

    def finished_as(single):
        return lambda result: result["status"] == "finished" and with_defaults(result["config"]) == single

    going = True
    for k in range(n):
        single, continued = start_config(config, k, first), start_config(config, k)
        # a start already continued past the screening (finished or not) has its screening in its history
        going = run_start(k, single, k * first, 0, first, lambda result: finished_as(single)(result) or (
            screen and result.get("config") == continued))
        if not going:
            break
    kept = []
    if screen and going:
        kept = sorted(sorted(results, key=lambda k: screen_objective(results[k], screen))[:kept_count])
        for j, k in enumerate(kept):
            continued = start_config(config, k)
            if not run_start(k, continued, n * first + j * (full - first), first, full - first,
                             finished_as(continued)):
                break
    summaries = [start_summary(k, start_config(config, k), results[k]) for k in sorted(results)]
    if screen:
        for summary in summaries:
            history = results[summary["start"]]["history"]
            summary["screen_objective"] = screen_objective(results[summary["start"]], screen) if history else None
            summary["kept"] = summary["start"] in kept
    stopped = [k for k in results if results[k]["status"] == "stopped"]
    best = stopped[0] if stopped else min(results, key=lambda k: results[k]["objective"]["final"])
    combined = {**results[best], "config": config, "best_start": best, "starts": summaries,
                "total_seconds": float(sum(s["seconds"] for s in summaries))}
    for name in combined.get("files", {}).values():
        shutil.copyfile(out / f"start_{best}" / name, out / name)
    write_json(out / "result.json", combined)
    return combined


def _run_one(settings, out_dir, resume, phase):
    config = settings.config
    problem = DesignProblem(settings.space, settings.objective, settings.material, settings.mesh, settings.newton)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / "checkpoint.json"
    evaluator = Evaluator(problem.evaluate, phase.progress.should_stop)
    state = None
    if checkpoint.exists():
        if not resume:
            raise ValueError(f"{out} already holds a run (checkpoint.json): resume it or choose another directory")
        saved_config, state, cache = read_checkpoint(checkpoint, problem.space.n_free)
        _check_resumable(saved_config, config)
        evaluator.restore(cache)

    def on_iteration(current):
        write_json(checkpoint, {"format": CHECKPOINT_FORMAT, "config": config, "state": _jsonable(current.to_dict()),
                                "cache": evaluator.cached_points()})
        message = progress_message(current)
        with (out / "progress.log").open("a") as log:
            log.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {message}\n")
        phase.report(current.iteration, current.objective, message)

    z0 = problem.space.to_unit(problem.space.initial)
    try:
        state = optimize(evaluator, z0, settings.optimizer, state, on_iteration)
    except Stop:  # stopped before the start was evaluated: nothing to keep
        result = {"status": "stopped", "stop_reason": "stopped", "name": config["name"], "history": []}
        write_json(out / "result.json", result)
        return result
    result = _jsonable(finish(problem, config, state, out))
    write_json(out / "result.json", result)
    return result


def finish(problem, config, state, out):
    """Meshes, measurements and plots of the initial and best designs; the result dictionary."""
    space = problem.space
    designs = {"initial": space.from_unit(space.to_unit(space.initial)), "final": space.from_unit(state.best_z)}
    k = config["output"]["tiling"]
    files = {}
    for label, design in designs.items():
        shell = build_shell(space, design, problem.mesh)
        for name, tiles in ((f"{label}.obj", 1), (f"{label}_{k}x{k}x{k}.obj", k)):
            shell.export(out / name, k=tiles)
            files[name] = name
    history = state.history
    result = {
        "status": "stopped" if state.stop_reason == "stopped" else "finished",
        "stop_reason": state.stop_reason,
        "name": config["name"],
        "objective": {"type": problem.objective.name, **problem.objective.settings,
                      "initial": history[0]["objective"], "final": state.best_objective},
        "iterations": state.iteration,
        "evaluations": state.evaluations,
        "seconds": float(sum(h["seconds"] for h in history)),
        "history": history,
        "parameters": {label: design.to_dict() for label, design in designs.items()},
        "z": state.best_z.tolist(),
        "hops": state.hops,
        "files": files,
        "config": config,
        "code_version": code_version(),
    }
    output = config["output"]
    if output["plots"]:
        plots.plot_history(out / "objective_history.png", history)
        files["objective_history.png"] = "objective_history.png"
    if result["status"] == "stopped":
        return result
    result["properties"] = {label: measured_properties(problem, design, output["solid_density"])
                            for label, design in designs.items()}
    result["report"] = {label: objective_figures(problem, design) for label, design in designs.items()}
    if output["plots"]:
        files.update(objective_plots(problem, designs, result, out, output))
    return result


def measured_properties(problem, design, solid=False):
    """Energies and Poisson's ratios of stretches along x, y, z, Young's moduli, density and mesh facts (with
    ``solid``, also the exact solid volume fraction, :func:`solid_density`)."""
    shell = build_shell(problem.space, design, problem.mesh)
    material = design_material(problem.material, design)
    sim = problem.mesh.homogenization(shell, material, problem.options)
    axes = np.eye(3)
    names = "xyz"
    out = problem.mesh.facts(shell, material)
    if design.thickness is not None:
        out["thickness"] = material.thickness
    if solid:
        out["solid_density"] = solid_density(shell, material.thickness)
    try:
        out["youngs_moduli"] = dict(zip(names, sim.youngs_modulus(axes).tolist()))
        out["stiffness_per_weight"] = stiffness_report(sim.elasticity_tensor(), out["relative_density"],
                                                       material)
    except np.linalg.LinAlgError as error:
        out["youngs_moduli"] = out["stiffness_per_weight"] = str(error)
    energies, ratios = {}, {}
    for i in range(3):
        r = sim.stretch(axes[i], PROPERTY_STRAIN)
        energies[names[i]] = r.energy if r.converged else None
        for j in range(3):
            if j != i:
                ratios[f"{names[i]}{names[j]}"] = r.poisson_ratio(axes[j]) if r.converged else None
    out["stretch_strain"] = PROPERTY_STRAIN
    out["energies"] = energies
    out["poisson_ratios"] = ratios
    return out


def solid_density(shell, thickness):
    """The exact solid volume fraction ``cell_solid(h).volume / a^3`` of a shell's thickened walls next to the
    thin-shell estimate ``area h / a^3`` and the junction-corrected estimate (:func:`~.density.corrected_density`),
    with their differences from it (JSON-ready), or ``{"error": ...}`` if the solid cannot be built."""
    estimate = shell.relative_density(thickness)
    corrected = corrected_density(shell, thickness)[0]
    try:
        exact = shell.cell_solid(thickness).volume / shell.size**3
    except (ValueError, RuntimeError) as error:
        return {"error": str(error), "thin_shell": estimate, "corrected": corrected}
    return {"exact": exact, "thin_shell": estimate, "thin_shell_minus_exact": estimate - exact,
            "corrected": corrected, "corrected_minus_exact": corrected - exact}


def objective_figures(problem, design):
    """The objective's report at a design; for a profile, both the nonlinear and the linear energies at the
    objective's directions and their correlation (paper Table 4)."""
    objective = problem.objective
    try:
        m = problem.measure(design, gradients=False)
    except EvaluationError as error:
        return {"error": str(error)}
    out = objective.report(m.energies, m.F)
    r = problem.residuals(m)[0]
    out["objective"] = float(r @ r)
    out["residuals"] = r.tolist()
    if m.C is not None:
        out["stiffness_per_weight"] = stiffness_report(m.C, m.density, problem.material)
    if objective.constraints:  # the largest value of each (<= 0: it holds)
        structure = problem.structure(m)
        out["constraints"] = {c.name: float(np.max(c.values(structure).r)) for c in objective.constraints}
    if m.strength is not None:
        out["strength"] = {"p_norm_stress": m.strength.value, "max_stress": m.strength.maximum,
                           "specific": m.density * m.strength.value, "relative_density": m.density}
    if objective.name == "profile":
        other = problem.measure(design, gradients=False, linear=not objective.linear).energies
        nonlinear, linear = (m.energies, other) if not objective.linear else (other, m.energies)
        out["nonlinear"] = objective.report(nonlinear, None)
        out["linear"] = objective.report(linear, None)
        out["correlation_with_youngs_modulus"] = float(np.corrcoef(nonlinear, linear)[0, 1])
        # a correlation says little about a nearly flat profile: also how far U is from V E(d) eps^2 / 2
        ratio = np.asarray(nonlinear) / np.asarray(linear)
        out["energy_over_linear"] = {"mean": float(ratio.mean()), "std": float(ratio.std()),
                                     "min": float(ratio.min()), "max": float(ratio.max())}
    return out


def objective_plots(problem, designs, result, out, output):
    """The objective-specific PNGs and the specific-stiffness plot; returns ``{name: name}`` of the files
    written."""
    report = result["report"]
    objective = problem.objective
    settings = objective.settings
    files = {}
    specific = {label: result["properties"][label]["stiffness_per_weight"] for label in designs}
    if all(isinstance(v, dict) and v["ratio_to_hs"] is not None for v in specific.values()):
        plots.plot_specific_stiffness(out / "specific_stiffness.png", specific, problem.material.poisson_ratio)
        files["specific_stiffness.png"] = "specific_stiffness.png"
    if objective.name == "profile" and settings["target"] in PROFILE_TARGETS:
        model = output["surface_model"] or ("linear" if objective.linear else "nonlinear")
        n_theta = output["surface_resolution"]
        _, _, grid = plots.hemisphere_grid(n_theta)
        flat = grid.reshape(-1, 3)
        unique, inverse = np.unique(np.round(flat, 12), axis=0, return_inverse=True)  # the pole once
        curves = [Curve(d, (settings["strain"],)) for d in unique]
        target = profile_target(settings["target"], flat, settings["amplitude"], settings["axis"]).reshape(grid.shape[:2])
        panels = []
        for label, design in designs.items():
            energies = measure(problem.space, design, curves, problem.material, problem.mesh,
                               linear=model == "linear", gradients=False, options=problem.options).energies
            fit = report[label][model]
            points = np.asarray(fit["target"])[:, None] * np.asarray(fit["directions"])
            panels.append({"title": f"{label} ({model}): RMS {fit['rms_deviation']:.1%}, max {fit['max_deviation']:.1%}",
                           "surface": energies[inverse.ravel()].reshape(grid.shape[:2]) / fit["scale"],
                           "target": target, "points": points})
        plots.plot_profiles(out / "stiffness_profile.png", panels, n_theta)
        files["stiffness_profile.png"] = "stiffness_profile.png"
    elif objective.name == "stress_strain":
        shape = STRESS_TARGETS[settings["target"]]

        def target(eps):
            return shape(eps, settings["max_strain"], settings["stiffening"], settings["plateau_strain"]) ** 2

        curves = [{"label": label, "energies": np.asarray(report[label]["energies"]), "scale": report[label]["scale"]}
                  for label in designs if "energies" in report[label]]
        plots.plot_stress_strain(out / "stress_strain.png", np.asarray(objective.curves[0].strains), target, curves)
        files["stress_strain.png"] = "stress_strain.png"
    elif objective.name in ("auxetic_l1", "auxetic_l2"):
        plots.plot_transverse(out / "transverse_strains.png",
                              {label: report[label] for label in designs if "strain_y" in report[label]})
        files["transverse_strains.png"] = "transverse_strains.png"
    return files
