"""Timing of inverse design for the paper's experiments (sample_files/design/*.toml).

Usage::

    .venv/bin/python benchmarks/design.py                        # every experiment: one evaluation, 2 iterations
    .venv/bin/python benchmarks/design.py --only fig4_l1 --iterations 3
    .venv/bin/python benchmarks/design.py --evaluations-only     # no optimizer iterations
    .venv/bin/python benchmarks/design.py --results /tmp/design_runs   # also summarize finished full runs

Per experiment: the design size, the time of one evaluation (objective, gradient and Gauss-Newton Jacobian)
split into shell construction, mechanics (stretch tests) and derivatives, each as a multiple of the shell
construction (the floor of any evaluation: the mesh is rebuilt every time); for profiles also the linear
path's evaluation and the nonlinear/linear ratio. Then wall time per iteration of a short run. With
``--results``, the full runs' iterations, evaluations, wall time to their stop and time per iteration, read
from each ``result.json`` (or ``checkpoint.json`` of a run still going; of a multi-start run, its best start's).
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from starvoronoi.design import DesignProblem, build, load_config, run_optimization
from starvoronoi.design.measure import build_shell

from timing import best_of  # benchmarks/timing.py (this directory is on sys.path when run as a script)

SAMPLES = Path(__file__).parents[1] / "sample_files" / "design"


def problem_of(config, **objective_changes):
    config = json.loads(json.dumps(config))
    config["objective"].update(objective_changes)
    parts = build(config)
    return DesignProblem(parts["space"], parts["objective"], parts["material"], parts["mesh"], parts["newton"])


def evaluation_split(problem, repeats):
    """Seconds of shell construction, measurement without and with derivatives, and the full evaluation."""
    space = problem.space
    design = space.from_unit(space.to_unit(space.initial))
    z = space.to_unit(space.initial)
    shell_s, shell = best_of(repeats, lambda: build_shell(space, design, problem.mesh))
    plain_s, _ = best_of(repeats, lambda: problem.measure(design, gradients=False))
    full_s, evaluation = best_of(repeats, lambda: problem.evaluate(z))
    return shell_s, plain_s, full_s, shell, evaluation


def report_experiment(name, args):
    config = load_config(SAMPLES / f"{name}.toml")
    problem = problem_of(config)
    space = problem.space
    print(f"\n{name}: {space.n_sites} sites, {space.n_free} free parameters, "
          f"objective {problem.objective.name} ({problem.objective.settings})")
    problem.evaluate(space.to_unit(space.initial))  # warm-up (kernels, caches)
    shell_s, plain_s, full_s, shell, evaluation = evaluation_split(problem, args.repeats)
    print(f"  shell: {len(shell.vertices)} vertices, {len(shell.triangles)} triangles; objective "
          f"{evaluation.objective:.4g}, {len(evaluation.residuals)} residuals")
    print(f"  one evaluation {full_s:.2f} s = shell {shell_s:.2f} s + mechanics {plain_s - shell_s:.2f} s + "
          f"derivatives {full_s - plain_s:.2f} s  ({full_s / shell_s:.1f}x the shell construction)")
    if problem.objective.name == "profile" and not problem.objective.linear:
        linear = problem_of(config, model="linear")
        _, _, linear_s, _, _ = evaluation_split(linear, args.repeats)
        print(f"  linear path: one evaluation {linear_s:.2f} s; nonlinear / linear = {full_s / linear_s:.1f}x")
    if args.evaluations_only:
        return
    config["optimizer"]["max_iterations"] = args.iterations
    config["output"]["plots"] = False
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        result = run_optimization(config, out)
        total = time.perf_counter() - t0
    iterations = result["history"][1:]
    per_iteration = np.mean([h["seconds"] for h in iterations])
    evaluations = np.mean([h["evaluations"] for h in iterations])
    print(f"  {len(iterations)} iterations: {per_iteration:.1f} s per iteration ({evaluations:.1f} evaluations, "
          f"{per_iteration / full_s:.1f}x one evaluation); objective {result['objective']['initial']:.4g} -> "
          f"{result['objective']['final']:.4g}; whole job incl. final measurements and meshes {total:.1f} s")


def report_runs(root):
    print(f"\nfull runs under {root}:")
    for directory in sorted(Path(root).iterdir()):
        result = directory / "result.json"
        checkpoint = directory / "checkpoint.json"
        starts = ""
        if result.exists():
            data = json.loads(result.read_text())
            history, status = data.get("history", []), f"{data['status']} ({data['stop_reason']})"
            if "starts" in data:  # a multi-start run: the best start's history, and the time of all
                starts = (f"; best of {len(data['starts'])} starts (start {data['best_start']}), all "
                          f"{data['total_seconds'] / 60:.1f} min")
        elif checkpoint.exists():
            history, status = json.loads(checkpoint.read_text())["state"]["history"], "running"
        else:
            continue
        if len(history) < 2:
            continue
        steps = history[1:]
        seconds = sum(h["seconds"] for h in steps)
        print(f"  {directory.name:22s} {status:28s} {len(steps):3d} iterations, "
              f"{sum(h['evaluations'] for h in steps):4d} evaluations, {seconds / 60:6.1f} min "
              f"({seconds / len(steps):5.1f} s per iteration; start {history[0]['seconds']:.0f} s); objective "
              f"{history[0]['objective']:.4g} -> best {min(h['objective'] for h in history):.4g}{starts}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="experiment names (sample_files/design/NAME.toml)")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--evaluations-only", action="store_true")
    parser.add_argument("--results", help="directory of full runs (one sub-directory per experiment)")
    args = parser.parse_args()
    names = args.only or sorted(p.stem for p in SAMPLES.glob("*.toml"))
    for name in names:
        report_experiment(name, args)
    if args.results:
        report_runs(args.results)


if __name__ == "__main__":
    main()
