"""The design vector ``u`` of a periodic cell (paper §3.5, §4.1): site coordinates, per-site Euler angles of
the metric, per-vertex metric radii.

Full parameter vector ``p`` (the column layout of :meth:`ShellMesh.parameter_jacobian`)::

    p = [sites (3 n: x0, y0, z0, x1, ...), euler (3 n: alpha0, beta0, gamma0, ...), radii (V_0 + V_1 + ...),
         thickness (h, m: only if it is a design variable)]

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
- thickness (optional, ``thickness_bounds`` in m): the shell thickness ``h`` of every wall. At fixed geometry
  it sets the density (``rho = A h / a^3``) and the stiffnesses (membrane ``~ h``, bending ``~ h^3``).

Symmetric designs
-----------------
A design space may be restricted to cells invariant under a group of signed permutations ``G`` of the axes
(:class:`SymmetryMap`, :data:`SYMMETRIES`; each maps the cell ``[-a/2, a/2]^3``, its planes and the lattice onto
themselves). The first ``n / |G|`` sites are the generators, the only free ones; element ``k`` of the group
(after the identity) maps generator ``g`` to site ``k n / |G| + g``: position ``G s``, metric ``G M`` (the
generator's metric mapped by ``G``). A metric mapped by a rotation is the base metric at rotation ``G R``; by a
reflection it is the mirrored base ``G B`` (faces reversed to stay outward) at rotation ``G R G^T``, so the image
keeps its generator's radii either way. Since ``G`` maps the cell planes onto each other, the shell is as
symmetric as the structure, and so are its mechanics: under a stretch along x, both :data:`SYMMETRIES` give
``eps_y = eps_z`` to rounding.
"""

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from starvoronoi.geometry.metric import Metric, euler_matrix, euler_matrix_derivative
from starvoronoi.geometry.metric_parameters import design_metrics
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
class SymmetryMap:
    """The map ``s -> matrix @ s`` of a cell's sites (module notes).

    Attributes
    ----------
    matrix : (3, 3) int array
        A signed permutation of the axes (it maps the cell and the cube lattice onto themselves).
    """

    matrix: np.ndarray

    def __post_init__(self):
        g = np.asarray(self.matrix)
        if g.shape != (3, 3) or not np.all(np.isin(g, (-1, 0, 1))) or not np.array_equal(np.abs(g) @ np.abs(g).T,
                                                                                          np.eye(3)):
            raise ValueError(f"a symmetry matrix must be a signed permutation of the axes (so that it maps the "
                             f"cell and the cube lattice onto themselves), got {g.tolist()}")

    @property
    def reflects(self):
        """Whether the map reverses orientation (its images' metrics are mirrored)."""
        return np.linalg.det(self.matrix) < 0

    def apply(self, points):
        """Images of points ``(..., 3)`` (m; exact: a signed permutation of coordinates)."""
        return np.asarray(points, float) @ np.asarray(self.matrix, float).T


_QUARTER_TURN_X = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # y -> z, z -> -y

