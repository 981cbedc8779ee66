"""The JSON schema of the job payloads' specs (metric, cell, material, layout, a grading target), generated from
the spec layer's own key lists, choices and defaults, so that a client (the Blender add-on) cannot drift from what
the backend reads.

The add-on bundles the schema as ``addon/payload_schema.py`` (a module: the add-on's package holds only
modules); ``tests/test_specs.py`` checks that it equals :func:`json_schema`. After changing a spec, rewrite it::

    python -m starvoronoi.specs addon/payload_schema.py
"""

import json
from dataclasses import fields

from .cell import CELL_KEYS, LATTICES, CellSpec, MeshSpec
from .grading import (AXIS_NAMES, ENTRY_KEYS, FIELD_KEYS, LAYOUT_KEYS, LAYOUT_KINDS, LAYOUT_LATTICES,
                      MAX_INTERPOLATION_STEPS, DEFAULT_INTERPOLATION_STEPS, TARGET_KEYS, TARGET_KINDS,
                      TARGET_PROPERTIES, LayoutSpec)
from .material import BENDING_MODELS, MATERIAL_KEYS, MaterialSpec
from .metric import METRIC_KEYS, METRIC_SHAPES, MetricSpec

_NUMBER = {"type": "number"}
_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_COUNT = {"type": "integer", "minimum": 1}
_SEED = {"type": "integer", "minimum": 0}


def _vector(item=_NUMBER, length=3):
    return {"type": "array", "items": item, "minItems": length, "maxItems": length}


def _nullable(schema):
    return {"oneOf": [schema, {"type": "null"}]}


_METRIC = {
    "shape": {"enum": list(METRIC_SHAPES), "description": "a library shape"},
    "radii": {"oneOf": [{"type": "array", "items": _POSITIVE, "minItems": 1},
                        {"type": "object", "properties": {"random": _vector(_POSITIVE, 2)}, "required": ["random"],
                         "additionalProperties": False}],
              "description": "vertex radii, or {random: [lo, hi]}: the base radii times random factors per site"},
    "scale": {**_vector(_POSITIVE), "description": "vertex radii times |diag(scale) u| along each vertex direction u"},
    "euler": {"oneOf": [_vector(), {"const": "random"}],
              "description": "Euler angles (radians, applied last), or \"random\": one rotation per site"},
    "seed": {**_SEED, "description": "seed of the random radii and rotations"},
}
_CELL = {
    "lattice": {"enum": list(LATTICES)},
    "sites": {"type": "array", "items": _vector(), "minItems": 1, "description": "site positions, m"},
    "n_sites": {**_COUNT, "description": "random lattices only"},
    "size": {**_POSITIVE, "description": "cell side, m"},
    "seed": {"type": "integer", "description": "seed of the random sites"},
    "min_separation": {**_POSITIVE, "description": "random sites, x size"},
    "metric": {"oneOf": [{"$ref": "#/$defs/metric"}, {"type": "array", "items": {"$ref": "#/$defs/metric"}}],
               "description": "one metric for every site, or one per site"},
    "exclude_self": {"type": "boolean", "description": "drop the faces between a site and its own copies"},
    "target_edge_length": {**_nullable(_POSITIVE), "description": "refinement edge length, m (null: coarse)"},
    "merge_tolerance": {**_nullable(_NUMBER), "description": "x size (null: the shell's default)"},
}
_MATERIAL = {
    "youngs_modulus": {**_POSITIVE, "description": "Pa"},
    "poisson_ratio": {"type": "number", "exclusiveMinimum": -1, "exclusiveMaximum": 0.5},
    "thickness": {**_POSITIVE, "description": "m"},
    "bending": {"enum": list(BENDING_MODELS), "description": "hinge: the paper's; kirchhoff: plate-calibrated"},
}
_LAYOUT = {
    "kind": {"enum": list(LAYOUT_KINDS)},
    "lattice": {"enum": list(LAYOUT_LATTICES)},
    "cell_size": _POSITIVE,
    "origin": _vector(),
    "rotation": {**_vector(), "description": "Euler angles of the lattice, radians"},
    "jitter": {"type": "number", "minimum": 0, "description": "x cell_size"},
    "count": _COUNT,
    "min_separation": _nullable(_POSITIVE),
    "clearance": _nullable(_POSITIVE),
    "seed": _SEED,
}


