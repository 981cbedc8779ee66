"""Site layouts that fill a domain: a cubic lattice clipped to the domain, jittered or not, or random sites.

Every layout keeps its sites **strictly inside** the domain with a clear gap to the boundary: a site
nearer to the boundary than ``clearance`` is dropped (its neighbours' cells fill the space), because a
site almost on the boundary makes a sliver cell as thin as its gap. The default clearance is
:data:`DEFAULT_CLEARANCE` times the lattice cell size (random layouts: times the mean site spacing);
whatever is asked, the gap is never below :data:`MIN_CLEARANCE` times the domain's bounding-box
diagonal, far above the distance at which :func:`starvoronoi.voronoi` rejects a site as "on the
boundary" (``config.SITE_GAP_REL_DIAGONAL`` of the diagonal).
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from starvoronoi.geometry.domain import Domain
from starvoronoi.geometry.metric import euler_matrix

LATTICE_BASES = {
    "sc": np.zeros((1, 3)),
    "bcc": np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]]),
    "fcc": np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]]),
}
"""Sites of one conventional cubic cell of each lattice, in units of the cell size, relative to its low
corner. The same order as :mod:`starvoronoi.periodic.lattices` (corner, then centre or face centres)."""

NEAREST_NEIGHBOUR = {"sc": 1.0, "bcc": np.sqrt(3.0) / 2.0, "fcc": np.sqrt(0.5)}
"""Nearest-neighbour distance of each lattice, in units of the cell size."""

DEFAULT_CLEARANCE = 0.1
"""Default gap between a site and the domain boundary, relative to the cell size (or mean spacing)."""

MIN_CLEARANCE = 1e-6
"""Smallest gap ever allowed, relative to the domain's bounding-box diagonal."""

MAX_JITTER = 0.25
"""Largest jitter radius, relative to the cell size: two jittered sites then stay at least
``(nearest-neighbour distance - 0.5) * cell size >= 0.2 * cell size`` apart."""

MAX_LATTICE_POINTS = 20_000_000
"""Largest number of lattice points a layout may enumerate over the domain's bounding box (memory bound:
a cell size far too small for the part is an error, not a hang)."""

MAX_RANDOM_SITES = 1_000_000
"""Largest count of a random layout (far beyond what a diagram is built for)."""

MAX_RANDOM_BATCHES = 1000
"""Batches of random candidates drawn before a random layout gives up."""

MAX_FRUITLESS_BATCHES = 20
"""Consecutive batches that add no site after which a random layout gives up (the domain is full)."""


@dataclass(frozen=True)
class SiteLayout:
    """Sites filling a domain and, for lattice layouts, which lattice site each one is.

    Attributes
    ----------
    sites : (n, 3) float64 array
        Positions, strictly inside the domain, in the domain's length unit.
    sublattice : (n,) int64 array
        Index of the basis site (row of ``LATTICE_BASES[lattice]``) each site repeats; -1 for sites
        that belong to no lattice (random layouts). Two sites are lattice-equivalent when they have
        the same non-negative sublattice: they differ by a lattice vector (before any jitter).
    cell_index : (n, 3) int64 array
        Integer coordinates of each site's lattice cell (zeros for random sites).
    lattice : str or None
        ``"sc"``, ``"bcc"``, ``"fcc"``, or None for random sites.
    cell_size : float or None
        Side of the conventional cubic cell (None for random sites).
    origin : (3,) float64 array
        Position of the lattice site of cell ``(0, 0, 0)``, sublattice 0.
    rotation : (3, 3) float64 array
        Columns are the lattice axes in the domain frame (identity: axis-aligned).
    clearance : float
        The gap to the boundary every site keeps, in length units.
    """

    sites: np.ndarray
    sublattice: np.ndarray
    cell_index: np.ndarray
    lattice: str | None
    cell_size: float | None
    origin: np.ndarray
    rotation: np.ndarray
    clearance: float

    def __len__(self):
        return len(self.sites)

    def lattice_equivalent(self, i, j):
        """Whether sites ``i`` and ``j`` (int arrays, broadcast) repeat the same lattice site."""
        a, b = self.sublattice[np.asarray(i)], self.sublattice[np.asarray(j)]
        return (a == b) & (a >= 0)


def _positive(value, name):
    if isinstance(value, bool) or not np.isscalar(value) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _vector3(value, name):
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return array


