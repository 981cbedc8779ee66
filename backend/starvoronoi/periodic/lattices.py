"""Site layouts of one cubic unit cell of side ``a``: the cube ``[-a/2, a/2)^3`` (math.md §5).

Lattice sites sit on the cell's corner ``(-a/2, -a/2, -a/2)`` and, for BCC and FCC, on the cell
centre or the centres of the three ``-`` faces, so that every site is in the half-open cube and the
periodic repetition gives the usual lattice.
"""

import numpy as np

from starvoronoi._checks import positive_integer, positive_number, real_number


def sc_sites(size=0.01):
    """Simple cubic: one site, at the cell's low corner.

    Returns
    -------
    (1, 3) float array
    """
    a = positive_number(size, "size")
    return np.full((1, 3), -0.5 * a)


def bcc_sites(size=0.01):
    """Body-centred cubic: the low corner and the cell centre.

    Returns
    -------
    (2, 3) float array
    """
    a = positive_number(size, "size")
    return np.array([[-0.5 * a] * 3, [0.0, 0.0, 0.0]])


def fcc_sites(size=0.01):
    """Face-centred cubic: the low corner and the centres of the three ``-`` faces.

    Returns
    -------
    (4, 3) float array
    """
    a = positive_number(size, "size")
    h = -0.5 * a
    return np.array([[h, h, h], [0.0, 0.0, h], [0.0, h, 0.0], [h, 0.0, 0.0]])


DENSEST_PACKING_FRACTION = np.pi / np.sqrt(18.0)
"""The largest volume fraction equal balls can fill (Kepler's bound, 0.74)."""

RANDOM_JAMMING_FRACTION = 0.38
"""The volume fraction at which random sequential addition of many equal spheres in 3D jams (0.384)."""

MANY_SITES = 100
"""From this many sites on, :func:`random_sites` holds a layout to :data:`RANDOM_JAMMING_FRACTION` (balls of
diameter ``min_separation`` per site), fewer to :data:`DENSEST_PACKING_FRACTION`."""


def random_sites(n, size=0.01, seed=None, min_separation=0.05):
    """``n`` uniformly random sites in the cell, at least ``min_separation * size`` apart periodically.

    Parameters
    ----------
    n : int
        Number of sites.
    size : float
        Cell side ``a``.
    seed : int or numpy.random.Generator, optional
        Seed for reproducible layouts.
    min_separation : float
        Smallest allowed periodic distance between two sites, relative to ``size``.

    Returns
    -------
    (n, 3) float array

    Raises
    ------
    ValueError
        If ``n`` is not a positive integer, ``size`` not positive, ``min_separation`` negative, or the
        separation cannot be met after many tries.
    """
    a = positive_number(size, "size")
    n = positive_integer(n, "n")
    if real_number(min_separation, "min_separation") < 0:
        raise ValueError(f"min_separation must be >= 0, got {min_separation!r}")
    # Balls of diameter min_separation around the sites fill n pi s^3 / 6 of the cell: no placement exceeds
    # the densest packing, and random throwing of many sites stops near its jamming fraction, in any number
    # of tries (which would take hours to find out at thousands of sites)
    filled = n * np.pi * min_separation ** 3 / 6.0
    many = n >= MANY_SITES
    limit = RANDOM_JAMMING_FRACTION if many else DENSEST_PACKING_FRACTION
    if filled > limit:
        raise ValueError(f"{n} sites at least {min_separation} * size apart would fill {filled:.2f} of the cell "
                         f"with balls of that diameter, more than {'random placement' if many else 'any packing'} "
                         f"reaches ({limit:.2f}): fewer sites or a smaller min_separation")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    sites = np.empty((n, 3))
    placed = 0
    for _ in range(1000 * n):
        p = rng.uniform(-0.5 * a, 0.5 * a, 3)
        delta = p - sites[:placed]
        delta -= a * np.round(delta / a)
        if np.all(np.linalg.norm(delta, axis=1) >= min_separation * a):
            sites[placed] = p
            placed += 1
            if placed == n:
                return sites
    raise ValueError(f"could not place {n} sites at least {min_separation} * size apart")


NEAR_DEGENERATE = ("the sites lie within about 1e-6 of the cell size of a degenerate configuration (a lattice "
                   "or a tie with a small jitter); cell.snapped() puts them on a grid where such ties are "
                   "exact (moving each by at most 8e-6 of the size)")
"""What to do about a cell whose diagram fails below its resolution (said by the errors that need it)."""
