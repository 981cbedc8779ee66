"""Sweeps on Dask: an in-process cluster, a scheduler and a worker as separate processes, a killed and resumed
sweep, a crashed task, bad configurations. Tiny cells (2 sites, coarse shells), a few entries each."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from distributed import Client, LocalCluster

import starvoronoi
from starvoronoi.catalog import Catalog, load_sweep, run_sweep
from starvoronoi.catalog import sweep as sweep_module

SOURCES = str(Path(starvoronoi.__file__).parents[1])
ENV = {**os.environ, "PYTHONPATH": SOURCES}


def evaluate_grid(seeds, metric="octahedron"):
    return {"name": "tiny", "grid": [{"kind": "evaluate", "cell": {"sites": 2, "metric": metric},
                                      "vary": {"cell.seed": list(seeds)}}]}


DESIGN_ENTRY = {"kind": "design", "name": "auxetic, one iteration",
                "cell": {"sites": 2, "metric": "octahedron", "seed": 1},
                "objective": {"type": "auxetic_l1", "target_poisson_ratio": -0.5},
                "optimizer": {"max_iterations": 1}, "output": {"plots": False, "tiling": 1}}


@pytest.fixture(scope="module")
def client():
    """An in-process cluster (threads, in-memory transport: no sockets)."""
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        yield c


def entry_files(out):
    return {p.stem: json.loads(p.read_text()) for p in (Path(out) / "entries").glob("*.json")}


def check_catalog_matches_files(out):
    files = entry_files(out)
    records = {r["id"]: r for r in Catalog(Path(out) / "catalog.sqlite").records()}
    done = {k for k, v in files.items() if v["status"] == "done"}
    assert set(records) == done
    for k in done:
        assert np.array_equal(records[k]["elasticity_tensor"], files[k]["record"]["elasticity_tensor"])
    return records


def test_sweep_on_an_in_process_cluster(client, tmp_path):
    config = evaluate_grid([1, 2])
    config["entry"] = [{**DESIGN_ENTRY, "optimizer": dict(DESIGN_ENTRY["optimizer"])}]
    summary = run_sweep(config, tmp_path, client=client, log=lambda line: None)
    assert summary["failed"] == [] and len(summary["ran"]) == 3
    records = check_catalog_matches_files(tmp_path)
    design = [r for r in records.values() if r["parameters"]["source"] == "design"]
    assert len(design) == 1 and design[0]["objective"]["type"] == "auxetic_l1"
    files = entry_files(tmp_path)
    assert files[design[0]["id"]]["design_result"]["status"] == "finished"
    for r in records.values():
        C = r["elasticity_tensor"]
        assert np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > 0)
        assert r["E_min"] <= r["E_hill"] <= r["E_max"] and 0 < r["relative_density"] < 1
    again = run_sweep(config, tmp_path, client=client, resume=True)
    assert again["ran"] == [] and sorted(again["skipped"]) == sorted(records)


def test_a_crashed_task_is_reported_and_the_sweep_goes_on(client, tmp_path, monkeypatch):
    evaluate = sweep_module.evaluate_spec

    def crashing(spec, material, options):  # fault injection: the cell of seed 2 crashes its task
        if spec["sites"] == crashing.sites:
            raise RuntimeError("injected crash\nlast line of the crash")
        return evaluate(spec, material, options)

    from starvoronoi.design.settings import build, validate_config

    parts = build(validate_config({"cell": {"sites": 2, "metric": "octahedron", "seed": 2},
                                   "objective": sweep_module.EVALUATE_OBJECTIVE}))
    crashing.sites = parts["space"].cell(parts["space"].initial).sites.tolist()
    monkeypatch.setattr(sweep_module, "evaluate_spec", crashing)
    lines = []
    summary = run_sweep(evaluate_grid([1, 2, 3]), tmp_path, client=client, log=lines.append)
    assert len(summary["failed"]) == 1 and len(summary["ran"]) == 3
    failure = summary["failed"][0]
    assert failure["error"] == "RuntimeError: last line of the crash"
    assert [line for line in lines if line.startswith("entry")] == [
        f"entry {failure['id']} ({failure['name']}) failed: {failure['error']}"]
    assert entry_files(tmp_path)[failure["id"]]["status"] == "failed"
    assert len(check_catalog_matches_files(tmp_path)) == 2
    monkeypatch.setattr(sweep_module, "evaluate_spec", evaluate)  # the crash fixed: resume runs it only
    summary = run_sweep(evaluate_grid([1, 2, 3]), tmp_path, client=client, resume=True)
    assert summary["ran"] == [failure["id"]] and summary["failed"] == []
    assert len(check_catalog_matches_files(tmp_path)) == 3


def _wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.5)


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)


@pytest.fixture
def outside_cluster(tmp_path):
    """``dask scheduler`` and ``dask worker`` as separate processes on 127.0.0.1; their address."""
    dask = Path(sys.executable).with_name("dask")
    scheduler_file = tmp_path / "scheduler.json"
    common = {"env": ENV, "start_new_session": True, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                   "--scheduler-file", str(scheduler_file)], **common)]
    try:
        _wait_for(scheduler_file.exists, 120, "the scheduler")
        processes.append(subprocess.Popen([str(dask), "worker", "--scheduler-file", str(scheduler_file), "--host",
                                           "127.0.0.1", "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                                          **common))
        yield json.loads(scheduler_file.read_text())["address"]
    finally:
        for process in reversed(processes):
            _stop(process)


def test_the_same_sweep_on_a_separate_scheduler_and_worker(outside_cluster, client, tmp_path):
    assert outside_cluster.startswith("tcp://127.0.0.1:")
    outside = run_sweep(evaluate_grid([1, 2]), tmp_path / "outside", scheduler=outside_cluster)
    inside = run_sweep(evaluate_grid([1, 2]), tmp_path / "inside", client=client)
    assert outside["failed"] == [] and sorted(outside["ran"]) == sorted(inside["ran"])
    a, b = (check_catalog_matches_files(tmp_path / name) for name in ("outside", "inside"))
    for k in a:  # the same entries give the same tensors in another process
        assert np.array_equal(a[k]["elasticity_tensor"], b[k]["elasticity_tensor"])
        assert a[k]["cell"] == b[k]["cell"]


def test_a_killed_sweep_resumes_with_the_missing_entries_only(client, tmp_path):
    config = tmp_path / "sweep.toml"
    # (seed 8 has no spanning shell: its task would fail)
    config.write_text('name = "kill"\n[[grid]]\nkind = "evaluate"\n[grid.cell]\nsites = 2\nmetric = "octahedron"\n'
                      '[grid.vary]\n"cell.seed" = [1, 2, 3, 4, 5, 6, 7, 9]\n')
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "starvoronoi", "sweep", str(config), "--out", str(out),
                                "--workers", "1"], env=ENV, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: len(list((out / "entries").glob("*.json"))) >= 2, 300, "two finished entries")
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        _stop(process)
    before = {p.name: p.read_bytes() for p in (out / "entries").glob("*.json")}
    all_ids = {e["id"] for e in load_sweep(config)["entries"]}
    assert 2 <= len(before) < len(all_ids)
    summary = run_sweep(config, out, client=client, resume=True)
    assert sorted(summary["skipped"]) == sorted(Path(name).stem for name in before)
    assert set(summary["ran"]) == all_ids - set(summary["skipped"]) and summary["failed"] == []
    assert all((out / "entries" / name).read_bytes() == data for name, data in before.items())
    assert set(check_catalog_matches_files(out)) == all_ids


@pytest.mark.parametrize("config, message", [
    ({"entries": []}, "unknown key 'entries'"),
    ({}, "no entries"),
    ({"entry": [{"kind": "optimize"}]}, "entry\\[0\\]: kind must be one of"),
    ({"entry": [{"kind": "evaluate", "cell": {"sites": 0}}]}, "entry\\[0\\]: cell.sites must be from 1"),
    ({"entry": [{"kind": "evaluate", "objective": {"type": "profile"}}]}, "takes the tables .* not 'objective'"),
    ({"entry": [{"kind": "design"}]}, "entry\\[0\\]: objective.type is required"),
    ({"entry": [{"kind": "design", "config": 3}]}, "entry\\[0\\]: config must be the path"),
    ({"entry": [{"kind": "design", "config": "missing.toml"}]}, "entry\\[0\\]: .*missing.toml"),
    ({"grid": [{"kind": "evaluate"}]}, "grid\\[0\\]: a grid needs a \\[grid.vary\\]"),
    ({"grid": [{"kind": "evaluate", "vary": {"seed": [1]}}]}, "vary.'seed' must be"),
    ({"entry": [{"kind": "evaluate", "vary": {"cell.seed": [1]}}]}, "vary belongs in a \\[\\[grid\\]\\]"),
    ({"entry": [{"kind": "evaluate"}, {"kind": "evaluate", "cell": {"seed": 0}}]},
     "entry\\[1\\] is the same entry as entry\\[0\\]"),
])
def test_bad_configurations_are_named(config, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        run_sweep(config, tmp_path)
    assert not (tmp_path / "sweep.json").exists()


def test_an_existing_sweep_needs_resume(client, tmp_path):
    run_sweep(evaluate_grid([1]), tmp_path, client=client)
    with pytest.raises(ValueError, match="already holds a sweep"):
        run_sweep(evaluate_grid([1]), tmp_path, client=client)


def test_the_sample_sweeps_resolve():
    samples = Path(__file__).parents[1] / "sample_files" / "catalog"
    quick, large = (load_sweep(samples / name)["entries"] for name in ("quick.toml", "large.toml"))
    assert len(quick) == 11 and [e["kind"] for e in quick].count("design") == 1
    assert len(large) == 324 and len({e["id"] for e in large}) == 324
    design = next(e for e in large if e["kind"] == "design")
    assert design["config"]["optimizer"]["max_iterations"] == 60 and design["config"]["cell"]["sites"] == 4
