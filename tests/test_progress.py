"""The one progress/cancel interface (``starvoronoi.progress``) as every long run honours it: fractions in [0, 1]
that never decrease, a stop request obeyed within one step, and (where the run checkpoints) a state that a
rerun resumes; its adapters; and the job package's imports without a circle."""

import ast
import io
import json
import threading
from pathlib import Path

import numpy as np
import pytest
from test_catalog_sweep import client, evaluate_grid  # noqa: F401  (client: the in-process Dask cluster fixture)
from test_cli_validate import SC_CELL, H, sc_solid  # noqa: F401  (sc_solid: the SC foam as the cell's solid)
from test_design_run import SMALL as SMALL_DESIGN
from test_grading_run import SMALL as SMALL_GRADING
from test_grading_run import small_config

import starvoronoi as sv
from starvoronoi import grading
from starvoronoi.catalog import run_sweep
from starvoronoi.design import run_optimization
from starvoronoi.grading import stiffness as stiffness_module
from starvoronoi.progress import Bar, Callbacks, PrintedLines, Progress, Stopped


class Recorder(Progress):
    """Records every report; asks to stop once ``stop_after`` reports have arrived."""

    def __init__(self, stop_after=None):
        self.reports = []
        self.stop_after = stop_after

    def report(self, fraction, message, **details):
        assert isinstance(message, str) and message
        json.dumps(details)  # JSON scalars: the jobs send them along
        self.reports.append((fraction, message, details))

    def should_stop(self):
        return self.stop_after is not None and len(self.reports) >= self.stop_after

    @property
    def fractions(self):
        return [fraction for fraction, _, _ in self.reports]


def assert_monotone_in_unit_interval(fractions):
    assert fractions and all(0.0 <= f <= 1.0 for f in fractions), fractions
    assert all(a <= b for a, b in zip(fractions, fractions[1:])), fractions


# ------------------------------------------------------------------ the runs


def test_grading_stops_after_the_step_it_was_asked_in_and_a_rerun_resumes(tmp_path, monkeypatch):
    config = small_config(tmp_path, SMALL_GRADING)
    out = tmp_path / "out"
    computed = []
    compute = stiffness_module.cell_stiffness

    def counted(metric, settings):
        computed.append(metric)
        return compute(metric, settings)

    monkeypatch.setattr(stiffness_module, "cell_stiffness", counted)
    stopped = Recorder(stop_after=4)  # set up, diagram, meshes, the first distinct metric's stiffness
    assert grading.run_grading(config, out, progress=stopped)["status"] == "stopped"
    assert len(stopped.reports) == 4 and len(computed) == 1  # nothing after the request
    assert_monotone_in_unit_interval(stopped.fractions)
    rerun = Recorder()
    summary = grading.run_grading(config, out, progress=rerun)
    assert summary["status"] == "done"
    assert len(computed) == summary["counts"]["distinct_metrics"] == 5  # the first one came from the cache
    assert_monotone_in_unit_interval(rerun.fractions)
    assert rerun.fractions[-1] == 1.0 and [d["step"] for _, _, d in rerun.reports] == list(range(9))


def test_design_stops_within_one_iteration_and_resumes_to_the_end(tmp_path):
    stopped = Recorder(stop_after=2)  # the start and iteration 1
    result = run_optimization(SMALL_DESIGN, tmp_path, progress=stopped)
    assert result["status"] == "stopped" and result["iterations"] == 1 and len(stopped.reports) == 2
    resumed = Recorder()
    result = run_optimization(SMALL_DESIGN, tmp_path, resume=True, progress=resumed)
    assert result["status"] == "finished" and result["iterations"] == 3
    reports = stopped.reports + resumed.reports
    assert [d["iteration"] for _, _, d in reports] == [0, 1, 2, 3]
    assert [d["objective"] for _, _, d in reports] == [h["objective"] for h in result["history"]]
    # what the user reads: the lines of progress.log
    logged = (tmp_path / "progress.log").read_text().splitlines()
    assert [line.split(" ", 2)[2] for line in logged] == [m for _, m, _ in reports]
    fractions = [f for f, _, _ in reports]
    assert_monotone_in_unit_interval(fractions)
    assert fractions == pytest.approx([0, 1 / 3, 2 / 3, 1])


def test_a_sweep_stops_after_the_first_finished_entry_and_resumes(client, tmp_path):  # noqa: F811
    stopped = Recorder(stop_after=2)  # the start and the first finished entry
    summary = run_sweep(evaluate_grid([1, 2, 3]), tmp_path, client=client, progress=stopped, log=lambda line: None)
    assert summary["status"] == "stopped" and len(summary["ran"]) == 1 and len(stopped.reports) == 2
    assert_monotone_in_unit_interval(stopped.fractions)
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "stopped"
    resumed = Recorder()
    summary = run_sweep(evaluate_grid([1, 2, 3]), tmp_path, client=client, resume=True, progress=resumed)
    assert summary["status"] == "done" and len(summary["ran"]) == 2 and len(summary["skipped"]) == 1
    assert_monotone_in_unit_interval(resumed.fractions)
    assert resumed.fractions[-1] == 1.0 and resumed.reports[-1][2] == {"step": 2, "total": 2}


