"""Grading run settings: a TOML file (or a dict of the same shape), validated and completed.

Sections and keys (defaults in brackets; lengths in the part's unit unless marked m)::

    name = "fig1"                                # [the file's stem, or "grading"]
    [domain]                                     # exactly one of box / mesh
    box = { lo = [-6, -1, -1], hi = [6, 1, 1] }
    mesh = "../meshes/l_shape.obj"               # relative to the config file; OBJ / PLY / STL
    scale = 1.0                                  # mesh coordinates are multiplied by this [1.0]
    translate = [0, 0, 0]                        # then shifted by this [0, 0, 0]

    [layout]
    kind = "lattice"                             # "lattice" or "random" ["lattice"]
    lattice = "bcc"                              # "sc", "bcc", "fcc" ["bcc"]
    cell_size = 0.5                              # required for lattices
    origin = [0.25, 0.25, 0.25]                  # [0, 0, 0]
    rotation = [0, 0, 0]                         # Euler angles, radians [0, 0, 0]
    jitter = 0.0                                 # x cell_size [0]
    count = 500                                  # random layouts only (required)
    min_separation = 0.05                        # random only [a quarter of the mean spacing]
    clearance = 0.05                             # gap to the boundary [0.1 x cell size / spacing]
    seed = 0                                     # [0]

    [metrics.M1]                                 # one metric spec (starvoronoi.specs.metric) per name
    shape = "icosahedron"                        # a library shape, or mesh = "file.obj"
    radii = { random = [0.4, 1.6] }              # vertex radii x uniform random factors (seeded)
    radii = [...]                                # or explicit vertex radii
    scale = [1, 1, 1]                            # stretch along the metric's axes [none]
    euler = [0, 0, 0]                            # Euler angles applied last, radians
    seed = 1                                     # seed of the random factors [0]
                                                 # (older names, still read and kept in the normalized
                                                 # table: rotation = [...], radius_factors = [lo, hi])

    [field]
    kind = "ranges"                              # "ranges", "points", "planes" or "constant"
    axis = "x"                                   # ranges: "x", "y", "z" or a 3-vector ["x"]
    ranges = [{ metric = "M1", hi = -4.0 }, { metric = "M2", lo = -0.5, hi = 0.5 }, { metric = "M3", lo = 4.0 }]
    points = [{ at = [0, 0, 0], metric = "M1" }] # points
    planes = [{ point = [0, 0, 0], normal = [1, 0, 0], metric = "M1" }]   # planes
    power = 2.0                                  # points / planes [2.0]
    metric = "M1"                                # constant

    [target]                                     # grading by target property (targets.py), instead of
                                                 # [metrics] and [field]: each site gets the catalog design
                                                 # nearest to the target there, blended with a neighbour
    catalog = "../catalog/bcc_ramp.sqlite"       # the catalog file, relative to the config (required)
    property = "E_x"                             # E_hill, E_x, E_y, E_z (Pa), nu_xy ... nu_zy (required)
    kind = "ranges"                              # as in [field], entries carry a value instead of a metric:
    axis = "x"                                   # ranges ["x"]
    ranges = [{ value = 8e6, hi = -5.0 }, { value = 3e7, lo = 5.0 }]
    points = [{ at = [0, 0, 0], value = 1e7 }]   # points; planes = [{ point, normal, value }]; power [2.0]
    value = 1e7                                  # constant
    expression = "1.9e7 + 1.7e6 * x"             # kind = "expression": numbers, x, y, z, numpy functions
    interpolation_steps = 4                      # blend weights in multiples of 1/steps; 0: nearest only [4]
    plot_axis = "x"                              # position axis of target.png [the ranges axis, else x]

    [infill]
    exclusion = "same_metric"                    # "same_metric", "lattice", "none" ["same_metric"; with
                                                 # [target]: "lattice", and "same_metric" is refused]
    skin = false                                 # add the part's boundary to the shell [false]
    formats = ["obj"]                            # any of "obj", "ply", "stl" [["obj"]]

    [stiffness]
    enabled = true                               # [true; with [target]: false, its report measures]
    lattice = "bcc"                              # [the layout's; required for random layouts]
    cell_size = 0.01                             # m [0.01]
    strain = 0.01                                # [0.01]
    direction = [1, 0, 0]                        # [the ranges axis, else x]
    refinement = 0.125                           # x cell_size, or false for the coarse shell [0.125]
    material = { youngs_modulus = 1e9, poisson_ratio = 0.45, thickness = 3e-4 }   # Pa, -, m
    plot_axis = "x"                              # position axis of the plot [the ranges axis, else x]

Every error is a ``ValueError`` naming the offending key (``layout.cell_size``, ``field.ranges[1].metric``).
"""

import copy
from pathlib import Path

from starvoronoi._checks import boolean, choice, existing_file, fail, finite, table, vector
from starvoronoi.specs import MaterialSpec, MetricSpec, read_toml
from starvoronoi.specs.grading import (DEFAULT_INTERPOLATION_STEPS, MAX_INTERPOLATION_STEPS, TARGET_KEYS,
                                       TARGET_PROPERTIES, FieldSpec, LayoutSpec, axis)

