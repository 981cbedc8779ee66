"""Design sweeps: many designs or plain cell evaluations as Dask tasks, each result stored as it finishes.

Sweep configuration (TOML)::

    name = "quick"

    [[entry]]                       # one design target or cell, any number of them
    kind = "evaluate"               # "evaluate": homogenize the configured cell as it is
    [entry.cell]                    # the design configuration's [cell], [mesh], [material], [newton] tables
    sites = 2                       # (design/settings.py), with the same defaults and checks
    seed = 3

    [[entry]]
    kind = "design"                 # "design": run the optimization of a design configuration, then
    config = "../design/fig4_l1.toml"   # homogenize its final design; path relative to this file (optional:
    [entry.objective]               # without it, the entry's tables are the whole design configuration)
                                    # any table of the design configuration, merged over the file's
    target_poisson_ratio = -0.5     # (so: the Poisson's ratio target, the profile's target shape, ...)
    [entry.optimizer]
    max_iterations = 5

    [[grid]]                        # an entry (either kind) repeated over the product of [grid.vary]
    kind = "evaluate"
    [grid.vary]                     # "table.key" = [values]
    "cell.seed" = [0, 1, 2, 3]
    "cell.metric" = ["octahedron", "cube"]

Every entry is resolved to its complete, normalized design configuration; its id is a hash of that (and its
kind), so the same entry has the same id in every run and on every machine.

Output ``DIR``::

    sweep.json              the resolved entries (ids, kinds, configurations)
    entries/ID.json         one per finished task: "done" (its catalog record, and a design run's result.json)
                            or "failed" (the error); written atomically as each task finishes
    catalog.sqlite          the catalog (store.py), one row per done entry (unless another one is given)
    summary.json            counts and the failures of the last run (status "stopped" if it was stopped)

Each entry is one task (``run_entry``), run by a ``distributed`` cluster: an embedded ``LocalCluster`` (worker
processes, one thread each, bound to 127.0.0.1) unless a scheduler address is given. A task needs nothing of the
client's file system (a design runs in a temporary directory of its worker; its result comes back with the task),
so any cluster with this package installed on its workers will do. The client writes each result as its task
finishes: a killed sweep loses only the running tasks; ``resume`` runs the entries without a "done" file (the
missing and the failed ones) and skips the rest. A sweep whose progress's ``should_stop()`` (polled as each task
finishes) returns True cancels the unfinished tasks and returns, resumable the same way. A task that raises is
reported (entry id and the error's last line) and recorded as failed, and the sweep goes on.
"""

import copy
import hashlib
import itertools
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from starvoronoi._folder_lock import locked_folder
from starvoronoi.catalog.cells import build_cell, cell_spec, evaluate_spec
from starvoronoi.catalog.store import Catalog
from starvoronoi.design.parameters import Design
from starvoronoi.design.run import code_version, read_json, run_optimization, write_json
from starvoronoi.design.settings import DesignSettings, build, load_config, validate_config
from starvoronoi.specs import read_toml
from starvoronoi.progress import as_progress

KINDS = ("evaluate", "design")
EVALUATE_TABLES = ("cell", "mesh", "material", "newton")
"""The design-configuration tables an ``evaluate`` entry may set."""

EVALUATE_OBJECTIVE = {"type": "auxetic_l1"}
"""The objective an ``evaluate`` entry's configuration is validated with (the design configuration requires one;
an evaluation never uses it, and it is not part of the entry)."""

MAX_ENTRIES = 100_000
"""A safeguard against a grid much larger than meant."""


# ---------------------------------------------------------------------------------------------- configuration

def load_sweep(path):
    """The resolved entries of a sweep TOML file (:func:`resolve_sweep`)."""
    path = Path(path)
    return resolve_sweep(read_toml(path), path.parent)


