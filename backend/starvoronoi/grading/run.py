"""A whole grading run from a configuration: layout, metric field, infill, meshes, stiffness, plot.

``run_grading(config, out_dir)`` writes into ``out_dir``:

- ``cells.<fmt>`` — every cell's closed surface, one labelled part per cell (:meth:`Diagram.save`);
- ``shell.<fmt>`` — the kept interfaces (plus the part's skin if ``infill.skin``), labelled by cell;
- ``sites.npz`` — ``sites``, ``sublattice``, ``metric_index``, ``metric_vertices (K, V, 3)``,
  ``metric_faces``, and per site ``energy`` (J) and ``youngs_modulus`` (Pa) (NaN until computed);
- ``stiffness_cache.json`` — the stiffness of each distinct metric, written as each is computed, so a
  rerun with the same settings into the same directory resumes instead of recomputing;
- ``stiffness.png`` — ``U`` and ``E(d)`` against position (paper Fig. 1's plot);
- with a ``[target]`` (:mod:`.targets`): ``target.png`` — the target property, the measured pointwise property
  and the blends' linear prediction against position; ``sites.npz`` also holds ``target``, ``target_choice``,
  ``target_predicted``, ``target_measured``; ``result.json`` a ``target`` record (RMS deviation, choices);
- ``result.json`` — the summary that :func:`run_grading` returns.
"""

import json
import time
from pathlib import Path

import numpy as np

from starvoronoi.geometry.domain import Box, Domain
from starvoronoi.io import read_mesh
from starvoronoi.mechanics import Material
from starvoronoi.progress import as_progress

from .settings import build_metric, load_config
from .fields import AXES, AxisRanges, ControlPlanes, ControlPoints, as_site_metrics
from .infill import distinct_metrics, graded_infill
from .layouts import lattice_layout, random_layout
from .stiffness import StiffnessCache, StiffnessSettings, plot_stiffness
from .targets import choose_for_target, measure_target, target_site_arrays, write_target_report


def _prefixed(key, build, *args):
    """``build(*args)``, with any ``ValueError`` prefixed by the config key it comes from."""
    try:
        return build(*args)
    except ValueError as error:
        raise ValueError(f"{key}: {error}") from None


def build_domain(spec):
    """The part of a validated ``domain`` table: a :class:`Box` or a :class:`Domain` from a mesh file."""
    scale, shift = spec["scale"], np.array(spec["translate"])
    if "box" in spec:
        return _prefixed("domain.box", Box, np.array(spec["box"]["lo"]) * scale + shift,
                         np.array(spec["box"]["hi"]) * scale + shift)
    vertices, faces = _prefixed("domain.mesh", read_mesh, spec["mesh"])
    return _prefixed("domain.mesh", Domain, vertices * scale + shift, faces)


def build_layout(spec, domain):
    """The :class:`~.layouts.SiteLayout` of a validated ``layout`` table."""
    if spec["kind"] == "lattice":
        return _prefixed("layout", lattice_layout, domain, spec["lattice"], spec["cell_size"], spec["origin"],
                         spec["rotation"], spec["jitter"], spec["seed"], spec.get("clearance"))
    return _prefixed("layout", random_layout, domain, spec["count"], spec["seed"], spec.get("min_separation"),
                     spec.get("clearance"))


def build_field(spec, metrics):
    """The metric field of a validated ``field`` table, from the metrics by name."""
    kind = spec["kind"]
    if kind == "constant":
        return metrics[spec["metric"]]
    entries = spec[kind]
    chosen = [metrics[e["metric"]] for e in entries]
    if kind == "ranges":
        ranges = [[e.get("lo", -np.inf), e.get("hi", np.inf)] for e in entries]
        return _prefixed("field", AxisRanges, chosen, ranges, spec["axis"])
    if kind == "points":
        return _prefixed("field", ControlPoints, [e["at"] for e in entries], chosen, spec["power"])
    return _prefixed("field", ControlPlanes, [e["point"] for e in entries], [e["normal"] for e in entries],
                     chosen, spec["power"])


def _unit(axis):
    vector = np.eye(3)[AXES[axis]] if isinstance(axis, str) else np.array(axis, dtype=float)
    return vector / np.linalg.norm(vector)


def build_stiffness_settings(spec, layout, exclusion):
    """The :class:`~.stiffness.StiffnessSettings` of a validated ``stiffness`` table; the periodic cell
    excludes self-interfaces unless the infill's ``exclusion`` is ``"none"``."""
    return _prefixed("stiffness", StiffnessSettings, spec["lattice"], spec["cell_size"], spec["strain"],
                     tuple(_unit(spec["direction"])), tuple(layout.rotation.ravel()), Material(**spec["material"]),
                     spec["refinement"] or None, exclusion != "none")


