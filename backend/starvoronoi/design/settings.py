"""Design-run settings: configuration files (TOML) validated, with defaults, and the objects they describe
(:class:`DesignSettings`, built once per run).

A configuration has these tables (every key optional but ``objective.type``; defaults below)::

    name = "table2_isotropic"

    [cell]                      # the starting design
    sites = 3                   # random sites (seeded, 1 to MAX_SITES = 1000), or a list of [x, y, z] in m
                                # in the cell [-size/2, size/2]^3 (or up to a size outside it, as a run's
                                # final design may be), or use lattice
    lattice = ""                # "sc", "bcc" or "fcc" instead of random sites
    metric = "icosahedron"      # one library metric for every site, or a list, one per site
    size = 0.01                 # cell side a, m (the mechanics depend on thickness / size only)
    seed = 0                    # sites, then random rotations
    min_separation = 0.05       # random sites, x size
    euler = []                  # per-site Euler angles (radians); default uniformly random rotations
    radii = []                  # per-site metric vertex radii (lists, base metric's vertex order); default
                                # the base metric's (with sites and euler: start from a given design)
    symmetry = "none"           # or "mirror_yz", "quarter_turns_x" (parameters.SYMMETRIES): sites / group
                                # order generators are free, the other sites are their images; a metric
                                # list then names the generators' metrics
    kind = "shell"              # or "struts": the Voronoi edges as beams of radius mesh.strut_radius;
                                # or "hybrid": the shell with those struts on its edges, simulated together

    [mesh]
    exclude_self = true
    target_edge_length = 0.0    # x size; 0: the coarse shell
    merge_tolerance = 0.0       # x size; 0: the shell's default
    strut_radius = 0.01         # x size, cell.kind = "struts" or "hybrid" only

    [material]                  # paper §3.3
    youngs_modulus = 1e9        # Pa
    poisson_ratio = 0.45
    thickness = 3e-4            # m
    # bending = "kirchhoff"     # optional; "hinge" (the paper's, default) or "kirchhoff" (Material.bending)

    [parameters]                # which groups of u are free, and their bounds (parameters.py)
    sites = true
    euler = true
    radii = true
    site_move = 0.5             # x size
    euler_move = 3.141592653589793
    radius_bounds = [0.5, 2.0]  # x base radius
    thickness = false           # the shell thickness h as a design variable too (shells only)
    thickness_bounds = [0.5, 2.0]  # x material.thickness

    [objective]                 # type = "profile" | "stress_strain" | "auxetic_l1" | "auxetic_l2" |
                                # "isotropic_stiffness" | "specific_stiffness" | "strength" (objectives.py);
                                # every type also takes density (a target relative density in (0, 1)),
                                # density_tolerance, density_bound ("band" or "upper") and constraints
                                # ("penalty" or "nlopt": nlopt inequality constraints in the MMA steps)

    [optimizer]                 # OptimizerSettings (optimize.py), and:
    starts = 1                  # independent runs from seeds cell.seed, cell.seed + 1, ...; the best is kept (run.py)
    screen_iterations = 0       # > 0: every start runs this many iterations first, then only the best ones go on
    keep = 1                    # starts continued after the screening

    [newton]
    tolerance = 1e-9            # NewtonOptions.tolerance
    max_iterations = 100

    [output]
    tiling = 2                  # k of the k x k x k tiling written as OBJ, 1 to MAX_TILING = 8
    surface_model = ""          # "linear" or "nonlinear" profile surface in the plot; "": the objective's
    surface_resolution = 8      # polar angles on the upper hemisphere (twice as many azimuths), 2 to 32
    plots = true
    solid_density = false       # also report the exact solid volume fraction (cell_solid(h).volume, ~10 s)

Unknown tables or keys, and values of the wrong type, raise ``ValueError`` naming the key.
"""

import copy
import math
from dataclasses import dataclass, replace

import numpy as np

from starvoronoi.design.measure import HybridSettings, MeshSettings, StrutSettings
from starvoronoi.design.objectives import build_objective
from starvoronoi.design.optimize import OptimizerSettings
from starvoronoi.design.parameters import (LATTICES, METRIC_SHAPES, SYMMETRIES, DesignSpace, initial_design,
                                           symmetric_bases)
from starvoronoi._checks import choice
from starvoronoi.mechanics import NewtonOptions
from starvoronoi.periodic.shell import MAX_MERGE_TOLERANCE, MIN_TARGET_EDGE_LENGTH
from starvoronoi.specs import CellSpec, MaterialSpec, MetricSpec, read_toml