def rotation_matrix(rotation):
    """A rotation matrix from ``None`` (identity), Euler angles or a matrix.

    Parameters
    ----------
    rotation : None, (3,) array_like or (3, 3) array_like
        Euler angles in radians (extrinsic x, then y, then z, as :meth:`Metric.rotated`), or an
        orthonormal matrix with determinant +1.

    Returns
    -------
    (3, 3) float64 array

    Raises
    ------
    ValueError
        For any other shape, or a matrix that is not a proper rotation (to 1e-9).
    """
    if rotation is None:
        return np.eye(3)
    array = np.array(rotation, dtype=np.float64)
    if array.shape == (3,):
        return euler_matrix(array)
    if array.shape != (3, 3) or not np.all(np.isfinite(array)):
        raise ValueError(f"rotation must be 3 Euler angles or a 3x3 matrix, got shape {array.shape}")
    if not np.allclose(array.T @ array, np.eye(3), atol=1e-9) or np.linalg.det(array) < 0:
        raise ValueError("rotation matrix is not orthonormal with determinant +1")
    return array


def _clearance(domain, clearance, default):
    """The gap sites must keep from the boundary: ``clearance`` (or ``default``), floored."""
    lo, hi = domain.bounds
    floor = MIN_CLEARANCE * float(np.linalg.norm(hi - lo))
    gap = default if clearance is None else _positive(clearance, "clearance")
    return max(gap, floor)


def _keep_inside(domain, points, clearance):
    """Mask of points inside ``domain`` and at least ``clearance`` from its boundary."""
    inside = domain.contains(points)
    inside[inside] = domain.distance_to_boundary(points[inside]) >= clearance
    return inside


def _check_domain(domain):
    if not isinstance(domain, Domain):
        raise ValueError(f"domain must be a starvoronoi.Box or Domain, got {type(domain).__name__}")


def lattice_layout(domain, lattice="bcc", cell_size=1.0, origin=(0.0, 0.0, 0.0), rotation=None,
                   jitter=0.0, seed=None, clearance=None):
    """The sites of a cubic lattice that lie inside a domain (any closed mesh, convex or not).

    Parameters
    ----------
    domain : Box or Domain
    lattice : {"sc", "bcc", "fcc"}
        Simple, body-centred or face-centred cubic.
    cell_size : float
        Side of the conventional cubic cell, in length units.
    origin : (3,) array_like
        Where the lattice site of cell ``(0, 0, 0)``, sublattice 0, sits.
    rotation : None, (3,) or (3, 3) array_like
        Orientation of the lattice axes (see :func:`rotation_matrix`); site
        ``origin + rotation @ (cell_size * (cell + basis))``.
    jitter : float
        Radius of a uniformly random displacement in a ball, relative to ``cell_size``, applied to every
        site before clipping; ``0 <= jitter <= MAX_JITTER``.
    seed : int or numpy.random.Generator, optional
        Seed of the jitter.
    clearance : float, optional
        Smallest gap between a site and the boundary, in length units; default
        ``DEFAULT_CLEARANCE * cell_size`` (module notes).

    Returns
    -------
    SiteLayout
        Sites ordered by cell index (lexicographically) and then sublattice.

    Raises
    ------
    ValueError
        Unknown lattice, non-positive cell size, jitter out of range, bad origin/rotation, more than
        ``MAX_LATTICE_POINTS`` lattice points to enumerate, or no lattice site inside the domain.
    """
    _check_domain(domain)
    if lattice not in LATTICE_BASES:
        raise ValueError(f"lattice must be one of {sorted(LATTICE_BASES)}, got {lattice!r}")
    a = _positive(cell_size, "cell_size")
    origin = _vector3(origin, "origin")
    rotation = rotation_matrix(rotation)
    if isinstance(jitter, bool) or not np.isscalar(jitter) or not (0.0 <= jitter <= MAX_JITTER):
        raise ValueError(f"jitter must be a number in [0, {MAX_JITTER}] (x cell_size), got {jitter!r}")
    gap = _clearance(domain, clearance, DEFAULT_CLEARANCE * a)

    basis = LATTICE_BASES[lattice]
    # Lattice cells covering the domain: its bounding-box corners in lattice coordinates.
    lo, hi = domain.bounds
    corners = np.array([[(hi if (k >> axis) & 1 else lo)[axis] for axis in range(3)] for k in range(8)])
    local = (corners - origin) @ rotation / a
    first = np.floor(local.min(axis=0)).astype(np.int64) - 1
    last = np.ceil(local.max(axis=0)).astype(np.int64) + 1
    n_points = int(np.prod(last - first + 1)) * len(basis)
    if n_points > MAX_LATTICE_POINTS:
        raise ValueError(
            f"cell_size {a:g} needs {n_points:.3g} lattice points over the domain's bounding box, more than "
            f"MAX_LATTICE_POINTS = {MAX_LATTICE_POINTS:.3g}: use a larger cell size"
        )
    ranges = [np.arange(first[k], last[k] + 1) for k in range(3)]
    cells = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1).reshape(-1, 1, 3)
    cell_index = np.broadcast_to(cells, (len(cells), len(basis), 3)).reshape(-1, 3)
    sublattice = np.tile(np.arange(len(basis), dtype=np.int64), len(cells))
    sites = origin + (a * (cell_index + basis[sublattice])) @ rotation.T
    if jitter > 0:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        direction = rng.normal(size=sites.shape)
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = jitter * a * np.cbrt(rng.uniform(size=len(sites)))
        sites = sites + direction * radius[:, None]
    # Cheap box test first: the winding number costs one pass over the domain's triangles per point.
    near = np.all((sites >= lo - gap) & (sites <= hi + gap), axis=1)
    keep = np.flatnonzero(near)[_keep_inside(domain, sites[near], gap)]
    if keep.size == 0:
        raise ValueError(
            f"no {lattice} lattice site with cell size {a:g} lies inside the domain at least {gap:g} from "
            "its boundary: use a smaller cell size or a smaller clearance"
        )
    return SiteLayout(
        sites=np.ascontiguousarray(sites[keep]),
        sublattice=sublattice[keep],
        cell_index=cell_index[keep].astype(np.int64),
        lattice=lattice,
        cell_size=a,
        origin=origin,
        rotation=rotation,
        clearance=gap,
    )


