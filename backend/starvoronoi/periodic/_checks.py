"""Argument checks of the periodic layer: a ``ValueError`` naming the argument, never a TypeError or a
silently wrong result."""

import numbers

import numpy as np


def real_number(value, name):
    """``value`` as a finite float (bools and non-numbers rejected)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def positive_number(value, name):
    """``value`` as a positive finite float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def positive_integer(value, name):
    """``value`` as a positive int (integral floats such as ``2.0`` accepted)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value)
            or int(value) != value or value < 1):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
