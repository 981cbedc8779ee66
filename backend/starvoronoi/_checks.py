"""Argument checks shared by the layers: a ``ValueError`` that names the argument and what it must be, never
NumPy's TypeError (which names none) or a silently wrong result."""

import numpy as np


def real_array(value, name, requirement):
    """``value`` as a float64 array if it holds real numbers, else ``ValueError("<name> must be <requirement>,
    got <value>")``: strings, None, complex numbers, booleans and ragged sequences are refused here."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged sequences
        array = None
    if array is None or array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be {requirement}, got {value!r}")
    return array.astype(np.float64)


def real_number(value, name, requirement="a finite number", accept=np.isfinite):
    """``value`` as a float if it is one real number for which ``accept`` holds (else as :func:`real_array`)."""
    array = real_array(value, name, requirement)
    if array.ndim != 0 or not accept(float(array)):
        raise ValueError(f"{name} must be {requirement}, got {value!r}")
    return float(array)


def positive_number(value, name):
    """``value`` as a positive finite float."""
    return real_number(value, name, "a positive finite number", lambda v: np.isfinite(v) and v > 0)


def positive_integer(value, name):
    """``value`` as a positive int (integral floats such as ``2.0`` accepted)."""
    number = real_number(value, name, "a positive integer", lambda v: np.isfinite(v) and v >= 1 and v == int(v))
    return int(number)


def integer_array(value, name, ndim):
    """``value`` as a C-contiguous int64 array with ``ndim`` dimensions; integral floats are accepted."""
    array = np.asarray(value)
    if array.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        if not (np.issubdtype(array.dtype, np.floating) and np.all(np.isfinite(array)) and np.all(array == np.round(array))):
            raise ValueError(f"{name} must hold integers")
    return np.ascontiguousarray(array, dtype=np.int64)
