"""The design vector ``u`` of a periodic cell (paper §3.5, §4.1): site coordinates, per-site Euler angles of
the metric, per-vertex metric radii.

Full parameter vector ``p`` (the column layout of :meth:`ShellMesh.parameter_jacobian`)::

    p = [sites (3 n: x0, y0, z0, x1, ...), euler (3 n: alpha0, beta0, gamma0, ...), radii (V_0 + V_1 + ...)]

Site ``i``'s metric is ``base_i.with_radii(radii_i).rotated(euler_i)`` (:func:`design_metrics`). Each group can
be switched off (kept at its initial value). The optimizer sees only the free entries, each mapped affinely onto
``[0, 1]`` between its bounds, so every variable has the same scale (MMA's asymptotes and the
Levenberg-Marquardt damping are not scale invariant).

Bounds
------
- sites: the initial position ``± site_move * a``. A site leaving the cell is wrapped back into it (the lattice
  is periodic, so the structure is the same and ``d(wrapped)/d(site) = I``).
- Euler angles: the initial angles ``± euler_move`` (radians).
- radii: ``radius_bounds`` times the base metric's radii. Only ratios of radii matter (the distance is
  positively homogeneous), so one common scale of every metric is a flat direction; the bounds keep it finite.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from starvoronoi.diagram.jacobian import design_metrics
from starvoronoi.geometry.metric import Metric
from starvoronoi.periodic import UnitCell, lattices

METRIC_SHAPES = {
    "tetrahedron": Metric.tetrahedron,
    "octahedron": Metric.octahedron,
    "cube": Metric.cube,
    "icosahedron": Metric.icosahedron,
    "subdivided_octahedron": Metric.subdivided_octahedron,
}
"""Library metrics a configuration may name (``sv.Metric`` class methods)."""

LATTICES = {"sc": lattices.sc_sites, "bcc": lattices.bcc_sites, "fcc": lattices.fcc_sites}
"""Regular site layouts a configuration may name instead of random sites."""

GROUPS = ("sites", "euler", "radii")
"""The parameter groups, in the order of the full vector."""


@dataclass(frozen=True, eq=False)
class Design:
    """One point of the design space.

    Attributes
    ----------
    sites : (n, 3) float array
        Site positions, m (not wrapped: may leave the cell by up to the site bounds).
    euler : (n, 3) float array
        Per-site Euler angles of the metric, radians (``Metric.rotated``).
    radii : tuple of n (V_i,) float arrays
        Per-site metric vertex radii (``Metric.with_radii``).
    """

    sites: np.ndarray
    euler: np.ndarray
    radii: tuple

    @property
    def vector(self):
        """The full parameter vector ``p`` (module notes)."""
        return np.concatenate([self.sites.ravel(), self.euler.ravel(), *self.radii])

    def to_dict(self):
        """JSON-ready lists."""
        return {"sites": self.sites.tolist(), "euler": self.euler.tolist(), "radii": [r.tolist() for r in self.radii]}


def random_rotations(n, rng):
    """Euler angles ``(n, 3)`` of ``n`` uniformly random rotations (Haar measure), in the convention of
    :func:`starvoronoi.geometry.metric.euler_matrix` (extrinsic x, y, z)."""
    return Rotation.random(n, random_state=rng).as_euler("xyz")


def initial_design(base_metrics, size, sites=None, euler=None, radii=None, seed=0, min_separation=0.05):
    """A seeded starting design as in the paper: random sites and randomly rotated base metrics.

    Parameters
    ----------
    base_metrics : sequence of n Metric
        The per-site base shapes.
    size : float
        Cell side ``a``, m.
    sites : (n, 3) array_like, optional
        Site positions (m); default uniformly random, at least ``min_separation * a`` apart periodically.
    euler : (n, 3) array_like, optional
        Euler angles; default uniformly random rotations.
    radii : sequence of n arrays, optional
        Metric radii; default the base metrics' radii.
    seed : int
        Seed of the random choices (sites first, then rotations).
    min_separation : float
        For random sites, relative to ``size``.

    Returns
    -------
    Design
    """
    n = len(base_metrics)
    rng = np.random.default_rng(seed)
    if sites is None:
        sites = lattices.random_sites(n, size, rng, min_separation)
    sites = np.array(sites, dtype=float)
    if sites.shape != (n, 3) or not np.all(np.isfinite(sites)):
        raise ValueError(f"sites must be a finite ({n}, 3) array, got shape {sites.shape}")
    euler = random_rotations(n, rng) if euler is None else np.array(euler, dtype=float)
    if euler.shape != (n, 3) or not np.all(np.isfinite(euler)):
        raise ValueError(f"euler must be a finite ({n}, 3) array of radians, got shape {euler.shape}")
    if radii is None:
        radii = [m.radii for m in base_metrics]
    radii = tuple(np.array(r, dtype=float) for r in radii)
    if len(radii) != n:
        raise ValueError(f"radii: got {len(radii)} arrays for {n} sites")
    for i, (m, r) in enumerate(zip(base_metrics, radii)):
        if r.shape != (len(m.vertices),) or not np.all(np.isfinite(r) & (r > 0)):
            raise ValueError(f"radii[{i}] must be {len(m.vertices)} positive radii, got shape {r.shape}")
    return Design(sites, euler, radii)


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """Free parameters, their bounds and the map between designs and the optimizer's ``[0, 1]`` variables.

    Parameters
    ----------
    base_metrics : tuple of n Metric
        Per-site base shapes (only vertex directions and faces are used).
    size : float
        Cell side ``a``, m.
    initial : Design
        The starting design; the bounds of sites and angles are centred on it.
    free : dict
        ``{"sites": bool, "euler": bool, "radii": bool}``.
    site_move : float
        Site bound half-width, relative to ``size``.
    euler_move : float
        Euler angle bound half-width, radians.
    radius_bounds : (2,) float
        Radius bounds relative to the base radii.
    """

    base_metrics: tuple
    size: float
    initial: Design
    free: dict
    site_move: float = 0.5
    euler_move: float = np.pi
    radius_bounds: tuple = (0.5, 2.0)

    def __post_init__(self):
        if set(self.free) != set(GROUPS):
            raise ValueError(f"free must name exactly the groups {GROUPS}, got {sorted(self.free)}")
        if not any(self.free.values()):
            raise ValueError("no parameter group is free: set at least one of sites, euler, radii")
        if not (0 < self.site_move <= 1):
            raise ValueError(f"site_move must be in (0, 1] (cell sizes), got {self.site_move!r}")
        if not (0 < self.euler_move <= 2 * np.pi):
            raise ValueError(f"euler_move must be in (0, 2 pi] radians, got {self.euler_move!r}")
        lo, hi = self.radius_bounds
        if not (0 < lo <= 1 <= hi):
            raise ValueError(f"radius_bounds must satisfy 0 < low <= 1 <= high, got {self.radius_bounds!r}")

    @property
    def n_sites(self):
        return len(self.base_metrics)

    @property
    def counts(self):
        """``(n,)`` metric vertex counts."""
        return np.array([len(m.vertices) for m in self.base_metrics])

    def group_of(self):
        """``(len(p),)`` group name of each full-vector entry."""
        n = self.n_sites
        return np.array(["sites"] * 3 * n + ["euler"] * 3 * n + ["radii"] * int(self.counts.sum()))

    @property
    def mask(self):
        """``(len(p),)`` bool: the free entries of the full vector."""
        return np.array([self.free[g] for g in self.group_of()])

    def full_bounds(self):
        """``(lo, hi)`` of the full vector."""
        p0 = self.initial.vector
        groups = self.group_of()
        base_radii = np.concatenate([m.radii for m in self.base_metrics])
        half = np.where(groups == "sites", self.site_move * self.size, self.euler_move)
        lo, hi = p0 - half, p0 + half
        radius = groups == "radii"
        lo[radius] = self.radius_bounds[0] * base_radii
        hi[radius] = self.radius_bounds[1] * base_radii
        return lo, hi

    @property
    def n_free(self):
        return int(self.mask.sum())

    def to_unit(self, design):
        """The optimizer variables ``z in [0, 1]^n_free`` of a design (clipped to the bounds)."""
        lo, hi = self.full_bounds()
        m = self.mask
        return np.clip((design.vector[m] - lo[m]) / (hi[m] - lo[m]), 0.0, 1.0)

    def from_unit(self, z):
        """The design of optimizer variables ``z`` (fixed groups keep their initial values)."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self.n_free,) or not np.all(np.isfinite(z)):
            raise ValueError(f"z must be a finite ({self.n_free},) array, got shape {z.shape}")
        lo, hi = self.full_bounds()
        m = self.mask
        p = self.initial.vector.copy()
        p[m] = lo[m] + np.clip(z, 0.0, 1.0) * (hi[m] - lo[m])
        return self.design_of(p)

    def design_of(self, p):
        """Split a full vector into a :class:`Design`."""
        n = self.n_sites
        offsets = 6 * n + np.concatenate([[0], np.cumsum(self.counts)])
        radii = tuple(p[offsets[i]:offsets[i + 1]].copy() for i in range(n))
        return Design(p[:3 * n].reshape(n, 3).copy(), p[3 * n:6 * n].reshape(n, 3).copy(), radii)

    def unit_scale(self):
        """``(n_free,)`` ``dp/dz`` of the free entries (chain rule factor from full-vector gradients to ``z``)."""
        lo, hi = self.full_bounds()
        return (hi - lo)[self.mask]

    def metrics(self, design):
        """Per-site metrics of a design."""
        return design_metrics(list(self.base_metrics), design.euler, list(design.radii))

    def cell(self, design):
        """The :class:`UnitCell` of a design, sites wrapped into ``[-a/2, a/2)^3``."""
        a = self.size
        wrapped = np.mod(design.sites + 0.5 * a, a) - 0.5 * a
        wrapped[wrapped >= 0.5 * a] = -0.5 * a  # rounding of mod at the top face
        return UnitCell(wrapped, self.metrics(design), a)
