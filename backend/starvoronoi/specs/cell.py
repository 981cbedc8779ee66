"""The cell spec: a periodic unit cell's sites, metrics, size and how its shell is meshed.

Keys (the job payloads' ``cell``; lengths in metres)::

    lattice = "bcc"              # "sc", "bcc", "fcc" or "random"; or sites = [[x, y, z], ...] instead
    n_sites = 3                  # random lattices only
    seed = 0
    min_separation = 0.05        # x size
    size = 0.01
    metric = {...}               # one metric spec (:mod:`.metric`) for every site, or a list of one per site
    exclude_self = true          # the mesh settings (:class:`MeshSpec`)
    target_edge_length = null    # m; null: the coarse shell
    merge_tolerance = null       # x size; null: the shell's default, 0: the exact diagram
"""

from dataclasses import dataclass, field

import numpy as np

from starvoronoi._checks import boolean, choice, fail, finite, key_path, table
from starvoronoi.periodic import UnitCell, lattices

from .metric import MetricSpec

LATTICES = ("sc", "bcc", "fcc", "random")
MESH_KEYS = ("exclude_self", "target_edge_length", "merge_tolerance")
CELL_KEYS = ("lattice", "sites", "n_sites", "size", "seed", "min_separation", "metric") + MESH_KEYS

MAX_TRIANGLES = 300_000
"""The most triangles a job builds for one mesh (a refined cell times its tiling); about 30 s of refinement
on one core. A refined cell has about ``REFINED_TRIANGLES_PER_AREA`` triangles per ``h^2`` of shell area."""

REFINED_TRIANGLES_PER_AREA = 7.0
"""Triangles per ``h^2`` of shell area after refining to edge length ``h``, measured at ``h = 0.02 .. 0.1 a``:
5.1 (SC octahedra), 6.6 - 7.6 (BCC icosahedra), 7.1 - 7.9 (3 random icosahedral sites); about three times
``area / (sqrt(3)/4 h^2)``, the count of equilateral triangles of side h."""


@dataclass(frozen=True)
class MeshSpec:
    """How a cell's shell is meshed (:meth:`UnitCell.shell_mesh`).

    Attributes
    ----------
    exclude_self : bool
    target_edge_length : float or None
        Refinement edge length, m (None: the coarse shell).
    merge_tolerance : float or None
        Relative to the cell size (None: the shell's default; 0 keeps the exact diagram).
    """

    exclude_self: bool = True
    target_edge_length: float | None = None
    merge_tolerance: float | None = None

    @classmethod
    def from_dict(cls, spec, path="cell"):
        """The mesh settings among the keys of ``spec`` (a cell table)."""
        values = {}
        if spec.get("target_edge_length") is not None:
            values["target_edge_length"] = finite(spec["target_edge_length"], key_path(path, "target_edge_length"),
                                                  positive=True)
        if spec.get("merge_tolerance") is not None:  # (the shell checks its range)
            values["merge_tolerance"] = finite(spec["merge_tolerance"], key_path(path, "merge_tolerance"))
        return cls(exclude_self=boolean(spec.get("exclude_self", True), key_path(path, "exclude_self")), **values)

    def to_dict(self):
        return {key: getattr(self, key) for key in MESH_KEYS}

    def options(self):
        """The keyword arguments of :meth:`UnitCell.shell_mesh` (unset ones left out)."""
        options = {"exclude_self": self.exclude_self}
        for key in ("target_edge_length", "merge_tolerance"):
            if getattr(self, key) is not None:
                options[key] = getattr(self, key)
        return options