def _write_json(path, data):
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(data, indent=1, default=float, allow_nan=False))
    temporary.replace(path)


def _site_arrays(infill, energies, moduli):
    arrays = {"sites": infill.sites, "sublattice": infill.layout.sublattice, "metric_index": infill.metric_index,
              "energy": energies[infill.metric_index], "youngs_modulus": moduli[infill.metric_index]}
    if all(np.array_equal(m.faces, infill.distinct[0].faces) for m in infill.distinct):
        arrays["metric_vertices"] = np.stack([m.vertices for m in infill.distinct])
        arrays["metric_faces"] = infill.distinct[0].faces
    return arrays


def _write_meshes(infill, shell, formats, out):
    """Write ``cells.<fmt>`` and ``shell.<fmt>`` for every format; ``{"cells_obj": path, ...}``."""
    files = {}
    for fmt in formats:
        for name, save in (("cells", infill.save_cells), ("shell", shell.save)):
            path = out / f"{name}.{fmt}"
            save(path)
            files[f"{name}_{fmt}"] = str(path.resolve())
    return files


def _finite_or_none(value):
    """JSON has no NaN: a failed value is null."""
    return float(value) if np.isfinite(value) else None


def _stiffness_entry(k, result, positions):
    """The ``result.json`` record of distinct metric ``k`` carried by sites at ``positions`` (plot axis)."""
    return {"metric": k, "sites": int(positions.size), "position_min": float(positions.min()),
            "position_max": float(positions.max()), "energy": _finite_or_none(result.energy),
            "youngs_modulus": _finite_or_none(result.youngs_modulus), "converged": result.converged,
            "shell_triangles": result.n_triangles, "seconds": result.seconds, "message": result.message}


def _plot(path, cfg, field, axis, coordinate, energies, moduli, settings):
    """Save the stiffness plot (Eq. 20's ranges shaded when the plot runs along the field's axis)."""
    plot_axis = cfg["stiffness"]["plot_axis"]
    along_field = isinstance(field, AxisRanges) and np.allclose(field.direction, axis)
    plot_stiffness(coordinate, energies, moduli, path,
                   ranges=field.ranges if along_field else None,
                   range_labels=[e["metric"] for e in cfg["field"]["ranges"]] if along_field else None,
                   axis_label=plot_axis if isinstance(plot_axis, str) else "along the plot axis",
                   title=f"{cfg['name']}: U and E(d) at strain {settings.strain:g} along "
                         f"{np.round(settings.direction, 3).tolist()}")
    return str(path.resolve())


