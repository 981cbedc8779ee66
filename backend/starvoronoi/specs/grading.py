"""The layout and field specs of a graded infill: where its sites are in the part (a lattice or random sites),
and which metric each gets (:class:`FieldSpec`).

Keys (lengths in the part's unit, angles in radians)::

    kind = "lattice"             # "lattice" or "random"
    lattice = "bcc"              # "sc", "bcc", "fcc"
    cell_size = 0.5              # required for lattices
    origin = [0, 0, 0]
    rotation = [0, 0, 0]         # Euler angles of the lattice
    jitter = 0.0                 # x cell_size
    count = 500                  # random layouts only
    min_separation = 0.05        # random only (default: a quarter of the mean spacing)
    clearance = 0.05             # gap to the boundary (default: 0.1 x cell size / spacing)
    seed = 0

(built by :func:`starvoronoi.grading.lattice_layout` / :func:`~starvoronoi.grading.random_layout`).

Field keys (the metrics are names of a configuration's ``[metrics]`` tables, or metric specs in job payloads)::

    kind = "ranges"              # "ranges", "points", "planes" or "constant"
    axis = "x"                   # ranges: "x", "y", "z" or a 3-vector
    ranges = [{ metric = "M1", hi = -4.0 }, { metric = "M2", lo = -0.5, hi = 0.5 }, { metric = "M3", lo = 4.0 }]
    points = [{ at = [0, 0, 0], metric = "M1" }]                          # Shepard blend
    planes = [{ point = [0, 0, 0], normal = [1, 0, 0], metric = "M1" }]
    power = 2.0                  # points / planes
    metric = "M1"                # constant

A grading ``[target]`` (``starvoronoi.grading.targets``) is a field of the same kinds and keys whose entries carry a
property ``value`` instead of a ``metric`` (``FieldSpec.from_dict(..., value_key="value")``), plus the keys of
:data:`TARGET_KEYS` (its names and limits below; the configuration's reader is ``grading/settings.py``).
"""

from dataclasses import dataclass

from starvoronoi._checks import choice, fail, finite, key_path, table, vector

LAYOUT_KINDS = ("lattice", "random")
LAYOUT_LATTICES = ("sc", "bcc", "fcc")
LATTICE_KEYS = ("lattice", "cell_size", "origin", "rotation", "jitter")
RANDOM_KEYS = ("count", "min_separation")
LAYOUT_KEYS = ("kind",) + LATTICE_KEYS + RANDOM_KEYS + ("clearance", "seed")