@dataclass(frozen=True)
class CellSpec:
    """A periodic unit cell (module notes): explicit ``sites`` or a ``lattice``, one metric spec for every
    site or one per site, and its :class:`MeshSpec`."""

    size: float = 0.01
    lattice: str | None = "bcc"
    sites: tuple | None = None
    n_sites: int = 3
    seed: int = 0
    min_separation: float = 0.05
    metrics: tuple = (MetricSpec(),)
    mesh: MeshSpec = field(default_factory=MeshSpec)

    @classmethod
    def from_dict(cls, spec, path="cell"):
        """The spec of a cell table (None: the defaults, a BCC cell of icosahedra)."""
        spec = table(spec, path, CELL_KEYS)
        values = {"size": finite(spec.get("size", 0.01), key_path(path, "size"), positive=True)}
        if "sites" in spec:
            if "lattice" in spec:
                fail(path, "give either lattice or sites, not both")
            values.update(lattice=None, sites=_sites(spec["sites"], key_path(path, "sites")))
        else:
            values["lattice"] = choice(spec.get("lattice", "bcc"), key_path(path, "lattice"), LATTICES)
        values["n_sites"] = finite(spec.get("n_sites", 3), key_path(path, "n_sites"), positive=True, integer=True)
        values["seed"] = finite(spec.get("seed", 0), key_path(path, "seed"), integer=True)
        values["min_separation"] = finite(spec.get("min_separation", 0.05), key_path(path, "min_separation"),
                                          positive=True)
        metric, where = spec.get("metric"), key_path(path, "metric")
        if isinstance(metric, list):
            values["metrics"] = tuple(MetricSpec.from_dict(m, f"{where}[{k}]") for k, m in enumerate(metric))
        else:
            values["metrics"] = (MetricSpec.from_dict(metric, where),)
        spec = cls(mesh=MeshSpec.from_dict(spec, path), **values)
        if spec.sites is not None:
            spec.check_metric_count(len(spec.sites), path)
        return spec

    def to_dict(self):
        """The cell table of this spec (``from_dict`` reads it back to an equal spec)."""
        out = {"size": self.size}
        if self.sites is not None:
            out["sites"] = [list(site) for site in self.sites]
        else:
            out["lattice"] = self.lattice
            if self.lattice == "random":
                out.update(n_sites=self.n_sites, seed=self.seed, min_separation=self.min_separation)
        metrics = [m.to_dict() for m in self.metrics]
        out["metric"] = metrics if len(metrics) > 1 or self.sites is not None else metrics[0]
        return {**out, **self.mesh.to_dict()}

    def check_metric_count(self, n_sites, path="cell"):
        """``ValueError`` unless there is one metric spec, or one per site."""
        if len(self.metrics) > 1 and len(self.metrics) != n_sites:
            fail(key_path(path, "metric"), f"lists {len(self.metrics)} metric specs for {n_sites} sites")

    def site_positions(self):
        """The sites ``(n, 3)``, m."""
        if self.sites is not None:
            return np.array(self.sites, dtype=float)
        if self.lattice == "random":
            return lattices.random_sites(self.n_sites, self.size, self.seed, self.min_separation)
        return getattr(lattices, f"{self.lattice}_sites")(self.size)

    def site_metrics(self, n_sites, path="cell"):
        """One metric per site (a spec that does not fit its shape is named: ``cell.metric[1]: radii ...``)."""
        self.check_metric_count(n_sites, path)
        if len(self.metrics) == 1:
            return _named(key_path(path, "metric"), self.metrics[0].build, n_sites)
        return [_named(f"{key_path(path, 'metric')}[{k}]", m.metric) for k, m in enumerate(self.metrics)]

    def cell(self):
        """The :class:`UnitCell`."""
        sites = self.site_positions()
        return UnitCell(sites, self.site_metrics(len(sites)), self.size)

    def shell(self, tiles=1):
        """``(cell, shell)``: the cell and its :class:`ShellMesh`; a refinement that would make more than
        :data:`MAX_TRIANGLES` in a ``tiles^3`` block is refused before it starts."""
        cell = self.cell()
        options = self.mesh.options()
        if self.mesh.target_edge_length is not None:
            coarse = cell.shell_mesh(exclude_self=self.mesh.exclude_self, merge_tolerance=self.mesh.merge_tolerance)
            check_refined_size(coarse.area, self.mesh.target_edge_length, cell.size, tiles)
        return cell, cell.shell_mesh(**options)


def _named(path, build, *args):
    """``build(*args)``, a ``ValueError`` prefixed by ``path``."""
    try:
        return build(*args)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _sites(value, path):
    """Explicit site positions as a tuple of ``(x, y, z)``."""
    try:
        sites = np.asarray(value, dtype=float) if isinstance(value, list) else None
    except (TypeError, ValueError):  # ragged lists, strings
        sites = None
    if sites is None or sites.ndim != 2 or sites.shape[1:] != (3,):
        fail(path, f"must be a list of [x, y, z] positions, got {value!r}")
    return tuple(tuple(site) for site in sites.tolist())


def check_refined_size(area, edge_length, size, tiles=1):
    """Raise ``ValueError`` if refining a shell of ``area`` (m^2) to ``edge_length`` (m) and tiling it
    ``tiles^3`` times would exceed :data:`MAX_TRIANGLES`."""
    estimate = REFINED_TRIANGLES_PER_AREA * area / edge_length**2 * tiles**3
    if estimate > MAX_TRIANGLES:
        raise ValueError(f"refining to an edge length of {edge_length:.3g} m ({edge_length / size:.3g} of the cell "
                         f"size){f' and tiling {tiles}x{tiles}x{tiles}' if tiles > 1 else ''} would make about "
                         f"{estimate:,.0f} triangles, over the limit of {MAX_TRIANGLES:,}: choose a longer "
                         "target_edge_length" + (" or a smaller tiling" if tiles > 1 else ""))