MAX_SITES = 1000
"""Most sites of a design cell (``cell.sites``): a safeguard against a typo, far above what a design run
evaluates in reasonable time (each evaluation builds and solves the cell's shell)."""

SITE_REACH = 1.0
"""How far (cell sizes) outside the cell ``[-a/2, a/2]^3`` a given site may lie: as far as a run can move one
(``parameters.site_move`` <= 1), so that a run's final design is a valid start."""

MAX_TILING = 8
"""Largest ``output.tiling`` k: the k x k x k tiling written as OBJ holds k^3 copies of the shell (k = 8: 0.26-0.59
million triangles, 13-25 MB, for the coarse initial shells of the sample designs; refined shells are larger)."""

MAX_SURFACE_RESOLUTION = 32
"""Largest ``output.surface_resolution``: the plotted profile costs 2 n^2 stretch tests per design."""

DEFAULTS = {
    "cell": {"sites": 3, "lattice": "", "metric": "icosahedron", "size": 0.01, "seed": 0, "min_separation": 0.05,
             "euler": [], "radii": [], "symmetry": "none", "kind": "shell"},
    "mesh": {"exclude_self": True, "target_edge_length": 0.0, "merge_tolerance": 0.0, "strut_radius": 0.01},
    "material": {"youngs_modulus": 1e9, "poisson_ratio": 0.45, "thickness": 3e-4},
    "parameters": {"sites": True, "euler": True, "radii": True, "site_move": 0.5, "euler_move": math.pi,
                   "radius_bounds": [0.5, 2.0], "thickness": False, "thickness_bounds": [0.5, 2.0]},
    "optimizer": {**{name: getattr(OptimizerSettings(), name) for name in OptimizerSettings.__dataclass_fields__},
                  "starts": 1, "screen_iterations": 0, "keep": 1},
    "newton": {"tolerance": NewtonOptions().tolerance, "max_iterations": NewtonOptions().max_iterations},
    "output": {"tiling": 2, "surface_model": "", "surface_resolution": 8, "plots": True, "solid_density": False},
}
"""Every table's keys and default values (the objective table is checked by its factory)."""

OPTIONAL = {"material": {"bending": "hinge"}}
"""Keys a table may have, with the type of their default, that are not filled in when absent (so that the
normalized configurations, and results, of runs without them stay as they were)."""

_FLEXIBLE = {("cell", "sites"): (int, list), ("cell", "metric"): (str, list)}
"""Keys whose type may differ from the default's."""


def _check_type(table, key, value, default):
    allowed = _FLEXIBLE.get((table, key))
    if allowed is None:
        allowed = (int, float) if isinstance(default, float) else (type(default),)
    if isinstance(value, bool) != isinstance(default, bool) or not isinstance(value, allowed):
        raise ValueError(f"{table}.{key} must be {' or '.join(t.__name__ for t in allowed)}, got {value!r}")


def with_defaults(config):
    """A normalized configuration with the keys added to :data:`DEFAULTS` since it was written filled in (so a
    checkpoint of an older version compares equal to the same configuration read now)."""
    out = copy.deepcopy(config)
    for table, defaults in DEFAULTS.items():
        if isinstance(out.get(table), dict):
            out[table] = {**defaults, **out[table]}
    return out


def validate_config(config):
    """The normalized configuration (defaults filled in), checked completely (:meth:`DesignSettings.read` keeps
    the objects built on the way).

    Parameters
    ----------
    config : dict
        As read from TOML.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        Naming the bad table or key.
    """
    config = _normalized(config)
    build(config)  # every remaining check happens where the values are used
    return config


def _normalized(config):
    """The configuration with defaults filled in, its tables and types checked (the values: by :func:`build`)."""
    if not isinstance(config, dict):
        raise ValueError(f"a configuration must be a table (dict), got {type(config).__name__}")
    config = copy.deepcopy(config)
    out = {"name": config.pop("name", "design")}
    if not isinstance(out["name"], str):
        raise ValueError(f"name must be a string, got {out['name']!r}")
    objective = config.pop("objective", None)
    if not isinstance(objective, dict) or "type" not in objective:
        raise ValueError("objective.type is required ([objective] table with type = \"profile\", ...)")
    for table, defaults in DEFAULTS.items():
        given = config.pop(table, {})
        if not isinstance(given, dict):
            raise ValueError(f"{table} must be a table, got {given!r}")
        known = {**defaults, **OPTIONAL.get(table, {})}
        for key, value in given.items():
            if key not in known:
                raise ValueError(f"unknown key {table}.{key}")
            _check_type(table, key, value, known[key])
        out[table] = {**defaults, **given}
    if config:
        raise ValueError(f"unknown table or key {sorted(config)[0]!r}")
    out["objective"] = objective
    return out


