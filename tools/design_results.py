"""Stored design results (``sample_files/design/results/NAME/``) and the gamut of all of them.

    python tools/design_results.py store RUN_DIR [NOTE]   # a finished run of sample_files/design/NAME.toml
    python tools/design_results.py gamut                  # sample_files/design/results/gamut.png
    python tools/design_results.py partial RUN_DIR        # figures of an unfinished run's best design so far

``store`` copies what it takes to rebuild and check a run's figure, and no more (each result stays well
under 1 MB): ``result.json`` (configuration, history, initial and final parameters, the measured report and
properties; ``files`` lists what is stored), ``final.obj`` (the final cell's shell), and the run's plots. No
tilings, checkpoints or initial meshes: the initial design is rebuilt from the configuration's seed.
``tests/test_design_figures.py`` rebuilds every stored final design and measures it again.

``gamut`` draws ``E_H / (rho E_s)`` against Hill's Poisson's ratio of every stored final design with the
Hashin-Shtrikman envelope (:func:`starvoronoi.design.plots.plot_gamut`).

``partial`` measures the best design in an unfinished run's ``checkpoint.json`` as a finished run's report
would (:func:`starvoronoi.design.run.objective_figures`) and prints its iteration count and figures: what a
README row of a run stopped early gives (labelled as such; it is not stored).
"""

import json
import shutil
import sys
from pathlib import Path

import numpy as np

from starvoronoi.design import DesignSettings, plots
from starvoronoi.design.problem import DesignProblem
from starvoronoi.design.run import objective_figures

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "sample_files" / "design" / "results"
PLOTS = ("objective_history.png", "stiffness_profile.png", "stress_strain.png", "transverse_strains.png",
         "specific_stiffness.png")
MAX_OBJ_BYTES = 300_000


def store(run_dir, note=""):
    """Copy the finished run in ``run_dir`` to ``RESULTS / name``; returns that directory."""
    run_dir = Path(run_dir)
    result = json.loads((run_dir / "result.json").read_text())
    if result["status"] != "finished":
        raise SystemExit(f"{run_dir} holds a {result['status']} run: only finished runs are stored as figures")
    name = result["config"]["name"]
    if not (ROOT / "sample_files" / "design" / f"{name}.toml").is_file():
        raise SystemExit(f"{run_dir} is a run of {name!r}, which is no sample configuration")
    target = RESULTS / name
    target.mkdir(parents=True, exist_ok=True)
    kept = [f for f in PLOTS if (run_dir / f).is_file()]
    if (run_dir / "final.obj").stat().st_size <= MAX_OBJ_BYTES:
        kept.append("final.obj")
    for f in kept:
        shutil.copyfile(run_dir / f, target / f)
    result["files"] = {f: f for f in kept}
    result["note"] = (f"The run of sample_files/design/{name}.toml (tools/design_results.py store): parameters.final "
                      "is the optimized design (sites in m, Euler angles in rad, metric vertex radii)." + (
                          f" {note}" if note else ""))
    (target / "result.json").write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    return target


def gamut(path=RESULTS / "gamut.png"):
    """The gamut plot of every stored final design; returns its path."""
    designs, solid = {}, set()
    for result_path in sorted(RESULTS.glob("*/result.json")):
        result = json.loads(result_path.read_text())
        designs[result["config"]["name"]] = result["properties"]["final"]["stiffness_per_weight"]
        solid.add(result["config"]["material"]["poisson_ratio"])
    if len(solid) != 1:
        raise SystemExit(f"the stored designs have different solid Poisson's ratios {sorted(solid)}: one envelope "
                         "does not bound them all")
    plots.plot_gamut(path, designs, solid.pop())
    return path


def partial(run_dir):
    """``(iterations, objective, report)`` of the best design of the unfinished run in ``run_dir``."""
    saved = json.loads((Path(run_dir) / "checkpoint.json").read_text())
    settings = DesignSettings.read(saved["config"])
    problem = DesignProblem(settings.space, settings.objective, settings.material, settings.mesh, settings.newton)
    state = saved["state"]
    report = objective_figures(problem, problem.space.from_unit(np.asarray(state["best_z"])))
    return state["iteration"], state["best_objective"], report


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "store":
        print(store(sys.argv[2], " ".join(sys.argv[3:])))
    elif sys.argv[1:] == ["gamut"]:
        print(gamut())
    elif len(sys.argv) == 3 and sys.argv[1] == "partial":
        iterations, objective, report = partial(sys.argv[2])
        figures = {k: report[k] for k in ("rms_deviation", "max_deviation", "poisson_xy", "poisson_xz") if k in report}
        print(f"after {iterations} iterations: objective {objective:.6g} (measured again: {report['objective']:.6g}), "
              f"{figures}")
    else:
        raise SystemExit(__doc__)