def run_grading(config, out_dir, progress=None):
    """Run a grading configuration and write its results (module notes).

    Parameters
    ----------
    config : dict, str or Path
        A configuration (:func:`~.settings.load_config`) or a TOML file.
    out_dir : str or Path
        Output directory (created if needed).
    progress : starvoronoi.progress.Progress, optional
        Reported after each step (fraction ``step / total``, details ``step`` from 0 to ``total``); its
        ``should_stop()`` is polled between steps: True stops the run, which writes what it has
        (``result.json`` with status ``"stopped"``; a rerun reuses the stiffness computed so far) and returns.

    Returns
    -------
    dict
        ``status`` (``"done"`` or ``"stopped"``), ``name``, ``out_dir``, ``counts`` (sites, distinct
        metrics, diagram vertices, interface / excluded / boundary triangles, shell vertices and
        triangles), ``files`` (name -> absolute path of every file written), ``timings`` (s),
        ``stiffness`` (one entry per distinct metric), ``config`` (the validated configuration). The same
        dict is written to ``result.json``.

    Raises
    ------
    ValueError
        An invalid configuration or input (the message names the key).
    """
    cfg = load_config(config)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    progress = as_progress(progress)

    def report(step, total, message):
        progress.report(step / total, message, step=step, total=total)

    stop = progress.should_stop
    timings, files = {}, {}
    summary = {"status": "stopped", "name": cfg["name"], "out_dir": str(out.resolve()), "counts": {},
               "files": files, "timings": timings, "stiffness": [], "config": cfg}

    def finish(status):
        summary["status"] = status
        files["result"] = str((out / "result.json").resolve())
        _write_json(out / "result.json", summary)
        return summary

    start = time.perf_counter()
    domain = build_domain(cfg["domain"])
    layout = build_layout(cfg["layout"], domain)
    stiffness = cfg["stiffness"]
    settings = build_stiffness_settings(stiffness, layout, cfg["infill"]["exclusion"]) if stiffness["enabled"] else None
    if "target" in cfg:
        field = None
        target = choose_for_target(cfg["target"], layout, cfg["infill"]["exclusion"])
        site_metrics = target.site_metrics
    else:
        metrics = {name: _prefixed(f"metrics.{name}", build_metric, spec) for name, spec in cfg["metrics"].items()}
        field = build_field(cfg["field"], metrics)
        target = None
        site_metrics = as_site_metrics(field, layout.sites)
    timings["setup"] = time.perf_counter() - start

    n_distinct = len(distinct_metrics(site_metrics)[1])
    # Steps: 0 set up, 1 diagram, 2 meshes, then one per blend measured for a target and its plot, then one per
    # distinct metric's stiffness and the plot.
    n_target = len(target.choices) + 1 if target else 0
    total = 2 + n_target + (n_distinct + 1 if settings else 0)
    report(0, total, f"{len(layout)} sites, {n_distinct} distinct metrics")
    if stop():
        return finish("stopped")

    start = time.perf_counter()
    infill = graded_infill(domain, layout, site_metrics, cfg["infill"]["exclusion"])
    timings["diagram"] = time.perf_counter() - start
    d = infill.diagram
    summary["counts"] = {"sites": len(layout), "distinct_metrics": len(infill.distinct),
                         "diagram_vertices": len(d.vertices), "interface_triangles": len(d.interfaces),
                         "excluded_triangles": int(infill.excluded.sum()), "boundary_triangles": len(d.boundary)}
    report(1, total, f"diagram: {len(d.vertices)} vertices, {len(d.interfaces)} interface triangles")
    if stop():
        return finish("stopped")

    start = time.perf_counter()
    shell = infill.shell(skin=cfg["infill"]["skin"])
    summary["counts"].update(shell_vertices=len(shell.vertices), shell_triangles=len(shell.triangles))
    files.update(_write_meshes(infill, shell, cfg["infill"]["formats"], out))
    energies = np.full(len(infill.distinct), np.nan)
    moduli = np.full(len(infill.distinct), np.nan)
    np.savez(out / "sites.npz", **_site_arrays(infill, energies, moduli))
    files["sites"] = str((out / "sites.npz").resolve())
    timings["meshes"] = time.perf_counter() - start
    report(2, total, f"shell: {len(shell.triangles)} triangles ({int(infill.excluded.sum())} excluded)")
    if stop():
        return finish("stopped")
    if target is not None:
        start = time.perf_counter()
        for k in measure_target(target):
            report(3 + k, total, f"target: design {k + 1}/{len(target.choices)} measured")
            if stop():
                timings["target"] = time.perf_counter() - start
                return finish("stopped")
        summary["target"], files["target_plot"] = write_target_report(target, cfg, infill, out)
        np.savez(out / "sites.npz", **_site_arrays(infill, energies, moduli), **target_site_arrays(target))
        timings["target"] = time.perf_counter() - start
        report(3 + n_target - 1, total, f"target: RMS deviation {summary['target']['rms_deviation']:.4g}")
    if stop() or settings is None:
        return finish("stopped" if settings is not None else "done")

    start = time.perf_counter()
    cache = StiffnessCache(out / "stiffness_cache.json")
    files["stiffness_cache"] = str(cache.path.resolve())
    axis = _unit(stiffness["plot_axis"])
    coordinate = infill.sites @ axis
    for k, metric in enumerate(infill.distinct):
        result = cache.get(metric, settings)
        energies[k], moduli[k] = result.energy, result.youngs_modulus
        summary["stiffness"].append(_stiffness_entry(k, result, coordinate[infill.metric_index == k]))
        report(3 + n_target + k, total, f"stiffness {k + 1}/{len(infill.distinct)}: U = {result.energy:.4g} J")
        if stop():
            timings["stiffness"] = time.perf_counter() - start
            return finish("stopped")
    timings["stiffness"] = time.perf_counter() - start
    np.savez(out / "sites.npz", **_site_arrays(infill, energies, moduli),
             **(target_site_arrays(target) if target else {}))
    files["plot"] = _plot(out / "stiffness.png", cfg, field, axis, coordinate, energies[infill.metric_index],
                          moduli[infill.metric_index], settings)
    summary["counts"]["stiffness_failures"] = int(np.sum(~np.isfinite(energies)))
    report(total, total, "done")
    return finish("done")