def random_layout(domain, count, seed=None, min_separation=None, clearance=None):
    """``count`` uniformly random sites inside a domain, kept apart from each other and from the boundary.

    Parameters
    ----------
    domain : Box or Domain
    count : int
        Number of sites.
    seed : int or numpy.random.Generator, optional
    min_separation : float, optional
        Smallest distance between two sites, in length units; default a quarter of the mean spacing
        ``(volume / count)^(1/3)``. Candidates closer than this to an accepted site are discarded (dart
        throwing), so the layout is uniform among separated sets, not exactly Poisson.
    clearance : float, optional
        Smallest gap to the boundary, in length units; default ``DEFAULT_CLEARANCE`` times the mean
        spacing.

    Returns
    -------
    SiteLayout
        ``sublattice`` all -1 (no two sites are lattice-equivalent).

    Raises
    ------
    ValueError
        Non-positive count or separation, or when ``count`` sites cannot be placed: after
        ``MAX_FRUITLESS_BATCHES`` batches in a row add no site, or ``MAX_RANDOM_BATCHES`` in all
        (separation too large for the domain).
    """
    _check_domain(domain)
    if isinstance(count, bool) or int(count) != count or not 1 <= count <= MAX_RANDOM_SITES:
        raise ValueError(f"count must be an integer in [1, {MAX_RANDOM_SITES}], got {count!r}")
    count = int(count)
    spacing = float(np.cbrt(domain.volume / count))
    separation = 0.25 * spacing if min_separation is None else _positive(min_separation, "min_separation")
    gap = _clearance(domain, clearance, DEFAULT_CLEARANCE * spacing)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    lo, hi = domain.bounds
    fill = domain.volume / float(np.prod(hi - lo))
    accepted = np.zeros((0, 3))
    fruitless = 0
    for _ in range(MAX_RANDOM_BATCHES):
        if fruitless == MAX_FRUITLESS_BATCHES:
            break
        missing = count - len(accepted)
        candidates = rng.uniform(lo, hi, size=(int(2 * missing / fill) + 16, 3))
        candidates = candidates[_keep_inside(domain, candidates, gap)]
        if len(accepted):
            far, _ = cKDTree(accepted).query(candidates, distance_upper_bound=separation)
            candidates = candidates[far >= separation]
        added = _separated_subset(candidates, separation)
        fruitless = 0 if len(added) else fruitless + 1
        accepted = np.vstack([accepted, added])[:count]
        if len(accepted) == count:
            n = len(accepted)
            return SiteLayout(
                sites=np.ascontiguousarray(accepted),
                sublattice=np.full(n, -1, dtype=np.int64),
                cell_index=np.zeros((n, 3), dtype=np.int64),
                lattice=None,
                cell_size=None,
                origin=np.zeros(3),
                rotation=np.eye(3),
                clearance=gap,
            )
    raise ValueError(
        f"could not place {count} random sites at least {separation:g} apart and {gap:g} from the boundary "
        f"(placed {len(accepted)}): lower min_separation or count"
    )


def _separated_subset(points, separation):
    """Greedy, in order: keep each point unless an already kept one is closer than ``separation``."""
    conflicts = cKDTree(points).query_ball_point(points, separation, return_sorted=True)
    kept = np.zeros(len(points), dtype=bool)
    for k, near in enumerate(conflicts):
        kept[k] = not any(kept[j] for j in near if j < k)
    return points[kept]