_AXIS = {"oneOf": [{"enum": list(AXIS_NAMES)}, _vector()]}
_TARGET_ENTRY = {"value": _NUMBER, "lo": _NUMBER, "hi": _NUMBER, "at": _vector(), "point": _vector(),
                 "normal": _vector()}
_TARGET = {
    "catalog": {"type": "string", "description": "the catalog file (absolute in a job payload)"},
    "property": {"enum": list(TARGET_PROPERTIES), "description": "Pa for the moduli"},
    "kind": {"enum": list(TARGET_KINDS)},
    "axis": _AXIS,
    "power": _POSITIVE,
    "value": {**_NUMBER, "description": "a constant target"},
    "expression": {"type": "string", "description": "in x, y, z (kind expression)"},
    "interpolation_steps": {"type": "integer", "minimum": 0, "maximum": MAX_INTERPOLATION_STEPS,
                            "default": DEFAULT_INTERPOLATION_STEPS,
                            "description": "blend weights in multiples of 1/steps; 0: the nearest design only"},
    "plot_axis": _AXIS,
    **{kind: {"type": "array", "minItems": 1, "items": {
        "type": "object", "properties": {k: _TARGET_ENTRY[k] for k in ("value",) + ENTRY_KEYS[kind]},
        "required": ["value"], "additionalProperties": False}} for kind in ENTRY_KEYS},
}


def _target():
    """The ``[target]`` table of a grading configuration (``grade`` jobs' ``config.target``)."""
    keys = set(TARGET_KEYS) | {"kind", "value"} | {k for kind in ENTRY_KEYS for k in FIELD_KEYS[kind]}
    if keys != set(_TARGET):
        raise RuntimeError(f"schema and target keys differ: {sorted(keys ^ set(_TARGET))}")
    return {"type": "object", "properties": _TARGET, "required": ["catalog", "property", "kind"],
            "additionalProperties": False}


def _object(properties, keys, spec_class, skip=()):
    """An object schema with exactly ``keys``, and the defaults of ``spec_class``'s fields of the same name."""
    missing, extra = set(keys) - set(properties) - set(skip), set(properties) - set(keys)
    if missing or extra:  # a key added to a spec without its schema (or the other way round)
        raise RuntimeError(f"schema and spec keys differ: missing {sorted(missing)}, extra {sorted(extra)}")
    defaults = {f.name: f.default for f in fields(spec_class)}
    out = {}
    for key in keys:
        if key in skip:
            continue
        entry = dict(properties[key])
        default = defaults.get(key)
        if isinstance(default, (bool, int, float, str)):
            entry["default"] = default
        elif isinstance(default, tuple) and all(isinstance(v, float) for v in default):
            entry["default"] = list(default)
        out[key] = entry
    return {"type": "object", "properties": out, "additionalProperties": False}


def json_schema():
    """The JSON schema (draft 2020-12) of the specs a job payload holds, as a dict."""
    cell = _object(_CELL, CELL_KEYS, CellSpec)
    for key, default in zip(("exclude_self", "target_edge_length", "merge_tolerance"),
                            (MeshSpec().exclude_self, None, None)):
        if default is not None:
            cell["properties"][key]["default"] = default
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "starvoronoi/specs/payload",
        "description": "Specs of the starvoronoi job payloads (starvoronoi.specs); generated, do not edit.",
        "$defs": {
            "metric": _object(_METRIC, METRIC_KEYS, MetricSpec, skip=("mesh",)),  # meshes: files only
            "cell": cell,
            "material": _object(_MATERIAL, MATERIAL_KEYS, MaterialSpec),
            "layout": _object(_LAYOUT, LAYOUT_KEYS, LayoutSpec),
            "target": _target(),
        },
    }


def addon_module_text():
    """The text of ``addon/payload_schema.py``: the schema as the add-on bundles it."""
    return ('"""The JSON schema of the backend\'s job payloads (``starvoronoi.specs.json_schema()``), bundled.\n\n'
            "Generated by ``python -m starvoronoi.specs addon/payload_schema.py``; do not edit.\n"
            '"""\n\nimport json\n\nSCHEMA = json.loads(r"""\n'
            f"{json.dumps(json_schema(), indent=1)}\n"
            '""")\n')

