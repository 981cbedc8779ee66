"""Grading by target property (issue 25): every site of a lattice layout gets the catalog design whose stiffness or
Poisson's ratio is nearest to a target field's value there, blended with a neighbouring design of the same
topology where that is valid, and the result's pointwise homogenized property is measured against the target.

**Usable designs.** A catalog design can be placed at the sites of a ``lattice`` layout when its cell is that
lattice's conventional cell: as many sites as the basis, in the basis' order, at the basis offsets (times the cell
size, up to a translation), with any metric per sublattice (site ``k`` of the cell -> sublattice ``k``), kind
``shell``, and meshed with ``exclude_self`` as the infill excludes interfaces (``"lattice"`` exclusion drops the
faces between lattice-equivalent sites, which is what ``exclude_self`` drops in the periodic cell; ``"none"``
keeps them). Then a region of sites carrying one design is locally that design's periodic material, whose
homogenized tensor the catalog stores.

**Choice at a target value t.** The nearest design ``A`` (:meth:`Catalog.nearest` among the usable ones). If ``t``
lies strictly between ``A``'s value and that of another design ``B`` of the same topology, the site gets the
vertex-by-vertex blend ``(1 - w) M_A + w M_B`` of each sublattice's metric, with ``w = (t - v_A) / (v_B - v_A)``
rounded to a multiple of ``1 / steps`` (``w <= 1/2``, since ``A`` is the nearer one; the rounding bounds the
number of distinct blends, each of which is homogenized). Same topology, where blending is valid: same lattice,
cell size, mesh settings and material, and the same face arrays in every sublattice (so vertex-by-vertex
blending is defined); ``B`` is the design of that topology nearest to ``t`` on the other side. A blend whose metric
is not star-shaped, no such ``B`` (``t`` beyond the topology's range), or ``steps = 0`` leave the site with ``A``.

**Honest stiffness.** A blend's stiffness is *not* the blend of the stiffnesses (paper Fig. 1: blending metrics
linearly does not grade stiffness linearly). The linear interpolation ``(1 - w) v_A + w v_B`` is reported as the
*predicted* value only; the *measured* value of each distinct blend is the property of its own periodic cell's
homogenized tensor (the catalog design's coarse shell, linear tensor path: :func:`catalog.cells.evaluate_spec`),
and that of a catalog design is its stored tensor (the same computation). The RMS deviation is the measured
value's against the target, over the sites.

**Properties** (:data:`~starvoronoi.specs.grading.TARGET_PROPERTIES`, of the tensor ``C`` in Pa): ``E_hill``
(Hill-average Young's modulus), ``E_x``, ``E_y``, ``E_z`` (directional Young's modulus ``1 / S_ii``, ``S = C^-1``)
and the axis Poisson's ratios ``nu_xy`` ... (``- strain_j / strain_i`` under uniaxial stress along ``i``).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from starvoronoi.catalog.cells import build_cell, cell_spec, evaluate_spec, mesh_settings
from starvoronoi.catalog.properties import hill_moduli, youngs_from_moduli
from starvoronoi.geometry.metric import Metric
from starvoronoi.mechanics import Material, NewtonOptions
from starvoronoi.mechanics.tensors import poisson_ratio
from starvoronoi.periodic import UnitCell
from starvoronoi.specs.grading import TARGET_PROPERTIES

from .fields import axis_direction, plane_weights, point_weights, range_weights, ranges_array, unit_normals
from .layouts import LATTICE_BASES

UNITS = {name: ("Pa" if name.startswith("E") else "") for name in TARGET_PROPERTIES}
LATTICE_TOLERANCE = 1e-9
"""How far (x cell size) a catalog cell's site may be from the lattice basis offset and still count as it."""


def tensor_property(C, name):
    """Property ``name`` (:data:`TARGET_PROPERTIES`) of an elasticity tensor ``C (6, 6)``."""
    C = np.asarray(C, dtype=float)
    if name == "E_hill":
        return float(youngs_from_moduli(*hill_moduli(C)))
    axes = dict(zip("xyz", np.eye(3)))
    if name.startswith("E_"):
        i = "xyz".index(name[2])
        return float(1.0 / np.linalg.inv(C)[i, i])
    return float(poisson_ratio(C, axes[name[3]], axes[name[4]]))