def load_config(path):
    """Read and validate a TOML design configuration (:func:`validate_config`).

    Raises
    ------
    FileNotFoundError
    ValueError
        Bad TOML, or a bad key (named).
    """
    return validate_config(read_toml(path))


def _symmetry(cell, n_sites):
    """The ``[cell]`` table's symmetry group (:data:`SYMMETRIES`), checked against the site count."""
    if cell["symmetry"] not in SYMMETRIES:
        raise ValueError(f"cell.symmetry must be one of {sorted(SYMMETRIES)}, got {cell['symmetry']!r}")
    symmetry = SYMMETRIES[cell["symmetry"]]
    if n_sites % (len(symmetry) + 1):
        raise ValueError(f"cell.symmetry {cell['symmetry']!r} has {len(symmetry) + 1} elements: cell.sites "
                         f"({n_sites}) must be a multiple of it")
    return symmetry


def _base_metrics(cell, n_sites, symmetry):
    n_generators = n_sites // (len(symmetry) + 1)
    names = cell["metric"] if isinstance(cell["metric"], list) else [cell["metric"]] * n_generators
    if len(names) != n_generators:
        raise ValueError(f"cell.metric lists {len(names)} metrics for {n_generators} "
                         f"{'generator sites' if symmetry else 'sites'}")
    return symmetric_bases([MetricSpec(shape=choice(name, "cell.metric", tuple(sorted(METRIC_SHAPES)))).metric()
                            for name in names], symmetry)


def _sites(cell):
    """``(n, explicit sites or None)`` of the ``[cell]`` table."""
    if cell["lattice"]:
        if cell["lattice"] not in LATTICES:
            raise ValueError(f"cell.lattice must be one of {sorted(LATTICES)}, got {cell['lattice']!r}")
        sites = LATTICES[cell["lattice"]](cell["size"])
        return len(sites), sites
    if isinstance(cell["sites"], list):
        _check_given_sites(cell["sites"], cell["size"])
        return len(cell["sites"]), cell["sites"]
    if not 1 <= cell["sites"] <= MAX_SITES:
        raise ValueError(f"cell.sites must be from 1 to {MAX_SITES}, got {cell['sites']}")
    return cell["sites"], None


def _check_given_sites(sites, size):
    """``ValueError`` naming the first given site that is not ``[x, y, z]`` within :data:`SITE_REACH` cell sizes
    of the cell ``[-a/2, a/2]^3`` (farther out it is a mistake, such as a wrong unit, that periodicity would
    silently turn into some image in the cell)."""
    if not 1 <= len(sites) <= MAX_SITES:
        raise ValueError(f"cell.sites must list from 1 to {MAX_SITES} sites, got {len(sites)}")
    half = 0.5 * size
    for k, site in enumerate(sites):
        if not (isinstance(site, list) and len(site) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in site)):
            raise ValueError(f"cell.sites[{k}] must be [x, y, z] (three numbers, m), got {site!r}")
        if max(abs(x) for x in site) > half + SITE_REACH * size:
            image = [round(float(x), 15) for x in np.mod(np.array(site, dtype=float) + half, size) - half]
            raise ValueError(f"cell.sites[{k}] = {site} lies more than a cell size outside the cell "
                             f"[-{half:g}, {half:g}]^3 (cell.size = {size:g} m): give the site in the cell (its "
                             f"periodic image there is {image})")


def _radii(cell, base):
    """The ``[cell]`` table's per-site metric radii, checked against the base metrics (None: the base radii)."""
    radii = cell["radii"]
    if not radii:
        return None
    if len(radii) != len(base):
        raise ValueError(f"cell.radii lists {len(radii)} radius lists for {len(base)} sites")
    for i, (r, m) in enumerate(zip(radii, base)):
        if not isinstance(r, list) or len(r) != len(m.vertices) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0 for x in r):
            raise ValueError(f"cell.radii[{i}] must list {len(m.vertices)} positive radii (one per vertex of its "
                             f"metric), got {r!r}")
    return radii


def _check_radius_bounds(space):
    """``ValueError`` if the initial radii lie outside the radius bounds (the optimizer's variables would clip
    them, so the run would not start at the given design)."""
    lo, hi = space.full_bounds()
    radius = space.group_of() == "radii"
    p = space.initial.vector
    if np.any(p[radius] < lo[radius]) or np.any(p[radius] > hi[radius]):
        raise ValueError(f"cell.radii lie outside parameters.radius_bounds {list(space.radius_bounds)} times the base "
                         "metrics' radii")


