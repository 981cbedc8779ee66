"""Job parameters (plain JSON values) turned into backend objects, with clear errors.

Every spec is a ``dict`` of JSON values; unknown keys are rejected so that a typo in a client never
silently falls back to a default. Lengths are in metres, angles in radians.

Metric spec::

    {"shape": "icosahedron",      # a library shape of sv.Metric
     "euler": [0, 0, 0],          # one rotation for every site, or "random" (one per site, seeded)
     "radii": null,               # null (all 1), a list of V radii, or {"random": [lo, hi]} (per site)
     "seed": 0}

Cell spec::

    {"lattice": "bcc", "n_sites": 3, "size": 0.01, "seed": 0, "min_separation": 0.05,
     "metric": {...}, "exclude_self": true, "target_edge_length": null, "merge_tolerance": null}

``n_sites``, ``seed`` and ``min_separation`` are read for ``lattice = "random"`` only. Material spec:
``{"youngs_modulus": 1e9, "poisson_ratio": 0.45, "thickness": 3e-4}`` (Pa, -, m).
"""

import numpy as np

from starvoronoi.geometry.metric import Metric
from starvoronoi.mechanics import Material
from starvoronoi.periodic import UnitCell, lattices

METRIC_SHAPES = ("tetrahedron", "octahedron", "cube", "icosahedron", "subdivided_octahedron")
LATTICES = ("sc", "bcc", "fcc", "random")


def take(spec, name, allowed):
    """``spec`` as a dict after checking that it has no key outside ``allowed``.

    Raises
    ------
    ValueError
        If ``spec`` is not a dict or has an unknown key (the message names ``name``).
    """
    if spec is None:
        return {}
    if not isinstance(spec, dict):
        raise ValueError(f"{name} must be an object (dict), got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(allowed))
    if unknown:
        raise ValueError(f"{name} has unknown keys {unknown}; allowed: {sorted(allowed)}")
    return spec


def number(spec, key, default, name, positive=False, integer=False):
    """A finite number from ``spec[key]`` (``default`` when missing)."""
    value = spec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ValueError(f"{name}.{key} must be a finite number, got {value!r}")
    if integer and int(value) != value:
        raise ValueError(f"{name}.{key} must be an integer, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name}.{key} must be positive, got {value!r}")
    return int(value) if integer else float(value)


def vector(value, length, name):
    """A finite float array of ``length`` entries."""
    array = np.asarray(value, dtype=float) if isinstance(value, (list, tuple)) else None
    if array is None or array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a list of {length} finite numbers, got {value!r}")
    return array


def metrics_from_spec(spec, n_sites, name="metric"):
    """One :class:`Metric` per site from a metric spec (module docstring).

    Returns
    -------
    list of Metric
        ``n_sites`` metrics (the same object repeated when nothing is random).
    """
    spec = take(spec, name, ("shape", "euler", "radii", "seed"))
    shape = spec.get("shape", "icosahedron")
    if shape not in METRIC_SHAPES:
        raise ValueError(f"{name}.shape must be one of {METRIC_SHAPES}, got {shape!r}")
    base = getattr(Metric, shape)()
    nv = len(base.vertices)
    rng = np.random.default_rng(number(spec, "seed", 0, name, integer=True))
    radii = spec.get("radii")
    euler = spec.get("euler", [0.0, 0.0, 0.0])
    if isinstance(radii, dict):
        bounds = vector(take(radii, f"{name}.radii", ("random",)).get("random"), 2, f"{name}.radii.random")
        if not 0 < bounds[0] <= bounds[1]:
            raise ValueError(f"{name}.radii.random must be [lo, hi] with 0 < lo <= hi, got {bounds.tolist()}")
        radii_of = [rng.uniform(bounds[0], bounds[1], nv) for _ in range(n_sites)]
    else:
        fixed = np.ones(nv) if radii is None else vector(radii, nv, f"{name}.radii ({shape} has {nv} vertices)")
        radii_of = [fixed] * n_sites
    if euler == "random":
        euler_of = [rng.uniform(0.0, 2.0 * np.pi, 3) for _ in range(n_sites)]
    else:
        euler_of = [vector(euler, 3, f"{name}.euler")] * n_sites
    if not isinstance(radii, dict) and euler != "random":
        return [base.with_radii(radii_of[0]).rotated(euler_of[0])] * n_sites
    return [base.with_radii(r).rotated(e) for r, e in zip(radii_of, euler_of)]


CELL_KEYS = ("lattice", "n_sites", "size", "seed", "min_separation", "metric", "exclude_self",
             "target_edge_length", "merge_tolerance")


def cell_sites(spec):
    """Site positions ``(n, 3)`` (m) and the cell size of a cell spec."""
    spec = take(spec, "cell", CELL_KEYS)
    lattice = spec.get("lattice", "bcc")
    if lattice not in LATTICES:
        raise ValueError(f"cell.lattice must be one of {LATTICES}, got {lattice!r}")
    size = number(spec, "size", 0.01, "cell", positive=True)
    if lattice == "random":
        n = number(spec, "n_sites", 3, "cell", positive=True, integer=True)
        separation = number(spec, "min_separation", 0.05, "cell", positive=True)
        sites = lattices.random_sites(n, size, number(spec, "seed", 0, "cell", integer=True), separation)
    else:
        sites = getattr(lattices, f"{lattice}_sites")(size)
    return sites, size


def cell_from_spec(spec):
    """The :class:`UnitCell` of a cell spec."""
    sites, size = cell_sites(spec)
    return UnitCell(sites, metrics_from_spec(spec.get("metric"), len(sites), "cell.metric"), size)


def shell_from_spec(spec):
    """``(cell, shell)``: the cell of a cell spec and its :class:`ShellMesh`."""
    spec = take(spec, "cell", CELL_KEYS)
    cell = cell_from_spec(spec)
    edge = spec.get("target_edge_length")
    merge = spec.get("merge_tolerance")
    exclude = spec.get("exclude_self", True)
    if not isinstance(exclude, bool):
        raise ValueError(f"cell.exclude_self must be true or false, got {exclude!r}")
    shell = cell.shell_mesh(
        exclude_self=exclude,
        target_edge_length=None if edge is None else number(spec, "target_edge_length", None, "cell", positive=True),
        merge_tolerance=None if merge is None else number(spec, "merge_tolerance", None, "cell", positive=True),
    )
    return cell, shell


def material_from_spec(spec):
    """The :class:`Material` of a material spec (defaults: the paper's)."""
    spec = take(spec, "material", ("youngs_modulus", "poisson_ratio", "thickness"))
    return Material(**{key: number(spec, key, None, "material") for key in spec})