def resolve_sweep(config, base_dir="."):
    """``{"name", "entries": [{"id", "kind", "name", "config"}, ...]}`` of a sweep configuration (module notes).

    Raises
    ------
    ValueError
        Naming the entry and the problem: an unknown key or kind, a bad design configuration or value, a grid
        without values, a repeated entry, none at all.
    """
    if not isinstance(config, dict):
        raise ValueError(f"a sweep configuration must be a table, got {type(config).__name__}")
    unknown = sorted(set(config) - {"name", "entry", "grid"})
    if unknown:
        raise ValueError(f"sweep: unknown key {unknown[0]!r} (expected name, [[entry]] and [[grid]])")
    name = config.get("name", "sweep")
    if not isinstance(name, str):
        raise ValueError(f"sweep: name must be a string, got {name!r}")
    raw = []
    for section in ("entry", "grid"):
        items = config.get(section, [])
        if not isinstance(items, list) or not all(isinstance(item, dict) for item in items):
            raise ValueError(f"sweep: {section} must be an array of tables ([[{section}]])")
        for k, item in enumerate(items):
            label = f"{section}[{k}]"
            raw.extend((f"{label}{suffix}", entry) for suffix, entry in _expand(label, item, section == "grid"))
    if not raw:
        raise ValueError("sweep: no entries ([[entry]] or [[grid]] tables)")
    if len(raw) > MAX_ENTRIES:
        raise ValueError(f"sweep: {len(raw)} entries, more than {MAX_ENTRIES}")
    entries, seen = [], {}
    for label, item in raw:
        entry = _resolve_entry(label, item, Path(base_dir))
        if entry["id"] in seen:
            raise ValueError(f"sweep: {label} is the same entry as {seen[entry['id']]}")
        seen[entry["id"]] = label
        entries.append(entry)
    return {"name": name, "entries": entries}


def _expand(label, item, is_grid):
    """``(label suffix, entry table)`` of one [[entry]], or of every point of one [[grid]]."""
    if not is_grid:
        if "vary" in item:
            raise ValueError(f"sweep: {label}: vary belongs in a [[grid]], not an [[entry]]")
        return [("", item)]
    vary = item.get("vary")
    if not isinstance(vary, dict) or not vary:
        raise ValueError(f"sweep: {label}: a grid needs a [grid.vary] table of \"table.key\" = [values]")
    keys = list(vary)
    for key in keys:
        if key.count(".") != 1 or not isinstance(vary[key], list) or not vary[key]:
            raise ValueError(f"sweep: {label}: vary.{key!r} must be \"table.key\" = [one or more values]")
    base = {k: v for k, v in item.items() if k != "vary"}
    points = []
    for values in itertools.product(*(vary[k] for k in keys)):
        entry = copy.deepcopy(base)
        for key, value in zip(keys, values):
            table, field = key.split(".")
            entry.setdefault(table, {})
            if not isinstance(entry[table], dict):
                raise ValueError(f"sweep: {label}: {table} must be a table")
            entry[table][field] = value
        points.append((f" ({', '.join(f'{k}={v!r}' for k, v in zip(keys, values))})", entry))
    return points


def _resolve_entry(label, item, base_dir):
    kind = item.get("kind")
    if kind not in KINDS:
        raise ValueError(f"sweep: {label}: kind must be one of {', '.join(map(repr, KINDS))}, got {kind!r}")
    tables = {k: v for k, v in item.items() if k not in ("kind", "name", "config")}
    for table, value in tables.items():
        if not isinstance(value, dict):
            raise ValueError(f"sweep: {label}: {table} must be a table, got {value!r}")
    name = item.get("name", label)
    try:
        if kind == "evaluate":
            config = _evaluate_config(item, tables)
        else:
            config = _design_config(item, tables, base_dir)
    except (ValueError, FileNotFoundError) as error:
        raise ValueError(f"sweep: {label}: {error}") from None
    digest = hashlib.sha256(json.dumps({"kind": kind, "config": config}, sort_keys=True).encode()).hexdigest()
    return {"id": digest[:16], "kind": kind, "name": str(name), "config": config}


def _evaluate_config(item, tables):
    if "config" in item:
        raise ValueError("config (a design file) is for kind = \"design\" entries")
    extra = sorted(set(tables) - set(EVALUATE_TABLES))
    if extra:
        raise ValueError(f"an evaluate entry takes the tables {', '.join(EVALUATE_TABLES)}, not {extra[0]!r}")
    config = validate_config({**copy.deepcopy(tables), "objective": EVALUATE_OBJECTIVE})
    return {table: config[table] for table in EVALUATE_TABLES}


def _design_config(item, tables, base_dir):
    path = item.get("config", "")
    if not isinstance(path, str):
        raise ValueError(f"config must be the path of a design configuration (TOML), got {path!r}")
    config = load_config(base_dir / path) if path else {}
    for table, overrides in tables.items():
        if table == "objective" and "type" in overrides and overrides["type"] != config.get(table, {}).get("type"):
            config["objective"] = {}  # another objective: none of the file's keys apply
        config[table] = {**config.get(table, {}), **overrides}
    return validate_config(config)