def test_a_cell_solid_reports_its_steps_and_stops_between_them():
    shell = sv.UnitCell(np.zeros((1, 3)), [sv.Metric.octahedron()], 0.01).shell_mesh(exclude_self=False)
    done = Recorder()
    shell.cell_solid(5e-4, progress=done)
    assert done.reports == [(0.0, "thickening the walls", {"step": 0, "total": 2}),
                            (0.5, "joining the pieces", {"step": 1, "total": 2})]
    stopped = Recorder(stop_after=1)
    with pytest.raises(Stopped):
        shell.cell_solid(5e-4, progress=stopped)
    assert stopped.reports == done.reports[:1]  # not joined


def test_a_part_solid_with_its_skin_reports_three_steps():
    box = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    infill = grading.graded_infill(box, grading.random_layout(box, 4, 0), sv.Metric.icosahedron(), "none")
    done = Recorder()
    infill.solid(0.05, progress=done)
    assert done.fractions == pytest.approx([0, 1 / 3, 2 / 3])
    assert [m for _, m, _ in done.reports] == ["thickening the walls", "thickening the skin", "cutting to the part"]


def test_validate_reports_its_five_tensors_and_stops_between_them(sc_solid):  # noqa: F811
    from starvoronoi.commands.validate import validate
    from starvoronoi import specs

    cell, shell = specs.shell_from_spec(SC_CELL)
    options = {"exclude_self": SC_CELL["exclude_self"]}
    stopped = Recorder(stop_after=2)
    with pytest.raises(Stopped):
        validate(cell, shell, sv.Material(), H, refined=2, shell_options=options, progress=stopped)
    assert len(stopped.reports) == 2
    done = Recorder()
    report, _ = validate(cell, shell, sv.Material(), H, refined=2, shell_options=options, progress=done)
    assert done.fractions == pytest.approx([0, 1 / 5, 2 / 5, 3 / 5, 4 / 5, 1]) and set(report["tensors"]) == {
        "shell hinge", "shell hinge a/2", "shell kirchhoff", "shell kirchhoff a/2", "solid"}


def test_a_job_is_a_progress_and_any_stop_ends_it_as_cancelled(tmp_path):
    from starvoronoi.jobs import JOB_KINDS, JobContext, run

    stop = threading.Event()

    def halves(params, inputs, context):  # a job kind that stops the way validate and the solids do
        assert isinstance(context, JobContext) and isinstance(context, Progress)
        context.report(0.5, "half way", step=1, total=2)
        stop.set()
        context.check()
        raise AssertionError("check() did not stop the job")

    events = []
    run({"job": "h", "kind": "halves", "out_dir": str(tmp_path)}, events.append, stop,
        {**JOB_KINDS, "halves": halves})
    assert events[1] == {"event": "progress", "job": "h", "fraction": 0.5, "message": "half way", "step": 1,
                         "total": 2}
    assert events[-1] == {"event": "cancelled", "job": "h"}
    assert "halves" not in JOB_KINDS  # the registry passed in, not a global one patched


# ------------------------------------------------------------------ adapters


def test_printed_lines_count_steps_when_the_run_does():
    out = io.StringIO()
    lines = PrintedLines(out)
    lines.report(0.25, "diagram: 10 vertices", step=1, total=4)
    lines.report(0.5, "iteration 1: objective 0.3", iteration=1, objective=0.3)
    assert out.getvalue() == "[1/4] diagram: 10 vertices\niteration 1: objective 0.3\n"
    assert not lines.should_stop()


def test_callbacks_and_the_bar(capsys):
    seen = []
    progress = Callbacks(lambda fraction, message, **details: seen.append((fraction, details)), lambda: len(seen) > 1)
    progress.report(0.0, "a", step=0, total=2)
    assert not progress.should_stop()
    progress.report(0.5, "b", step=1, total=2)
    assert progress.should_stop() and seen == [(0.0, {"step": 0, "total": 2}), (0.5, {"step": 1, "total": 2})]
    with pytest.raises(Stopped):
        progress.check()
    assert not Callbacks().should_stop()
    bar = Bar("entry")
    for step in range(4):
        bar.report(step / 3, "x", step=step, total=3)
    err = capsys.readouterr().err
    assert "3/3" in err and err.endswith("\n")  # closed at the last step (an open bar ends in a carriage return)


# ------------------------------------------------------------------ no import circle in jobs/

JOBS = Path(sv.__file__).parent / "jobs"


def jobs_imports(path):
    """The ``starvoronoi.jobs`` modules a module imports anywhere in it (functions included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = "starvoronoi.jobs." * (node.level == 1) + (node.module or "")
            names = [base] if node.module else [f"starvoronoi.jobs.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found.update(n for n in names if n.startswith("starvoronoi.jobs.") and n != "starvoronoi.jobs.__main__")
    return found


def test_the_job_package_imports_without_a_circle():
    graph = {f"starvoronoi.jobs.{p.stem}": jobs_imports(p) for p in JOBS.glob("*.py") if p.stem != "__init__"}
    assert set().union(*graph.values()) <= set(graph)  # every import found is one of the modules
    assert not graph["starvoronoi.jobs.protocol"] & {"starvoronoi.jobs.kinds", "starvoronoi.jobs.registry"}
    assert "starvoronoi.jobs.context" in graph["starvoronoi.jobs.protocol"] & graph["starvoronoi.jobs.kinds"]
    done, on_path = set(), []

    def visit(module):
        assert module not in on_path, f"import circle: {' -> '.join(on_path + [module])}"
        if module in done:
            return
        on_path.append(module)
        for imported in graph[module]:
            visit(imported)
        on_path.pop()
        done.add(module)

    for module in graph:
        visit(module)