# ---------------------------------------------------------------------------------------------- designs

@dataclass(frozen=True)
class Design:
    """A usable catalog design (module notes): its record, property value and one metric per sublattice."""

    record: dict
    value: float
    metrics: tuple
    topology: bytes

    @property
    def id(self):
        return self.record["id"]


def _lattice_metrics(record, lattice, exclude_self):
    """The per-sublattice metrics of a record usable on ``lattice`` (module notes), else None."""
    cell = record["cell"]
    basis = LATTICE_BASES[lattice]
    sites = np.asarray(cell["sites"], dtype=float)
    if record["kind"] != "shell" or sites.shape != basis.shape or cell["mesh"]["exclude_self"] != exclude_self:
        return None
    offsets = (sites - sites[0]) / cell["size"] - basis
    if np.max(np.abs(offsets - np.round(offsets))) > LATTICE_TOLERANCE:
        return None
    return tuple(Metric(np.array(m["vertices"], dtype=float), np.array(m["faces"], dtype=np.int64))
                 for m in cell["metrics"])


def _topology(record, metrics, lattice):
    """Bytes equal for designs that may be blended (module notes)."""
    cell = record["cell"]
    same = repr((lattice, cell["size"], sorted(cell["mesh"].items()), sorted(record["material"].items())))
    return same.encode() + b"".join(b"|" + m.faces.tobytes() for m in metrics)


def usable_designs(records, lattice, exclude_self, name):
    """The :class:`Design` of every record usable on ``lattice`` (module notes), valued by property ``name``."""
    designs = []
    for record in records:
        metrics = _lattice_metrics(record, lattice, exclude_self)
        if metrics is not None:
            designs.append(Design(record, tensor_property(record["elasticity_tensor"], name), metrics,
                                  _topology(record, metrics, lattice)))
    return designs


def check_range(values, points, designs, name, catalog_path):
    """Raise ``ValueError`` if a target value lies outside the designs' range (naming where, and by how much)."""
    lo, hi = min(d.value for d in designs), max(d.value for d in designs)
    unit = f" {UNITS[name]}" if UNITS[name] else ""
    for index, bound, word in ((int(np.argmin(values)), lo, "below the smallest"),
                               (int(np.argmax(values)), hi, "above the largest")):
        excess = values[index] - bound
        if (excess < 0) if word.startswith("below") else (excess > 0):
            raise ValueError(
                f"target: {name} = {values[index]:.6g}{unit} at {np.round(points[index], 6).tolist()} is {word} "
                f"{name} of the catalog's usable designs ({bound:.6g}{unit}, {catalog_path}) by "
                f"{abs(excess):.3g}{unit} ({abs(excess) / (hi - lo) if hi > lo else np.inf:.1%} of the "
                f"catalog's range {lo:.6g} .. {hi:.6g}{unit})")


# ---------------------------------------------------------------------------------------------- choices

@dataclass(frozen=True)
class Choice:
    """What the sites of one target value get: design ``a`` alone (``b`` None) or the blend
    ``(1 - weight) a + weight b``; ``predicted``: the linear interpolation of their values; ``note``: why not a
    blend (empty for a blend)."""

    a: Design
    b: Design | None
    weight: float
    predicted: float
    note: str

    def key(self):
        return (self.a.id, None if self.b is None else self.b.id, self.weight)


def blend(a, b, weight):
    """The per-sublattice metrics ``(1 - weight) a + weight b`` (raises ``ValueError`` if not star-shaped)."""
    return tuple(Metric((1.0 - weight) * ma.vertices + weight * mb.vertices, ma.faces)
                 for ma, mb in zip(a.metrics, b.metrics))


def choose(target, designs, nearest, steps):
    """The :class:`Choice` for one target value (module notes); ``nearest(value)``: the nearest design's record."""
    by_id = {d.id: d for d in designs}
    a = by_id[nearest(target)["id"]]
    if a.value == target or steps == 0:
        return Choice(a, None, 0.0, a.value, "exact" if a.value == target else "interpolation off")
    side = np.sign(target - a.value)
    beyond = [d for d in designs if d.topology == a.topology and np.sign(d.value - target) == side]
    if not beyond:
        return Choice(a, None, 0.0, a.value, "no design of its topology on the other side")
    b = min(beyond, key=lambda d: abs(d.value - target))
    weight = round((target - a.value) / (b.value - a.value) * steps) / steps
    if weight == 0.0:
        return Choice(a, None, 0.0, a.value, f"blend weight below 1/{2 * steps}")
    try:
        blend(a, b, weight)
    except ValueError:
        return Choice(a, None, 0.0, a.value, "the blend is not star-shaped")
    if weight == 0.5 and b.id < a.id:  # the same blend from either end: one key, measured once
        a, b = b, a
    return Choice(a, b, weight, (1.0 - weight) * a.value + weight * b.value, "")


