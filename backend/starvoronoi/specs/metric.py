"""The metric spec: a library shape or a mesh, its vertex radii (given, or random factors), a stretch, a
rotation; one reader for the job payloads, the grading and design configurations.

Keys (a table in TOML, an object in JSON)::

    shape = "icosahedron"        # a library shape (METRIC_SHAPES), or
    mesh = "ball.obj"            # a closed star-shaped mesh file (configuration files only)
    radii = [...]                # the vertex radii, or {random = [lo, hi]}: the base radii times uniform
                                 # random factors, one per vertex (and per site), seeded
    scale = [1, 1, 1]            # vertex radii times |diag(scale) u| along each vertex direction u
    euler = [0, 0, 0]            # Euler angles (radians, Metric.rotated) applied last, or "random": one
                                 # uniformly random rotation per site, seeded
    seed = 0                     # of the random radii and rotations

Older names still read from configuration files: ``rotation`` (for ``euler``) and ``radius_factors = [lo, hi]``
(for ``radii = {random = [lo, hi]}``); job payloads refuse them with the new name.
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi._checks import choice, existing_file, fail, finite, key_path, table, vector
from starvoronoi.geometry.metric import Metric

METRIC_SHAPES = ("tetrahedron", "octahedron", "cube", "icosahedron", "subdivided_octahedron")
METRIC_KEYS = ("shape", "mesh", "radii", "scale", "euler", "seed")
RENAMED_METRIC_KEYS = {"rotation": "euler", "radius_factors": "radii = {random = [lo, hi]}"}
"""Old metric key -> its name now (configuration files written before the spec layer use the old names)."""


@dataclass(frozen=True)
class MetricSpec:
    """One metric, or one per site when something is random (module notes).

    Attributes
    ----------
    shape : str or None
        A library shape; None with ``mesh``.
    mesh : str or None
        Absolute path of a metric mesh file.
    radii : tuple of float or None
        Explicit vertex radii.
    random_radii : (lo, hi) or None
        Random factors of the base radii.
    scale : (3,) tuple or None
        The stretch along the metric's axes.
    euler : (3,) tuple or "random"
    seed : int
    """

    shape: str | None = "icosahedron"
    mesh: str | None = None
    radii: tuple | None = None
    random_radii: tuple | None = None
    scale: tuple | None = None
    euler: tuple | str = (0.0, 0.0, 0.0)
    seed: int = 0

    @classmethod
    def from_dict(cls, spec, path="metric", base=None, old_names=False):
        """The spec of a metric table ``spec`` (None: the default icosahedron).

        Parameters
        ----------
        path : str
            Where the table is, for the messages (``metrics.M1``, ``cell.metric[2]``).
        base : Path, optional
            Folder that ``mesh`` file names are relative to; None: meshes are refused (job payloads).
        old_names : bool
            Read ``rotation`` and ``radius_factors`` (configuration files); else refuse them, naming the new key.
        """
        allowed = METRIC_KEYS + (tuple(RENAMED_METRIC_KEYS) if old_names else ())
        spec = table(spec, path, allowed if base is not None else tuple(k for k in allowed if k != "mesh"),
                     renamed=RENAMED_METRIC_KEYS)
        for old, new in (("rotation", "euler"), ("radius_factors", "radii")):
            if old in spec and new in spec:
                fail(path, f"give at most one of {old!r} and {new!r}")
        if "shape" in spec and "mesh" in spec:
            fail(path, "give exactly one of 'shape' or 'mesh'")
        mesh = existing_file(spec["mesh"], key_path(path, "mesh"), base) if "mesh" in spec else None
        radii, random_radii = _radii(spec, path)
        scale = None
        if "scale" in spec:
            scale = tuple(vector(spec["scale"], key_path(path, "scale")))
            if not all(s > 0 for s in scale):
                fail(key_path(path, "scale"), f"must be positive, got {list(scale)}")
        euler = spec.get("euler", spec.get("rotation", (0.0, 0.0, 0.0)))
        euler_path = key_path(path, "euler" if "euler" in spec or "rotation" not in spec else "rotation")
        if isinstance(euler, str):
            if euler != "random":
                fail(euler_path, f'must be 3 angles or "random", got {euler!r}')
        else:
            euler = tuple(vector(euler, euler_path))
        return cls(shape=None if mesh else choice(spec.get("shape", "icosahedron"), key_path(path, "shape"),
                                                   METRIC_SHAPES),
                   mesh=mesh, radii=radii, random_radii=random_radii, scale=scale, euler=euler,
                   seed=finite(spec.get("seed", 0), key_path(path, "seed"), minimum=0, integer=True))

    def to_dict(self):
        """The table of this spec (``from_dict`` reads it back to an equal spec); defaults left out."""
        out = {"shape": self.shape} if self.mesh is None else {"mesh": self.mesh}
        if self.radii is not None:
            out["radii"] = list(self.radii)
        if self.random_radii is not None:
            out["radii"] = {"random": list(self.random_radii)}
        if self.scale is not None:
            out["scale"] = list(self.scale)
        if self.euler != (0.0, 0.0, 0.0):
            out["euler"] = self.euler if self.euler == "random" else list(self.euler)
        if self.seed:
            out["seed"] = self.seed
        return out

    @property
    def random(self):
        """Whether each site draws its own metric."""
        return self.random_radii is not None or self.euler == "random"

    def base(self):
        """The unstretched, unturned metric of ``shape`` or ``mesh``."""
        if self.mesh is not None:
            from starvoronoi.io import read_mesh

            return Metric(*read_mesh(self.mesh))
        return getattr(Metric, self.shape)()

    def build(self, count=1):
        """``count`` metrics, one per site (random parts drawn per site, seeded: the radii of every site, then
        the rotations); the same object repeated when nothing is random.

        Raises
        ------
        ValueError
            If explicit radii do not match the shape's vertices (the message says how many it has).
        """
        base = self.base()
        nv = len(base.vertices)
        # (only with a scale: |u_k| is 1 up to rounding, and explicit radii should stay exact)
        stretch = None if self.scale is None else np.linalg.norm(base.directions * np.array(self.scale), axis=1)
        rng = np.random.default_rng(self.seed)
        if self.random_radii is not None:
            radii = base.radii if stretch is None else base.radii * stretch
            radii_of = [radii * rng.uniform(*self.random_radii, nv) for _ in range(count)]
        else:
            radii_of = [self._radii(base, nv, stretch)] * count
        if self.euler == "random":
            euler_of = [rng.uniform(0.0, 2.0 * np.pi, 3) for _ in range(count)]
        else:
            euler_of = [self.euler] * count
        if not self.random:
            return [_shaped(base, radii_of[0], euler_of[0])] * count
        return [_shaped(base, r, e) for r, e in zip(radii_of, euler_of)]

    def metric(self):
        """The one metric of this spec (random parts drawn once)."""
        return self.build(1)[0]

    def _radii(self, base, nv, stretch):
        """The fixed vertex radii (None: the base's)."""
        if self.radii is None:
            return None if stretch is None else base.radii * stretch
        if len(self.radii) != nv:
            raise ValueError(f"radii must have shape ({nv},) (one per vertex: {self.shape or 'the mesh'} has {nv} "
                             f"vertices), got {len(self.radii)} radii")
        return np.array(self.radii) if stretch is None else stretch * np.array(self.radii)


def _shaped(base, radii, euler):
    """``base`` with ``radii`` (None: its own), then turned by ``euler`` (not at all for zero angles)."""
    metric = base if radii is None else base.with_radii(radii)
    return metric.rotated(euler) if any(euler) else metric


def _radii(spec, path):
    """``(radii, random_radii)`` of a metric table."""
    if "radius_factors" in spec:
        return None, _range(spec["radius_factors"], key_path(path, "radius_factors"))
    radii = spec.get("radii")
    if radii is None:
        return None, None
    if isinstance(radii, dict):
        where = key_path(path, "radii")
        return None, _range(table(radii, where, ("random",)).get("random"), key_path(where, "random"))
    if not isinstance(radii, (list, tuple)) or not radii:
        fail(key_path(path, "radii"), f"must be a list of positive numbers or {{random = [lo, hi]}}, got {radii!r}")
    return tuple(finite(r, f"{key_path(path, 'radii')}[{k}]", positive=True) for k, r in enumerate(radii)), None


def _range(value, path):
    """``(lo, hi)`` with ``0 < lo <= hi``."""
    lo, hi = vector(value, path, length=2)
    if not 0 < lo <= hi:
        fail(path, f"must be [lo, hi] with 0 < lo <= hi, got {[lo, hi]}")
    return lo, hi