# ---------------------------------------------------------------------------------------------- one task

def run_entry(entry):
    """One sweep task: the catalog record of an entry (and, for a design, its run's result). Runs on a worker.

    Raises
    ------
    Exception
        Whatever the evaluation raises; the sweep records the entry as failed.
    """
    start = time.perf_counter()
    config = entry["config"]
    design_result = None
    full = config if entry["kind"] == "design" else {**config, "objective": EVALUATE_OBJECTIVE}
    parts = build(validate_config(full))
    space = parts["space"]
    design = space.initial
    if entry["kind"] == "design":
        with tempfile.TemporaryDirectory(prefix=f"sweep-{entry['id']}-") as run_dir:
            design_result = run_optimization(config, run_dir)
        if design_result["status"] != "finished":
            raise RuntimeError(f"the design run ended {design_result['status']} ({design_result['stop_reason']})")
        final = design_result["parameters"]["final"]
        design = Design(np.array(final["sites"]), np.array(final["euler"]),
                        tuple(np.array(r) for r in final["radii"]))
    spec = cell_spec(space.cell(design), parts["mesh"])
    material = parts["material"]
    evaluation = evaluate_spec(spec, material, parts["newton"])
    record = {
        "id": entry["id"], "kind": "shell", "name": entry["name"], "code_version": code_version(),
        "cell": spec, "parameters": {"source": entry["kind"], "design": design.to_dict(), "config": config},
        "objective": None if design_result is None else {**config["objective"],
                                                         "final": design_result["objective"]["final"]},
        "material": {"youngs_modulus": material.youngs_modulus, "poisson_ratio": material.poisson_ratio,
                     "thickness": material.thickness},
        "E_solid": material.youngs_modulus, "nu_solid": material.poisson_ratio, "thickness": material.thickness,
        "created": time.time(), **evaluation,
    }
    return {"record": record, "design_result": design_result, "seconds": time.perf_counter() - start}


def payload_cell_spec(record):
    """The job-payload cell spec (:class:`~starvoronoi.specs.CellSpec` as a dict: explicit sites, a metric spec
    per site) that rebuilds a sweep's record, for the add-on's cell objects; None for a record without a sweep's
    parameters (a design and its configuration)."""
    parameters = record.get("parameters") or {}
    if "design" not in parameters or "config" not in parameters:
        return None
    config = parameters["config"]
    settings = DesignSettings.read({**config, "objective": config.get("objective", EVALUATE_OBJECTIVE)})
    return settings.cell_spec(build_cell(record["cell"]), parameters["design"]).to_dict()


# ---------------------------------------------------------------------------------------------- the sweep

def one_line(error):
    """The last line of an error's message, with its type: what a report shows of a crashed task."""
    lines = str(error).strip().splitlines() or [""]
    return f"{type(error).__name__}: {lines[-1]}"