def site_metrics(choices, choice_of_site, sublattice):
    """One metric per site: its choice's metric of the site's sublattice (blends built once per choice)."""
    metrics = [c.a.metrics if c.b is None else blend(c.a, c.b, c.weight) for c in choices]
    return [metrics[c][s] for c, s in zip(choice_of_site, sublattice)]


def measure(choice, name):
    """``(value, tensor)``: the property of a choice's periodic cell (module notes): a design's stored tensor, or a
    blend's homogenized now."""
    if choice.b is None:
        C = np.asarray(choice.a.record["elasticity_tensor"], dtype=float)
        return tensor_property(C, name), C
    record = choice.a.record
    cell = build_cell(record["cell"])
    blended = UnitCell(cell.sites, list(blend(choice.a, choice.b, choice.weight)), cell.size)
    material = Material(**record["material"])
    spec = cell_spec(blended, mesh_settings(record["cell"]))
    C = np.asarray(evaluate_spec(spec, material, NewtonOptions())["elasticity_tensor"], dtype=float)
    return tensor_property(C, name), C


def spacing_bound(values, designs):
    """Per value, half the gap between the designs' values around it: what the nearest design alone can be off by
    (no more; a blend's prediction by ``1 / (2 steps)`` of that gap)."""
    levels = np.unique([d.value for d in designs])
    upper = np.clip(np.searchsorted(levels, values), 1, len(levels) - 1) if len(levels) > 1 else None
    if upper is None:
        return np.zeros(len(values))
    return 0.5 * (levels[upper] - levels[upper - 1])


def report(name, choices, measured, choice_of_site, targets, designs):
    """The ``result.json`` ``target`` record: per choice, and the deviations over the sites."""
    achieved = np.array([measured[c][0] for c in choice_of_site])
    predicted = np.array([choices[c].predicted for c in choice_of_site])
    deviation = achieved - targets
    rms = float(np.sqrt(np.mean(deviation ** 2)))
    return {
        "property": name, "unit": UNITS[name], "usable_designs": len(designs),
        "rms_deviation": rms, "rms_relative": rms / float(np.sqrt(np.mean(targets ** 2))),
        "max_deviation": float(np.max(np.abs(deviation))),
        "rms_predicted_deviation": float(np.sqrt(np.mean((predicted - targets) ** 2))),
        "rms_spacing_bound": float(np.sqrt(np.mean(spacing_bound(targets, designs) ** 2))),
        "choices": [{"design": c.a.id, "design_name": c.a.record["name"], "design_value": c.a.value,
                     "blend_with": None if c.b is None else c.b.id,
                     "blend_value": None if c.b is None else c.b.value, "weight": c.weight,
                     "predicted": c.predicted, "measured": measured[k][0], "note": c.note,
                     "sites": int(np.sum(choice_of_site == k))} for k, c in enumerate(choices)],
    }


