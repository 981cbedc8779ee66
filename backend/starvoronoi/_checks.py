"""Argument checks shared by the layers: a ``ValueError`` that names the argument and what it must be, never
NumPy's TypeError (which names none) or a silently wrong result."""

from pathlib import Path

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


# ---------------------------------------------------------------- values of a spec, named by their key path
# (the spec layer, starvoronoi.specs, reads every config table and job payload with these: one message form,
# "<key path>: <problem>", e.g. "cell.size: must be positive, got -1")


def fail(path, problem):
    """Raise ``ValueError("<path>: <problem>")``."""
    raise ValueError(f"{path}: {problem}")


def key_path(path, key):
    """``path.key`` (``key`` alone at the top level)."""
    return f"{path}.{key}" if path else key


def table(value, path, allowed, renamed=None):
    """``value`` as a dict whose keys are all in ``allowed`` (None: an empty one).

    ``renamed`` maps old key names to their new ones: an old key is refused with a message saying what to
    rename it to (unknown keys are never ignored: a typo must not fall back to a default).
    """
    if value is None:
        return {}
    if not isinstance(value, dict):
        fail(path, f"must be a table (dict), got {type(value).__name__}")
    for key in value:
        if key not in allowed:
            hint = f"; rename {key} to {renamed[key]}" if renamed and key in renamed else ""
            fail(key_path(path, key),
                 f"unknown key (unknown keys are refused; allowed: {', '.join(allowed)}){hint}")
    return value


def finite(value, path, positive=False, minimum=None, integer=False):
    """``value`` as a finite float (an int with ``integer``; integral floats such as ``2.0`` accepted)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        fail(path, f"must be a finite number, got {value!r}")
    if integer and int(value) != value:
        fail(path, f"must be an integer, got {value!r}")
    if positive and value <= 0:
        fail(path, f"must be positive, got {value!r}")
    if minimum is not None and value < minimum:
        fail(path, f"must be at least {minimum}, got {value!r}")
    return int(value) if integer else float(value)


def boolean(value, path):
    """``value`` if it is true or false."""
    if not isinstance(value, bool):
        fail(path, f"must be true or false, got {value!r}")
    return value


def choice(value, path, choices):
    """``value`` if it is one of ``choices``."""
    if isinstance(value, (dict, list)) or value not in choices:
        fail(path, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def vector(value, path, length=3):
    """``value`` as a list of ``length`` finite floats."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        fail(path, f"must be a list of {length} numbers, got {value!r}")
    return [finite(v, f"{path}[{k}]") for k, v in enumerate(value)]


def existing_file(value, path, base):
    """The absolute path of an existing file named relative to the folder ``base``."""
    if not isinstance(value, str):
        fail(path, f"must be a file path, got {value!r}")
    file = (Path(base) / value).resolve()
    if file.is_dir():
        fail(path, f"{str(file)!r} is a folder, not a mesh file")
    if not file.is_file():
        fail(path, f"file {str(file)!r} does not exist")
    return str(file)


def dataclass_copy(cls, value, what):
    """``value`` if it is a ``cls``, else a ``cls`` built (and validated) from its attributes of the dataclass
    fields' names; ``ValueError`` naming ``what`` and the fields when one is missing."""
    if isinstance(value, cls):
        return value
    try:
        fields = {name: getattr(value, name) for name in cls.__dataclass_fields__}
    except AttributeError as error:
        raise ValueError(f"{what} needs the attributes {list(cls.__dataclass_fields__)}: {error}") from None
    return cls(**fields)