@dataclass(frozen=True)
class LayoutSpec:
    """Sites in a part (module notes); the keys of the other kind are None."""

    kind: str = "lattice"
    seed: int = 0
    clearance: float | None = None
    lattice: str | None = "bcc"
    cell_size: float | None = None
    origin: tuple | None = (0.0, 0.0, 0.0)
    rotation: tuple | None = (0.0, 0.0, 0.0)
    jitter: float | None = 0.0
    count: int | None = None
    min_separation: float | None = None

    @classmethod
    def from_dict(cls, spec, path="layout", default_kind="lattice", default_count=None):
        """The spec of a layout table; ``default_count`` (None: required) for random layouts."""
        spec = table(spec, path, LAYOUT_KEYS)
        kind = choice(spec.get("kind", default_kind), key_path(path, "kind"), LAYOUT_KINDS)
        for key in RANDOM_KEYS if kind == "lattice" else LATTICE_KEYS:
            if key in spec:
                fail(key_path(path, key), f"does not apply to a {kind} layout")
        values = {"kind": kind, "seed": finite(spec.get("seed", 0), key_path(path, "seed"), minimum=0, integer=True)}
        if spec.get("clearance") is not None:
            values["clearance"] = finite(spec["clearance"], key_path(path, "clearance"), positive=True)
        if kind == "random":
            if "count" not in spec and default_count is None:
                fail(key_path(path, "count"), "is required for a random layout")
            values.update(lattice=None, origin=None, rotation=None, jitter=None,
                          count=finite(spec.get("count", default_count), key_path(path, "count"), minimum=1,
                                       integer=True))
            if spec.get("min_separation") is not None:
                values["min_separation"] = finite(spec["min_separation"], key_path(path, "min_separation"),
                                                  positive=True)
            return cls(**values)
        if "cell_size" not in spec:
            fail(key_path(path, "cell_size"), "is required for a lattice layout")
        return cls(**values,
                   lattice=choice(spec.get("lattice", "bcc"), key_path(path, "lattice"), LAYOUT_LATTICES),
                   cell_size=finite(spec["cell_size"], key_path(path, "cell_size"), positive=True),
                   origin=tuple(vector(spec.get("origin", [0.0, 0.0, 0.0]), key_path(path, "origin"))),
                   rotation=tuple(vector(spec.get("rotation", [0.0, 0.0, 0.0]), key_path(path, "rotation"))),
                   jitter=finite(spec.get("jitter", 0.0), key_path(path, "jitter"), minimum=0.0))

    def to_dict(self):
        """The layout table (``from_dict`` reads it back to an equal spec); unset keys left out."""
        keys = ("kind", "seed", "clearance") + (LATTICE_KEYS if self.kind == "lattice" else RANDOM_KEYS)
        out = {key: getattr(self, key) for key in keys if getattr(self, key) is not None}
        return {key: list(value) if isinstance(value, tuple) else value for key, value in out.items()}


FIELD_KINDS = ("ranges", "points", "planes", "constant")
FIELD_KEYS = {"ranges": ("axis", "ranges"), "points": ("points", "power"), "planes": ("planes", "power"),
              "constant": ("metric",)}
ENTRY_KEYS = {"ranges": ("lo", "hi"), "points": ("at",), "planes": ("point", "normal")}
"""Where each kind's entry is (besides its value: ``metric``, or ``value`` in a target field)."""
AXIS_NAMES = ("x", "y", "z")


@dataclass(frozen=True)
class FieldEntry:
    """One range, control point or control plane of a field, and its metric (or, in a grading target, its
    property value)."""

    metric: object
    lo: float | None = None
    hi: float | None = None
    at: tuple | None = None
    point: tuple | None = None
    normal: tuple | None = None