from .infill import EXCLUSION_MODES
from .layouts import LATTICE_BASES
from .targets import check_expression

MESH_FORMATS = ("obj", "ply", "stl")

_SECTIONS = ("name", "domain", "layout", "metrics", "field", "target", "infill", "stiffness")


def _axis(value, key):
    direction = axis(value, key)
    return direction if isinstance(direction, str) else list(direction)


def _domain(spec, base):
    table(spec, "domain", ("box", "mesh", "scale", "translate"))
    if ("box" in spec) == ("mesh" in spec):
        fail("domain", "give exactly one of 'box' or 'mesh'")
    out = {}
    if "box" in spec:
        box = table(spec["box"], "domain.box", ("lo", "hi"))
        for corner in ("lo", "hi"):
            if corner not in box:
                fail(f"domain.box.{corner}", "is required")
        lo, hi = vector(box["lo"], "domain.box.lo"), vector(box["hi"], "domain.box.hi")
        if not all(a < b for a, b in zip(lo, hi)):
            fail("domain.box", f"needs lo < hi in every coordinate, got lo={lo}, hi={hi}")
        out["box"] = {"lo": lo, "hi": hi}
    else:
        out["mesh"] = existing_file(spec["mesh"], "domain.mesh", base)
    out["scale"] = finite(spec.get("scale", 1.0), "domain.scale", positive=True)
    out["translate"] = vector(spec.get("translate", [0.0, 0.0, 0.0]), "domain.translate")
    return out


def metric_table(spec, key, base):
    """The normalized ``metrics.NAME`` table of a metric table: its spec (:class:`~starvoronoi.specs.MetricSpec`)
    in this file's names (``rotation``, ``radius_factors``; the form stored in ``result.json``)."""
    metric = MetricSpec.from_dict(spec, key, base=base, old_names=True)
    if metric.euler == "random":
        fail(f"{key}.euler", "must be 3 angles (a named metric is one metric; random rotations are per site)")
    out = {"shape": metric.shape} if metric.mesh is None else {"mesh": metric.mesh}
    if metric.random_radii is not None:
        out["radius_factors"] = list(metric.random_radii)
    if metric.radii is not None:
        out["radii"] = list(metric.radii)
    if metric.scale is not None:
        out["scale"] = list(metric.scale)
    return {**out, "rotation": list(metric.euler), "seed": metric.seed}


def _metric_name(value, key, metrics):
    if value not in metrics:
        fail(key, f"names no metric (defined: {', '.join(sorted(metrics)) or 'none'})")
    return value


def _field(spec, metrics):
    return FieldSpec.from_dict(spec, lambda value, key: _metric_name(value, key, metrics)).to_dict()


def _target(spec, base, layout):
    """The normalized ``target`` table (module notes; the field keys read by :class:`FieldSpec`)."""
    if not isinstance(spec, dict):
        fail("target", "must be a table")
    for key in ("catalog", "property"):
        if key not in spec:
            fail(f"target.{key}", "is required" + (f" (one of {', '.join(TARGET_PROPERTIES)})"
                                                   if key == "property" else " (a catalog file: starvoronoi sweep)"))
    if layout["kind"] != "lattice":
        fail("layout.kind", "grading by target needs a lattice layout (catalog designs are lattice cells)")
    if any(layout["rotation"]):
        fail("layout.rotation", "grading by target needs an unrotated lattice (the catalog's tensors are in the "
                                "cell's axes)")
    out = {"catalog": existing_file(spec["catalog"], "target.catalog", base),
           "property": choice(spec["property"], "target.property", TARGET_PROPERTIES)}
    steps = spec.get("interpolation_steps", DEFAULT_INTERPOLATION_STEPS)
    out["interpolation_steps"] = finite(steps, "target.interpolation_steps", minimum=0, integer=True)
    if out["interpolation_steps"] > MAX_INTERPOLATION_STEPS:
        fail("target.interpolation_steps", f"must be at most {MAX_INTERPOLATION_STEPS}, got {steps!r}")
    field_keys = {k: v for k, v in spec.items() if k not in TARGET_KEYS}
    if spec.get("kind") == "expression":
        unknown = sorted(set(field_keys) - {"kind"})
        if unknown:
            fail(f"target.{unknown[0]}", "does not apply to an expression target")
        check_expression(spec.get("expression"), "target.expression")
        field = {"kind": "expression", "expression": spec["expression"].strip()}
    else:
        if "expression" in spec:
            fail("target.expression", "applies to kind = \"expression\" only")
        field = FieldSpec.from_dict(field_keys, lambda value, key: finite(value, key), "target",
                                    value_key="value").to_dict(value_key="value")
    out.update(field)
    out["plot_axis"] = _axis(spec.get("plot_axis", field.get("axis", "x")), "target.plot_axis")
    return out


