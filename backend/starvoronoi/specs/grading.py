"""The layout spec of a graded infill: where its sites are in the part (a lattice or random sites).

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