@dataclass(frozen=True)
class FieldSpec:
    """A metric field (module notes): one ``metric`` (constant) or ``entries``, each with its metric (a name or a
    :class:`~starvoronoi.specs.MetricSpec`, as ``read_metric`` gave it)."""

    kind: str
    metric: object = None
    entries: tuple = ()
    axis: str | tuple = "x"
    power: float = 2.0

    @classmethod
    def from_dict(cls, spec, read_metric, path="field", kinds=FIELD_KINDS, open_ends_only=True, value_key="metric"):
        """The spec of a field table.

        Parameters
        ----------
        read_metric : callable
            ``read_metric(value, path)``: an entry's metric (a name checked against the defined ones, or a metric
            spec read).
        kinds : tuple of str
            The kinds this reader takes.
        open_ends_only : bool
            Only the first range may lack ``lo`` and only the last ``hi`` (else any bound may be missing or
            null: open).
        value_key : str
            The key of what each entry (or a constant field) carries: ``"metric"``, or ``"value"`` for the
            property field of a grading target (``read_metric`` then reads a number).
        """
        own_keys = {kind: (value_key,) if kind == "constant" else FIELD_KEYS[kind] for kind in kinds}
        spec = table(spec, path, ("kind",) + tuple(dict.fromkeys(k for kind in kinds for k in own_keys[kind])))
        if "kind" not in spec:
            fail(key_path(path, "kind"), f"is required (one of {', '.join(kinds)})")
        kind = choice(spec["kind"], key_path(path, "kind"), kinds)
        for key in spec:
            if key != "kind" and key not in own_keys[kind]:
                fail(key_path(path, key), f"does not apply to a {kind} field")
        if kind == "constant":
            return cls(kind, metric=read_metric(spec.get(value_key), key_path(path, value_key)))
        entries = spec.get(kind)
        if not isinstance(entries, list) or not entries:
            fail(key_path(path, kind), "must be a non-empty list of tables")
        read = [_entry(kind, e, f"{key_path(path, kind)}[{k}]", read_metric,
                       (k == 0 or not open_ends_only, k == len(entries) - 1 or not open_ends_only), value_key)
                for k, e in enumerate(entries)]
        if kind == "ranges":
            return cls(kind, entries=tuple(read), axis=axis(spec.get("axis", "x"), key_path(path, "axis")))
        return cls(kind, entries=tuple(read), power=finite(spec.get("power", 2.0), key_path(path, "power"),
                                                           positive=True))

    def to_dict(self, write_metric=lambda metric: metric, value_key="metric"):
        """The field table (``write_metric`` turns an entry's metric back into its value, under ``value_key``)."""
        if self.kind == "constant":
            return {"kind": self.kind, value_key: write_metric(self.metric)}
        entries = []
        for entry in self.entries:
            item = {value_key: write_metric(entry.metric)}
            for key in ENTRY_KEYS[self.kind]:
                value = getattr(entry, key)
                if value is not None:
                    item[key] = list(value) if isinstance(value, tuple) else value
            entries.append(item)
        out = {"kind": self.kind, self.kind: entries}
        if self.kind == "ranges":
            out["axis"] = self.axis if isinstance(self.axis, str) else list(self.axis)
        else:
            out["power"] = self.power
        return out


def _entry(kind, entry, path, read_metric, may_open, value_key):
    """One :class:`FieldEntry`; ``may_open``: whether (lo, hi) of a range may be missing."""
    entry = table(entry, path, (value_key,) + ENTRY_KEYS[kind])
    values = {"metric": read_metric(entry.get(value_key), key_path(path, value_key))}
    if kind == "ranges":
        for bound, open_allowed, which in (("lo", may_open[0], "first"), ("hi", may_open[1], "last")):
            if entry.get(bound) is not None:
                values[bound] = finite(entry[bound], key_path(path, bound))
            elif not open_allowed:
                fail(key_path(path, bound), f"is required (only the {which} range may be left open)")
        return FieldEntry(**values)
    for key in ENTRY_KEYS[kind]:
        if key not in entry:
            fail(key_path(path, key), "is required")
        values[key] = tuple(vector(entry[key], key_path(path, key)))
    if kind == "planes" and not any(values["normal"]):
        fail(key_path(path, "normal"), "must not be the zero vector")
    return FieldEntry(**values)


def axis(value, path):
    """An axis name (``"x"``, ``"y"``, ``"z"``) or a nonzero 3-vector (a tuple)."""
    if isinstance(value, str):
        return choice(value, path, AXIS_NAMES)
    direction = tuple(vector(value, path))
    if not any(direction):
        fail(path, "must not be the zero vector")
    return direction


TARGET_PROPERTIES = ("E_hill", "E_x", "E_y", "E_z", "nu_xy", "nu_xz", "nu_yx", "nu_yz", "nu_zx", "nu_zy")
"""What a grading ``[target]`` may prescribe (``starvoronoi.grading.targets``): Young's moduli (Pa) and Poisson's
ratios of the homogenized tensor."""
TARGET_KINDS = FIELD_KINDS + ("expression",)
TARGET_KEYS = ("catalog", "property", "interpolation_steps", "plot_axis", "expression")
"""The keys of a ``[target]`` table besides those of its field (:data:`FIELD_KEYS`, with ``value`` for ``metric``)."""
DEFAULT_INTERPOLATION_STEPS = 4
MAX_INTERPOLATION_STEPS = 64
"""More steps would give more distinct blends (each one homogenized) than the result gains."""