SYMMETRIES = {
    "none": (),
    "mirror_yz": (SymmetryMap(np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]])),),
    "quarter_turns_x": tuple(SymmetryMap(np.linalg.matrix_power(_QUARTER_TURN_X, k)) for k in (1, 2, 3)),
}
"""Cell symmetries a configuration may name: the group elements other than the identity. Both fix x and
exchange y and z."""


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
    thickness : float or None
        Shell thickness ``h``, m, when it is a design variable (None: the material's).
    """

    sites: np.ndarray
    euler: np.ndarray
    radii: tuple
    thickness: float = None

    @property
    def vector(self):
        """The full parameter vector ``p`` (module notes)."""
        extra = [] if self.thickness is None else [[self.thickness]]
        return np.concatenate([self.sites.ravel(), self.euler.ravel(), *self.radii, *extra])

    def to_dict(self):
        """JSON-ready lists (and the thickness, m, if it is a design variable)."""
        out = {"sites": self.sites.tolist(), "euler": self.euler.tolist(), "radii": [r.tolist() for r in self.radii]}
        if self.thickness is not None:
            out["thickness"] = float(self.thickness)
        return out


def random_rotations(n, rng):
    """Euler angles ``(n, 3)`` of ``n`` uniformly random rotations (Haar measure), in the convention of
    :func:`starvoronoi.geometry.metric.euler_matrix` (extrinsic x, y, z)."""
    return Rotation.random(n, random_state=rng).as_euler("xyz")


def image_base(base, symmetry_map):
    """The base metric of the image by a :class:`SymmetryMap` of a site with base ``base``: ``base`` itself for
    a rotation, its mirror image (faces reversed, so still outward) for a reflection."""
    if not symmetry_map.reflects:
        return base
    return Metric(symmetry_map.apply(base.vertices), base.faces[:, ::-1].copy())


def symmetric_bases(generator_bases, symmetry):
    """Per-site base metrics of a symmetric design: the generators', then each group element's images."""
    generator_bases = tuple(generator_bases)
    return generator_bases + tuple(image_base(m, g) for g in symmetry for m in generator_bases)


def _image_rotation(symmetry_map, rotation):
    """``R'`` with ``R' H = G R`` (``H = G`` for a reflection, else ``I``; see the module notes)."""
    g = np.asarray(symmetry_map.matrix, float)
    return g @ rotation @ g.T if symmetry_map.reflects else g @ rotation


def symmetric_sites(n_generators, size, rng, min_separation, symmetry):
    """Random generator sites whose images under ``symmetry`` (``(n_generators * |G|, 3)``, generators first)
    are all at least ``min_separation * size`` apart periodically.

    Raises
    ------
    ValueError
        If no such layout is found in ``1000 * n_generators`` draws.
    """
    a = float(size)
    orbits = []
    for _ in range(1000 * n_generators):
        point = rng.uniform(-0.5 * a, 0.5 * a, 3)
        orbit = np.array([point] + [g.apply(point) for g in symmetry])
        points = np.concatenate([orbit] + orbits)
        delta = points[:, None] - points[None]
        delta -= a * np.round(delta / a)
        distance = np.linalg.norm(delta, axis=2) + np.eye(len(points)) * a
        if distance.min() >= min_separation * a:
            orbits.append(orbit)
            if len(orbits) == n_generators:
                return np.concatenate([np.stack([o[k] for o in orbits]) for k in range(len(symmetry) + 1)])
    raise ValueError(f"could not place {n_generators} generator sites whose images are at least "
                     f"{min_separation} * size apart")


def with_images(design, symmetry):
    """``design`` with every image site recomputed from its generator (module notes); ``symmetry`` as in
    :data:`SYMMETRIES`."""
    if not symmetry:
        return design
    n = len(design.sites)
    m = n // (len(symmetry) + 1)
    sites, euler, radii = design.sites.copy(), design.euler.copy(), list(design.radii)
    for k, g in enumerate(symmetry, start=1):
        for i in range(m):
            sites[k * m + i] = g.apply(design.sites[i])
            rotation = _image_rotation(g, euler_matrix(design.euler[i]))
            euler[k * m + i] = Rotation.from_matrix(rotation).as_euler("xyz")
            radii[k * m + i] = design.radii[i].copy()
    return Design(sites, euler, tuple(radii), design.thickness)


def initial_design(base_metrics, size, sites=None, euler=None, radii=None, seed=0, min_separation=0.05,
                   symmetry=()):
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
    symmetry : tuple of SymmetryMap
        A group of :data:`SYMMETRIES`: random sites and rotations are drawn for the generators only, and the
        images follow from the generators (given ones must already be their generators' images).

    Returns
    -------
    Design
    """
    n = len(base_metrics)
    rng = np.random.default_rng(seed)
    order = len(symmetry) + 1
    if n % order:
        raise ValueError(f"{n} sites do not split into orbits of the symmetry's {order} elements")
    if sites is None:
        sites = symmetric_sites(n // order, size, rng, min_separation, symmetry) if symmetry else \
            lattices.random_sites(n, size, rng, min_separation)
    sites = np.array(sites, dtype=float)
    if sites.shape != (n, 3) or not np.all(np.isfinite(sites)):
        raise ValueError(f"sites must be a finite ({n}, 3) array, got shape {sites.shape}")
    given_euler = euler is not None
    if not given_euler:  # the images' rotations follow from the generators'
        euler = np.concatenate([random_rotations(n // order, rng), np.zeros((n - n // order, 3))])
    euler = np.array(euler, dtype=float)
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
    design = Design(sites, euler, radii)
    symmetric = with_images(design, symmetry)
    if not _same_design(design if given_euler else replace(design, euler=symmetric.euler), symmetric, size):
        raise ValueError("the given sites, euler angles or radii are not symmetric: every image site must be its "
                         "generator's image (cell notes in design.parameters)")
    return symmetric


def _same_design(a, b, size):
    """Whether two designs have the same sites, rotations and radii (to rounding)."""
    rotations = [np.abs(euler_matrix(e) - euler_matrix(f)).max() for e, f in zip(a.euler, b.euler)]
    return (np.abs(a.sites - b.sites).max() <= 1e-9 * size and max(rotations) <= 1e-9
            and all(np.allclose(r, q, rtol=1e-9, atol=0.0) for r, q in zip(a.radii, b.radii)))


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
    symmetry : tuple of SymmetryMap
        The cell's symmetry group without the identity (:data:`SYMMETRIES`; module notes): only the generator
        sites' entries are free, ``base_metrics`` and ``initial`` must be symmetric under it
        (:func:`symmetric_bases`, ``initial_design(..., symmetry=)``).
    thickness_bounds : (2,) float or None
        Bounds of the shell thickness ``h`` (m) when it is a design variable (``initial.thickness`` then
        gives its start); None: ``h`` is the material's.
    """

    base_metrics: tuple
    size: float
    initial: Design
    free: dict
    site_move: float = 0.5
    euler_move: float = np.pi
    radius_bounds: tuple = (0.5, 2.0)
    symmetry: tuple = ()
    thickness_bounds: tuple = None

    def __post_init__(self):
        self._check_thickness()
        if set(self.free) != set(GROUPS):
            raise ValueError(f"free must name exactly the groups {GROUPS}, got {sorted(self.free)}")
        if not any(self.free.values()):
            raise ValueError("no parameter group is free: set at least one of sites, euler, radii")
        if not (0 < self.site_move <= 1):
            raise ValueError(f"site_move must be in (0, 1] (cell sizes), got {self.site_move!r}")
        if not (0 < self.euler_move <= 2 * np.pi):
            raise ValueError(f"euler_move must be in (0, 2 pi] radians, got {self.euler_move!r}")
        lo, hi = self.radius_bounds
        if not (0 < lo <= 1 <= hi < np.inf):
            raise ValueError(f"radius_bounds must satisfy 0 < low <= 1 <= high < inf, got {self.radius_bounds!r}")
        if not all(isinstance(g, SymmetryMap) for g in self.symmetry):
            raise ValueError("symmetry must be a tuple of SymmetryMap (see SYMMETRIES)")
        order = len(self.symmetry) + 1
        if self.n_sites % order:
            raise ValueError(f"{self.n_sites} sites do not split into orbits of the symmetry's {order} elements")
        expected = symmetric_bases(self.base_metrics[:self.n_sites // order], self.symmetry)
        if any(not np.array_equal(a.vertices, b.vertices) or not np.array_equal(a.faces, b.faces)
               for a, b in zip(expected, self.base_metrics)):
            raise ValueError("base_metrics are not symmetric: the images' bases must be symmetric_bases(...)")
        if not _same_design(self.initial, with_images(self.initial, self.symmetry), self.size):
            raise ValueError("the initial design is not symmetric under the design space's symmetry")

    def _check_thickness(self):
        h = self.initial.thickness
        if self.thickness_bounds is None:
            if h is not None:
                raise ValueError("the initial design has a thickness but thickness_bounds are not given")
            return
        lo, hi = self.thickness_bounds
        if h is None:
            raise ValueError("thickness_bounds need the initial design's thickness (initial.thickness)")
        if not (np.isfinite(hi) and 0 < lo <= h <= hi):
            raise ValueError(f"thickness bounds must satisfy 0 < low <= thickness <= high (m), got "
                             f"{list(self.thickness_bounds)} for the thickness {h:g}")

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
        extra = [] if self.thickness_bounds is None else ["thickness"]
        return np.array(["sites"] * 3 * n + ["euler"] * 3 * n + ["radii"] * int(self.counts.sum()) + extra)

    def site_of(self):
        """``(len(p),)`` the site each full-vector entry belongs to (-1: the thickness, common to all)."""
        n = self.n_sites
        extra = [] if self.thickness_bounds is None else [[-1]]
        return np.concatenate([np.repeat(np.arange(n), 3)] * 2 + [np.repeat(np.arange(n), self.counts)] + extra)

    @property
    def mask(self):
        """``(len(p),)`` bool: the free entries of the full vector (the generators' only, for a symmetry)."""
        generator = self.site_of() < self.n_sites // (len(self.symmetry) + 1)
        return np.array([self.free.get(g, True) for g in self.group_of()]) & generator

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
        if self.thickness_bounds is not None:
            lo[-1], hi[-1] = self.thickness_bounds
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
        return with_images(self.design_of(p), self.symmetry)

    def design_of(self, p):
        """Split a full vector into a :class:`Design`."""
        n = self.n_sites
        offsets = 6 * n + np.concatenate([[0], np.cumsum(self.counts)])
        radii = tuple(p[offsets[i]:offsets[i + 1]].copy() for i in range(n))
        thickness = None if self.thickness_bounds is None else float(p[offsets[-1]])
        return Design(p[:3 * n].reshape(n, 3).copy(), p[3 * n:6 * n].reshape(n, 3).copy(), radii, thickness)

    def unit_scale(self):
        """``(n_free,)`` ``dp/dz`` of the free entries (chain rule factor from full-vector gradients to ``z``)."""
        lo, hi = self.full_bounds()
        return (hi - lo)[self.mask]

    def unit_gradient(self, dp, design):
        """Gradients ``(..., n_p)`` w.r.t. the full vector at ``design`` -> w.r.t. the optimizer variables ``z``
        (through the images of a symmetric design, :meth:`image_chain`)."""
        if self.symmetry:
            dp = dp @ self.image_chain(design)
        return dp[..., self.mask] * self.unit_scale()

    def image_chain(self, design):
        """``(n_p, n_p)`` derivative of the full vector of ``with_images(design)`` w.r.t. the full vector, whose
        image entries it ignores: a gradient ``dL/dp`` of a symmetric design becomes ``dL/dp @ chain`` on the
        generators' entries (zero on the images').

        The image's Euler angles ``e'`` satisfy ``R(e') = G R(e) H^T``; their derivative solves
        ``sum_m dR(e')/de'_m c_m = G dR(e)/de_j H^T`` (9 equations, consistent, least squares).
        """
        n = self.n_sites
        m = n // (len(self.symmetry) + 1)
        offsets = 6 * n + np.concatenate([[0], np.cumsum(self.counts)])
        chain = np.zeros((len(design.vector),) * 2)
        generator = self.site_of() < m
        chain[generator, generator] = 1.0
        for k, symmetry_map in enumerate(self.symmetry, start=1):
            for i in range(m):
                j = k * m + i
                chain[3 * j:3 * j + 3, 3 * i:3 * i + 3] = symmetry_map.matrix
                image_derivative = euler_matrix_derivative(design.euler[j]).reshape(3, 9).T
                # R -> G R H^T is linear: the generator's rotation derivatives map the same way
                wanted = np.stack([_image_rotation(symmetry_map, d)
                                   for d in euler_matrix_derivative(design.euler[i])]).reshape(3, 9).T
                chain[3 * n + 3 * j:3 * n + 3 * j + 3, 3 * n + 3 * i:3 * n + 3 * i + 3] = np.linalg.lstsq(
                    image_derivative, wanted, rcond=None)[0]
                chain[offsets[j]:offsets[j + 1], offsets[i]:offsets[i + 1]] = np.eye(self.counts[i])
        return chain

    def metrics(self, design):
        """Per-site metrics of a design; an image's is its generator's mapped exactly (a signed permutation of
        coordinates), so that the cell's symmetry holds to the last bit and its ties are exact ties."""
        metrics = design_metrics(list(self.base_metrics), design.euler, list(design.radii))
        m = self.n_sites // (len(self.symmetry) + 1)
        for k, g in enumerate(self.symmetry, start=1):
            for i in range(m):
                metrics[k * m + i] = Metric(g.apply(metrics[i].vertices), self.base_metrics[k * m + i].faces)
        return metrics

    def cell(self, design):
        """The :class:`UnitCell` of a design, sites wrapped into ``[-a/2, a/2)^3``."""
        a = self.size
        wrapped = np.mod(design.sites + 0.5 * a, a) - 0.5 * a
        wrapped[wrapped >= 0.5 * a] = -0.5 * a  # rounding of mod at the top face
        return UnitCell(wrapped, self.metrics(design), a)
