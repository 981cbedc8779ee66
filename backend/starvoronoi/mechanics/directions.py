"""Directions of stretch tests and moduli: unit vectors checked from user input, and direction sets on the sphere."""

import numpy as np

from starvoronoi._checks import real_array


def sphere_directions(n):
    """``n`` quasi-uniform unit vectors on the sphere (Fibonacci lattice), ``(n, 3)``."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def spherical_direction(theta, phi):
    """``d = (sin theta cos phi, sin theta sin phi, cos theta)`` (paper §3.5), broadcast over arrays."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, dtype=np.float64), np.asarray(phi, dtype=np.float64))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def unit_vectors(directions, name="directions", many=True):
    """Unit vectors along ``directions``: a nonzero finite 3-vector or, with ``many``, a non-empty ``(n, 3)`` array.

    Raises ValueError naming ``name`` (and the index of a bad row), showing the input as given.
    """
    one = "a nonzero finite 3-vector"
    requirement = f"{one} or a non-empty (n, 3) array of them" if many else one
    d = real_array(directions, name, requirement)
    if d.shape != (3,) and not (many and d.ndim == 2 and d.shape[0] > 0 and d.shape[1] == 3):
        raise ValueError(f"{name} must be {requirement}, got {directions!r}")
    rows = d.reshape(-1, 3)
    scale = np.max(np.abs(rows), axis=1)  # nan for a row with a nan
    bad = ~(np.isfinite(scale) & (scale > 0))
    if bad.any():
        if d.ndim == 1:
            raise ValueError(f"{name} must be {one}, got {directions!r}")
        i = int(np.argmax(bad))
        raise ValueError(f"{name}[{i}] must be {one}, got {np.asarray(directions)[i].tolist()!r}")
    # the plain norm where it is representable (the rounding every result so far was computed with)
    with np.errstate(over="ignore", under="ignore"):
        norm = np.linalg.norm(d) if d.ndim == 1 else np.linalg.norm(d, axis=-1, keepdims=True)
    if np.all(np.isfinite(norm) & (norm >= np.finfo(float).tiny)):
        return d / norm
    # dividing by the largest component first keeps the norm from overflowing (1e300) or underflowing (1e-300)
    rows = rows / scale[:, None]
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    return rows.reshape(d.shape)


def unit_vector(direction, name="direction"):
    """The unit vector along one nonzero finite 3-vector (see :func:`unit_vectors`)."""
    return unit_vectors(direction, name, many=False)