def _structure_settings(kind, mesh):
    """``MeshSettings`` for ``cell.kind = "shell"``, ``StrutSettings`` for ``"struts"``, ``HybridSettings`` for
    ``"hybrid"``."""
    if kind == "shell":
        return MeshSettings(exclude_self=mesh["exclude_self"], target_edge_length=mesh["target_edge_length"] or None,
                            merge_tolerance=mesh["merge_tolerance"] or None)
    settings = {"struts": StrutSettings, "hybrid": HybridSettings}.get(kind)
    if settings is None:
        raise ValueError(f'cell.kind must be "shell", "struts" or "hybrid", got {kind!r}')
    if mesh["target_edge_length"]:
        # (a hybrid's struts join Voronoi vertices: refinement vertices along them would be loose of the struts)
        raise ValueError(f'mesh.target_edge_length refines shells: it must be 0 with cell.kind = "{kind}"')
    if not 0 < mesh["strut_radius"] < 0.5:
        raise ValueError(f"mesh.strut_radius must be in (0, 0.5) (x cell size), got {mesh['strut_radius']}")
    return settings(radius=mesh["strut_radius"], exclude_self=mesh["exclude_self"],
                    merge_tolerance=mesh["merge_tolerance"] or None)


def _thickness_bounds(parameters, thickness, cell):
    """``(low, high)`` of the thickness in m (``parameters.thickness_bounds`` x ``material.thickness``), or None
    when it is not a design variable."""
    bounds = parameters["thickness_bounds"]
    if not (isinstance(bounds, list) and len(bounds) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in bounds)
            and 0 < bounds[0] <= 1 <= bounds[1]):
        raise ValueError(f"parameters.thickness_bounds must be [low, high] with 0 < low <= 1 <= high (x "
                         f"material.thickness), got {bounds!r}")
    if not parameters["thickness"]:
        return None
    if cell.get("kind", "shell") != "shell":
        raise ValueError('parameters.thickness = true needs cell.kind = "shell" (a strut frame\'s radius is '
                         "mesh.strut_radius)")
    low, high = bounds[0] * thickness, bounds[1] * thickness
    if high >= 0.5 * cell["size"]:
        raise ValueError(f"parameters.thickness_bounds reach {high:g} m, not below half the cell size "
                         f"({cell['size']:g} m)")
    return low, high


