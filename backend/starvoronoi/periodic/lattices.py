"""Site layouts of one cubic unit cell of side ``a``: the cube ``[-a/2, a/2)^3`` (math.md §5).

Lattice sites sit on the cell's corner ``(-a/2, -a/2, -a/2)`` and, for BCC and FCC, on the cell
centre or the centres of the three ``-`` faces, so that every site is in the half-open cube and the
periodic repetition gives the usual lattice.
"""

import numpy as np

from ._checks import positive_integer, positive_number, real_number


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
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    sites = []
    for _ in range(1000 * int(n)):
        p = rng.uniform(-0.5 * a, 0.5 * a, 3)
        ok = True
        for q in sites:
            delta = p - q
            delta -= a * np.round(delta / a)
            if np.linalg.norm(delta) < min_separation * a:
                ok = False
                break
        if ok:
            sites.append(p)
            if len(sites) == n:
                return np.array(sites)
    raise ValueError(f"could not place {n} sites at least {min_separation} * size apart")