def plot_target(path, coordinate, targets, predicted, achieved, name, axis_label, title):
    """Save the target-against-result plot: per site along the axis, the target, the measured pointwise property
    and the blends' linear prediction (PNG, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = np.argsort(coordinate, kind="stable")
    unit = f" ({UNITS[name]})" if UNITS[name] else ""
    figure, ax = plt.subplots(figsize=(7.0, 4.0), constrained_layout=True)
    ax.plot(coordinate[order], targets[order], "-", color="0.3", lw=1.5, label="target")
    ax.plot(coordinate[order], predicted[order], ".", color="tab:blue", ms=4, label="predicted (linear in the blend)")
    ax.plot(coordinate[order], achieved[order], "x", color="tab:red", ms=5,
            label="measured (homogenized cell at the site)")
    rms = np.sqrt(np.mean((achieved - targets) ** 2))
    ax.set_xlabel(axis_label)
    ax.set_ylabel(f"{name}{unit}")
    ax.set_title(f"{title}: RMS deviation {rms:.3g}{unit} ({rms / np.sqrt(np.mean(targets ** 2)):.2%})")
    ax.legend(fontsize=8)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return str(Path(path).resolve())


# ---------------------------------------------------------------------------------------------- the field

EXPRESSION_NAMES = {"x", "y", "z"}
EXPRESSION_FUNCTIONS = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log, "sqrt": np.sqrt,
                        "abs": np.abs, "tanh": np.tanh, "minimum": np.minimum, "maximum": np.maximum,
                        "clip": np.clip, "where": np.where}
EXPRESSION_CONSTANTS = {"pi": np.pi, "e": np.e}


def check_expression(text, path):
    """The parsed expression of a target field (``kind = "expression"``): arithmetic of numbers, the coordinates
    ``x``, ``y``, ``z``, :data:`EXPRESSION_CONSTANTS`, comparisons and calls of :data:`EXPRESSION_FUNCTIONS`;
    anything else (attributes, other names) is refused, so evaluating it runs no other code."""
    import ast

    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{path}: must be an expression in x, y, z, e.g. \"1e7 + 2e6 * x\"")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ValueError(f"{path}: {text!r} is not an expression ({error.msg})") from None
    allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Compare, ast.Call, ast.Name, ast.Load, ast.Constant,
               ast.operator, ast.unaryop, ast.cmpop)
    for node in ast.walk(tree):
        if not isinstance(node, allowed) or (isinstance(node, ast.Constant)
                                             and not isinstance(node.value, (int, float))):
            raise ValueError(f"{path}: {ast.unparse(node) if hasattr(node, 'lineno') else text!r} is not allowed "
                             "(numbers, x, y, z, pi, e, + - * / ** and the functions "
                             f"{', '.join(sorted(EXPRESSION_FUNCTIONS))})")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in
                                               EXPRESSION_FUNCTIONS and not node.keywords):
            raise ValueError(f"{path}: only the functions {', '.join(sorted(EXPRESSION_FUNCTIONS))} may be called, "
                             f"got {ast.unparse(node.func)!r}")
        if isinstance(node, ast.Name) and node.id not in (EXPRESSION_NAMES | set(EXPRESSION_FUNCTIONS)
                                                          | set(EXPRESSION_CONSTANTS)):
            raise ValueError(f"{path}: unknown name {node.id!r} (the coordinates are x, y, z)")
    return compile(tree, "<target expression>", "eval")


def expression_values(text, points, path="target.expression"):
    """The expression's value at each point (``(n,)``), checked finite."""
    code = check_expression(text, path)
    x, y, z = np.asarray(points, dtype=float).T
    with np.errstate(all="ignore"):
        values = eval(code, {"__builtins__": {}},  # noqa: S307 - checked above: only arithmetic and numpy functions
                      {**EXPRESSION_FUNCTIONS, **EXPRESSION_CONSTANTS, "x": x, "y": y, "z": z})
    values = np.broadcast_to(np.asarray(values, dtype=float), x.shape).copy()
    if not np.all(np.isfinite(values)):
        i = int(np.flatnonzero(~np.isfinite(values))[0])
        raise ValueError(f"{path}: {text!r} is {values[i]} at {np.round(points[i], 6).tolist()}")
    return values


def target_values(spec, points):
    """The target property at each point (``(n,)``) of a validated ``target`` table: its ranges, control points or
    planes weighted as the metric fields weight metrics (:mod:`.fields`), a constant, or an expression."""
    kind = spec["kind"]
    if kind == "expression":
        return expression_values(spec["expression"], points)
    points = np.asarray(points, dtype=float)
    if kind == "constant":
        return np.full(len(points), float(spec["value"]))
    entries = spec[kind]
    values = np.array([e["value"] for e in entries], dtype=float)
    if kind == "ranges":
        ranges = ranges_array([[e.get("lo", -np.inf), e.get("hi", np.inf)] for e in entries], len(entries))
        weights = range_weights(points @ axis_direction(spec["axis"]), ranges)
    elif kind == "points":
        weights = point_weights(points, np.array([e["at"] for e in entries], dtype=float), spec["power"])
    else:
        weights = plane_weights(points, np.array([e["point"] for e in entries], dtype=float),
                                unit_normals([e["normal"] for e in entries], len(entries)), spec["power"])
    return weights @ values