def build(config):
    """The objects a normalized configuration describes.

    Returns
    -------
    dict
        ``space`` (DesignSpace), ``objective``, ``material``, ``mesh`` (MeshSettings), ``newton``
        (NewtonOptions), ``optimizer`` (OptimizerSettings).
    """
    cell = config["cell"]
    if not cell["size"] > 0:
        raise ValueError(f"cell.size must be positive, got {cell['size']}")
    n, sites = _sites(cell)
    symmetry = _symmetry(cell, n)
    base = _base_metrics(cell, n, symmetry)
    initial = initial_design(base, cell["size"], sites=sites, euler=cell["euler"] or None,
                             radii=_radii(cell, base), seed=cell["seed"], min_separation=cell["min_separation"],
                             symmetry=symmetry)
    p = {**DEFAULTS["parameters"], **config["parameters"]}  # (stored configurations from before the thickness)
    material = config["material"]  # (the design files' message form, "material.thickness must be ...")
    for key, what in (("youngs_modulus", "Pa"), ("thickness", "m")):
        if not (math.isfinite(material[key]) and material[key] > 0):
            raise ValueError(f"material.{key} must be a positive number ({what}), got {material[key]}")
    thickness_bounds = _thickness_bounds(p, material["thickness"], cell)
    if thickness_bounds is not None:
        initial = replace(initial, thickness=float(material["thickness"]))
    space = DesignSpace(base, cell["size"], initial, {g: p[g] for g in ("sites", "euler", "radii")},
                        site_move=p["site_move"], euler_move=p["euler_move"], radius_bounds=tuple(p["radius_bounds"]),
                        symmetry=symmetry, thickness_bounds=thickness_bounds)
    _check_radius_bounds(space)
    try:
        space.cell(initial)  # its sites checked as every design's are (coincident ones, say)
    except ValueError as error:
        raise ValueError(f"cell: the initial design: {error}") from None
    mesh = config["mesh"]
    if not (math.isfinite(mesh["target_edge_length"]) and mesh["target_edge_length"] >= MIN_TARGET_EDGE_LENGTH) \
            and mesh["target_edge_length"] != 0:
        raise ValueError(f"mesh.target_edge_length must be 0 (the coarse shell) or at least {MIN_TARGET_EDGE_LENGTH:g} "
                         f"(x cell size), got {mesh['target_edge_length']}")
    if not 0 <= mesh["merge_tolerance"] <= MAX_MERGE_TOLERANCE:  # (NaN fails too)
        raise ValueError(f"mesh.merge_tolerance must be in [0, {MAX_MERGE_TOLERANCE}] (x cell size; 0: the "
                         f"shell's default), got {mesh['merge_tolerance']}")
    # (stored configurations from before cell.kind were all shells)
    mesh_settings = _structure_settings(cell.get("kind", "shell"), {**DEFAULTS["mesh"], **mesh})
    output = config["output"]
    if output["surface_model"] not in ("", "linear", "nonlinear"):
        raise ValueError(f'output.surface_model must be "", "linear" or "nonlinear", got {output["surface_model"]!r}')
    if not 1 <= output["tiling"] <= MAX_TILING:
        raise ValueError(f"output.tiling must be from 1 to {MAX_TILING} (k of the k x k x k tiling written), "
                         f"got {output['tiling']}")
    if not 2 <= output["surface_resolution"] <= MAX_SURFACE_RESOLUTION:
        raise ValueError(f"output.surface_resolution must be from 2 to {MAX_SURFACE_RESOLUTION} (polar angles of "
                         f"the plotted profile), got {output['surface_resolution']}")
    optimizer = dict(config["optimizer"])
    starts, screen, keep = optimizer.pop("starts"), optimizer.pop("screen_iterations"), optimizer.pop("keep")
    if starts < 1:
        raise ValueError(f"optimizer.starts must be at least 1, got {starts}")
    if screen < 0 or (screen and not (starts > 1 and 1 <= keep < starts and screen < optimizer["max_iterations"])):
        raise ValueError(f"optimizer.screen_iterations = {screen} and keep = {keep} need starts > 1, "
                         f"1 <= keep < starts ({starts}) and 0 < screen_iterations < max_iterations "
                         f"({optimizer['max_iterations']}); screen_iterations = 0 screens nothing")
    if starts > 1 and (cell["lattice"] or isinstance(cell["sites"], list)) and cell["euler"]:
        raise ValueError("optimizer.starts > 1 needs a random initial design (random sites or rotations): with "
                         "given sites and cell.euler every seed starts from the same design")
    newton = config["newton"]
    if not (0 < newton["tolerance"] < math.inf and newton["max_iterations"] >= 1):
        raise ValueError("newton.tolerance must be a positive finite number and newton.max_iterations at least 1, "
                         f"got {newton['tolerance']} and {newton['max_iterations']}")
    objective = build_objective(config["objective"])
    if objective.strength is not None and not isinstance(mesh_settings, MeshSettings):
        raise ValueError('objective "strength" needs cell.kind = "shell" (it reads the walls\' membrane stresses)')
    return {
        "space": space,
        "objective": objective,
        "material": MaterialSpec.from_dict(config["material"]).material(),
        "mesh": mesh_settings,
        "newton": NewtonOptions(tolerance=newton["tolerance"], max_iterations=newton["max_iterations"]),
        "optimizer": OptimizerSettings(**optimizer),
    }


@dataclass(frozen=True)
class DesignSettings:
    """A design run's settings, built once: the normalized configuration (stored in checkpoints and results)
    and the objects it describes (:func:`build`)."""

    config: dict
    space: object
    objective: object
    material: object
    mesh: object
    newton: object
    optimizer: object

    @classmethod
    def read(cls, source):
        """The settings of a configuration dict or TOML file (settings are returned as they are).

        Raises
        ------
        FileNotFoundError
        ValueError
            Naming the bad table or key.
        """
        if isinstance(source, cls):
            return source
        config = _normalized(source if isinstance(source, dict) else read_toml(source))
        return cls(config=config, **build(config))  # every remaining check happens where the values are used

    @classmethod
    def of(cls, config):
        """The settings of an already normalized configuration (:func:`validate_config`'s, or one derived from it)."""
        return cls(config=config, **build(config))

    def cell_spec(self, cell, final):
        """The :class:`~starvoronoi.specs.CellSpec` of a run's ``final`` parameters (``Design.to_dict()``)
        and their built (wrapped) ``cell``: explicit sites, a metric spec per site, the mesh settings in
        metres."""
        names = self.config["cell"]["metric"]
        names = names if isinstance(names, list) else [names] * len(cell.sites)
        metrics = tuple(MetricSpec(shape=name, euler=tuple(e), radii=tuple(r))
                        for name, e, r in zip(names, final["euler"], final["radii"]))
        return CellSpec(size=cell.size, lattice=None, sites=tuple(map(tuple, cell.sites.tolist())), metrics=metrics,
                        mesh=self.mesh.spec(cell.size))