def open_client(scheduler=None, workers=None):
    """``(client, cluster)``: a client of the scheduler at ``scheduler``, or of a new ``LocalCluster`` of
    ``workers`` processes (default: one per core) on 127.0.0.1 (``cluster`` None for an outside scheduler)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise ValueError("give --scheduler or --workers, not both (an outside cluster has its own workers)")
        return Client(scheduler, timeout="30s"), None
    n = (os.cpu_count() or 1) if workers is None else workers
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"--workers must be a positive integer, got {workers!r}")
    dashboard = "127.0.0.1:0" if _has_bokeh() else None  # the dashboard needs bokeh
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=dashboard)
    return Client(cluster), cluster


def _has_bokeh():
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def run_sweep(config, out_dir, scheduler=None, workers=None, resume=False, client=None, catalog=None,
              progress=None, log=print):
    """Run (or resume) a sweep (module notes).

    Parameters
    ----------
    config : str or Path or dict
        The sweep TOML file, or a configuration (paths in it relative to the working directory).
    out_dir : str or Path
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``).
    workers : int, optional
        Worker processes of the embedded cluster (default: one per core).
    resume : bool
        Continue the sweep in ``out_dir``; without it, a directory holding one is an error.
    client : distributed.Client, optional
        Use this client (and its cluster) instead.
    catalog : str or Path, optional
        The catalog file (default ``out_dir/catalog.sqlite``); several sweeps may share one.
    progress : starvoronoi.progress.Progress, optional
        Reported at the start and as each task finishes (details ``step``: tasks finished, ``total``: tasks
        of this run; the command line shows a bar, :class:`~starvoronoi.progress.Bar`); its ``should_stop()``
        is polled as each task finishes: True cancels the others and returns (status ``"stopped"``).
    log : callable
        Gets one line per failure and the dashboard address.

    Returns
    -------
    dict
        The summary: ``status`` (``"done"`` or ``"stopped"``), ``entries``, ``ran`` and ``skipped`` (ids),
        ``failed`` (``[{"id", "error"}]``), ``catalog``.
    """
    sweep = load_sweep(config) if isinstance(config, (str, Path)) else resolve_sweep(config)
    out = Path(out_dir)
    with locked_folder(out):
        return _run(sweep, out, scheduler, workers, resume, client, Path(catalog or out / "catalog.sqlite"),
                    as_progress(progress), log)


def _run(sweep, out, scheduler, workers, resume, client, catalog_path, progress, log):
    from distributed import as_completed

    if (out / "sweep.json").exists() and not resume:
        raise ValueError(f"{out} already holds a sweep (sweep.json): resume it or choose another directory")
    entries_dir = out / "entries"
    entries_dir.mkdir(parents=True, exist_ok=True)
    write_json(out / "sweep.json", sweep)
    catalog = Catalog(catalog_path)
    done = {e["id"] for e in sweep["entries"] if _is_done(entries_dir / f"{e['id']}.json")}
    todo = [e for e in sweep["entries"] if e["id"] not in done]
    failed = []
    finished = set()  # ids of the entries whose task finished (done or failed)
    own = client is None
    cluster = None
    if todo and own:
        client, cluster = open_client(scheduler, workers)
    try:
        if todo and (scheduler is not None or _has_bokeh()) and "dashboard" in client.scheduler_info().get(
                "services", {}):  # a local scheduler without bokeh serves no dashboard pages
            log(f"Dask dashboard: {client.dashboard_link}")
        by_key = {}
        futures = []
        for entry in todo:
            future = client.submit(run_entry, entry, key=f"sweep-entry-{entry['id']}", pure=False)
            by_key[future.key] = entry
            futures.append(future)
        progress.report(0.0 if todo else 1.0, f"{len(todo)} entries to run, {len(done)} done before", step=0,
                        total=len(todo))
        for future in as_completed(futures):
            entry = by_key[future.key]
            error = future.exception()
            if error is None:
                _store(entries_dir, catalog, entry, future.result())
            else:
                failure = {"id": entry["id"], "name": entry["name"], "error": one_line(error)}
                failed.append(failure)
                write_json(entries_dir / f"{entry['id']}.json", {"status": "failed", **failure, "entry": entry})
                log(f"entry {entry['id']} ({entry['name']}) failed: {failure['error']}")
            future.release()
            finished.add(entry["id"])
            progress.report(len(finished) / len(todo), f"entry {entry['id']} ({entry['name']}) "
                            f"{'done' if error is None else 'failed'}", step=len(finished), total=len(todo))
            if len(finished) < len(todo) and progress.should_stop():
                client.cancel([f for f in futures if by_key[f.key]["id"] not in finished])
                break
    finally:
        if own and client is not None and todo:
            client.close()
            if cluster is not None:
                cluster.close()
    stopped = len(finished) < len(todo)
    summary = {"status": "stopped" if stopped else "done", "name": sweep["name"], "entries": len(sweep["entries"]),
               "ran": [e["id"] for e in todo if e["id"] in finished], "skipped": sorted(done), "failed": failed,
               "catalog": str(catalog_path)}
    write_json(out / "summary.json", summary)
    return summary


def _is_done(path):
    return path.exists() and read_json(path, "delete it to run this entry again").get("status") == "done"


def _store(entries_dir, catalog, entry, outcome):
    """The catalog row first, then the entry's file: a file saying "done" always has its row."""
    catalog.add(outcome["record"])
    record = {**outcome["record"], "elasticity_tensor": np.asarray(outcome["record"]["elasticity_tensor"]).tolist()}
    write_json(entries_dir / f"{entry['id']}.json",
               {"status": "done", "id": entry["id"], "seconds": outcome["seconds"], "record": record,
                "design_result": outcome["design_result"], "entry": entry})