# ---------------------------------------------------------------------------------------------- a run

@dataclass
class TargetGrading:
    """A target grading's choices for a layout: ``targets (n,)`` per site, ``choice_of_site (n,)`` into
    ``choices``, the per-site metrics, and (after :func:`measure_target`) ``measured[k] = (value, tensor)``."""

    spec: dict
    designs: list
    targets: np.ndarray
    choices: list
    choice_of_site: np.ndarray
    site_metrics: list
    coordinate: np.ndarray
    measured: list


def _catalog_designs(spec, lattice, exclusion):
    """``(catalog, usable designs)``; ``ValueError`` naming ``target.catalog`` if it has none."""
    from starvoronoi.catalog.store import Catalog

    catalog = Catalog(spec["catalog"])
    records = catalog.records()
    if not records:
        raise ValueError(f"target.catalog: {spec['catalog']} is empty (no designs; fill it with starvoronoi sweep)")
    exclude_self = exclusion != "none"
    designs = usable_designs(records, lattice, exclude_self, spec["property"])
    if not designs:
        raise ValueError(f"target.catalog: none of the {len(records)} designs of {spec['catalog']} is a {lattice} "
                         f"lattice cell (kind shell, exclude_self = {str(exclude_self).lower()}) that a {lattice} "
                         "layout can carry")
    return catalog, designs


def choose_for_target(spec, layout, exclusion):
    """The :class:`TargetGrading` of a validated ``target`` table for a lattice layout (module notes).

    Raises
    ------
    ValueError
        Naming the key: an empty catalog or one without usable designs (``target.catalog``), a target outside the
        designs' range (by how much), a bad expression value.
    """
    catalog, designs = _catalog_designs(spec, layout.lattice, exclusion)
    name = spec["property"]
    targets = target_values(spec, layout.sites)
    check_range(targets, layout.sites, designs, name, spec["catalog"])
    among = [{**d.record, name: d.value} for d in designs]

    def nearest(value):
        return catalog.nearest({name: value}, among=among)

    levels, choice_of_site = np.unique(targets, return_inverse=True)
    by_key, choices, index = {}, [], []
    for value in levels:
        choice = choose(float(value), designs, nearest, spec["interpolation_steps"])
        index.append(by_key.setdefault(choice.key(), len(choices)))
        if index[-1] == len(choices):
            choices.append(choice)
    choice_of_site = np.asarray(index, dtype=np.int64)[choice_of_site.ravel()]
    axis = np.eye(3)["xyz".index(spec["plot_axis"])] if isinstance(spec["plot_axis"], str) \
        else np.array(spec["plot_axis"], dtype=float) / np.linalg.norm(spec["plot_axis"])
    return TargetGrading(spec, designs, targets, choices, choice_of_site,
                         site_metrics(choices, choice_of_site, layout.sublattice), layout.sites @ axis, [])


def measure_target(target):
    """Measure each choice (:func:`measure`), yielding its index after each."""
    name = target.spec["property"]
    target.measured = []
    for k, choice in enumerate(target.choices):
        target.measured.append(measure(choice, name))
        yield k


def target_site_arrays(target):
    """Per-site arrays for ``sites.npz``: ``target``, ``target_choice``, ``target_predicted``, ``target_measured``."""
    return {"target": target.targets, "target_choice": target.choice_of_site,
            "target_predicted": np.array([target.choices[c].predicted for c in target.choice_of_site]),
            "target_measured": np.array([target.measured[c][0] for c in target.choice_of_site])}


def write_target_report(target, cfg, infill, out):
    """``(result.json's "target" record, path of target.png)`` of a measured target grading."""
    name = target.spec["property"]
    summary = report(name, target.choices, target.measured, target.choice_of_site, target.targets, target.designs)
    arrays = target_site_arrays(target)
    axis = target.spec["plot_axis"]
    path = plot_target(out / "target.png", target.coordinate, target.targets, arrays["target_predicted"],
                       arrays["target_measured"], name, axis if isinstance(axis, str) else "along the plot axis",
                       cfg["name"])
    return summary, path