def _infill(spec, graded_by_target=False):
    table(spec, "infill", ("exclusion", "skin", "formats"))
    formats = spec.get("formats", ["obj"])
    if not isinstance(formats, list) or not formats:
        fail("infill.formats", f"must be a non-empty list of {', '.join(MESH_FORMATS)}")
    exclusion = choice(spec.get("exclusion", "lattice" if graded_by_target else "same_metric"), "infill.exclusion",
                       EXCLUSION_MODES)
    if graded_by_target and exclusion == "same_metric":
        fail("infill.exclusion", "must be \"lattice\" or \"none\" with [target] (neighbouring sites of one "
                                 "sublattice get slightly different blends, whose walls \"same_metric\" would keep; "
                                 "the catalog's cells drop them)")
    return {
        "exclusion": exclusion,
        "skin": boolean(spec.get("skin", False), "infill.skin"),
        "formats": [choice(f, f"infill.formats[{k}]", MESH_FORMATS) for k, f in enumerate(formats)],
    }


def _stiffness(spec, layout, field, enabled=True):
    table(spec, "stiffness", ("enabled", "lattice", "cell_size", "strain", "direction", "refinement", "material",
                              "plot_axis"))
    default_axis = field.get("axis", "x")
    out = {"enabled": boolean(spec.get("enabled", enabled), "stiffness.enabled")}
    lattice = spec.get("lattice", layout.get("lattice"))
    if lattice is not None:
        out["lattice"] = choice(lattice, "stiffness.lattice", tuple(LATTICE_BASES))
    elif out["enabled"]:
        fail("stiffness.lattice", "is required for a random layout (the periodic cell needs a lattice)")
    out["cell_size"] = finite(spec.get("cell_size", 0.01), "stiffness.cell_size", positive=True)
    out["strain"] = finite(spec.get("strain", 0.01), "stiffness.strain", positive=True)
    out["direction"] = _axis(spec.get("direction", default_axis), "stiffness.direction")
    refinement = spec.get("refinement", 0.125)
    if refinement is False:
        out["refinement"] = False
    else:
        out["refinement"] = finite(refinement, "stiffness.refinement", positive=True)
        if out["refinement"] > 1:
            fail("stiffness.refinement", f"must be at most 1 (x cell_size), got {refinement!r}")
    out["material"] = MaterialSpec.from_dict(spec.get("material", {}), "stiffness.material").to_dict()
    out["plot_axis"] = _axis(spec.get("plot_axis", default_axis), "stiffness.plot_axis")
    return out


def load_config(source):
    """Read and validate a grading configuration.

    Parameters
    ----------
    source : str, Path or dict
        A TOML file, or a dict of the same shape (relative file names then resolve against the current
        directory).

    Returns
    -------
    dict
        The configuration with every default filled in and file names made absolute (module notes);
        itself a valid ``source`` that loads to the same dict.

    Raises
    ------
    ValueError
        Malformed TOML, a missing, unknown or invalid key (the message starts with the key's path).
    FileNotFoundError
        If ``source`` is a path that does not exist.
    """
    if isinstance(source, dict):
        raw, base, stem = copy.deepcopy(source), Path.cwd(), "grading"
    else:
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"config file {str(path)!r} does not exist")
        raw, base, stem = read_toml(path), path.resolve().parent, path.stem
    table(raw, "", _SECTIONS)
    by_target = "target" in raw
    for section in ("domain", "layout") + (() if by_target else ("metrics", "field")):
        if section not in raw:
            fail(section, "section is required (or a [target] instead of [metrics] and [field])"
                 if section in ("metrics", "field") else "section is required")
    if by_target and ("metrics" in raw or "field" in raw):
        fail("field" if "field" in raw else "metrics", "give [metrics] and [field], or [target], not both")
    name = raw.get("name", stem)
    if not isinstance(name, str) or not name:
        fail("name", f"must be a non-empty string, got {name!r}")
    layout = LayoutSpec.from_dict(raw["layout"]).to_dict()
    config = {"name": name, "domain": _domain(raw["domain"], base), "layout": layout}
    if by_target:
        target = _target(raw["target"], base, layout)
        config["target"] = target
        field = {"axis": target["plot_axis"]}
    else:
        if not isinstance(raw["metrics"], dict) or not raw["metrics"]:
            fail("metrics", "must define at least one metric table, e.g. [metrics.M1]")
        config["metrics"] = {key: metric_table(spec, f"metrics.{key}", base) for key, spec in raw["metrics"].items()}
        field = config["field"] = _field(raw["field"], config["metrics"])
    config["infill"] = _infill(raw.get("infill", {}), by_target)
    config["stiffness"] = _stiffness(raw.get("stiffness", {}), layout, field, enabled=not by_target)
    return config


def build_metric(spec):
    """The :class:`Metric` of one validated ``metrics.NAME`` table (:meth:`~starvoronoi.specs.MetricSpec.metric`).

    Radii: the base shape's vertex radii times uniform random factors in ``radius_factors`` (seeded by
    ``seed``; the paper's perturbed icosahedra use [0.4, 1.6]) or the explicit ``radii``; then the
    rotation.
    """
    return MetricSpec.from_dict(spec, base=Path.cwd(), old_names=True).metric()
