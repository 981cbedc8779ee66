"""Second-order forward-mode differentiation ("jets") for Numba kernels.

A jet over ``n`` variables is an ``(n + 1, n + 1)`` float array in bordered form::

    [[ value,     gradient^T ],
     [ gradient,  Hessian    ]]

so that linear operations (sums, scaling) act on the whole array at once. The
arithmetic below (``add``, ``sub``, ``mul``, ``div``, ``square``, ``sqrt``,
``atan2``) accepts jets and plain floats alike, in any mix: a float is a constant.
Every shell element energy is written once with these functions; called with floats
it compiles to plain scalar code, called with jets it also yields the gradient
(``jet[0, 1:]``) and Hessian (``jet[1:, 1:]``).

Numba's on-disk cache does not track calls across modules; ``starvoronoi._jit_cache``
clears the package's cached kernels when this file's content changes.
"""

import numpy as np
from numba import njit, types
from numba.extending import overload

_KERNEL = dict(cache=True, error_model="numpy")


@njit(**_KERNEL)
def _unary(a, f0, f1, f2):
    """``f(a)`` from ``f``, ``f'`` and ``f''`` at ``a``'s value (chain rule)."""
    n = a.shape[0] - 1
    out = np.empty_like(a)
    out[0, 0] = f0
    for i in range(1, n + 1):
        out[0, i] = out[i, 0] = f1 * a[0, i]
        ai = f2 * a[0, i]
        for j in range(i, n + 1):
            out[i, j] = out[j, i] = f1 * a[i, j] + ai * a[0, j]
    return out


@njit(**_KERNEL)
def _binary(a, b, f0, fa, fb, faa, fab, fbb):
    """``f(a, b)`` from ``f`` and its first and second partial derivatives at the values."""
    n = a.shape[0] - 1
    out = np.empty_like(a)
    out[0, 0] = f0
    for i in range(1, n + 1):
        ai = a[0, i]
        bi = b[0, i]
        out[0, i] = out[i, 0] = fa * ai + fb * bi
        # Second-order coefficients of a_j and b_j in row i (the Hessian is symmetric).
        ca = faa * ai + fab * bi
        cb = fab * ai + fbb * bi
        for j in range(i, n + 1):
            out[i, j] = out[j, i] = fa * a[i, j] + fb * b[i, j] + ca * a[0, j] + cb * b[0, j]
    return out


@njit(**_KERNEL)
def _shifted(a, s):
    out = a.copy()
    out[0, 0] += s
    return out


@njit(**_KERNEL)
def _mul_jets(a, b):
    return _binary(a, b, a[0, 0] * b[0, 0], b[0, 0], a[0, 0], 0.0, 1.0, 0.0)


@njit(**_KERNEL)
def _atan2_jets(y, x):
    yv = y[0, 0]
    xv = x[0, 0]
    r2 = xv * xv + yv * yv
    r4 = r2 * r2
    return _binary(
        y, x, np.arctan2(yv, xv) if r2 > 0 else np.nan, xv / r2, -yv / r2,
        -2.0 * xv * yv / r4, (yv * yv - xv * xv) / r4, 2.0 * xv * yv / r4,
    )


def _is_float(t):
    return isinstance(t, (types.Float, types.Integer))


# Each operation has a Python function and a Numba overload choosing the float, mixed or jet
# implementation by argument types at compile time. The Python functions compute the float case, with the
# same operations, on floats or NumPy arrays of them: an energy's ``py_func`` then evaluates it on many
# elements at once (the shell's rest constants), bit for bit as the kernels do on floats.


def add(a, b):
    """``a + b``."""
    return a + b


def sub(a, b):
    """``a - b``."""
    return a - b


def mul(a, b):
    """``a * b``."""
    return a * b


def div(a, b):
    """``a / b``."""
    return a * (1.0 / b)


def square(a):
    """``a^2``."""
    return a * a


def sqrt(a):
    """``sqrt(a)``."""
    return np.sqrt(a)


def atan2(y, x):
    """The angle of ``(x, y)`` in ``(-pi, pi]``; ``nan`` at ``x = y = 0``, where it is undefined."""
    return np.where(x * x + y * y > 0, np.arctan2(y, x), np.nan)


def value(a):
    """The value of a jet (a float is its own value)."""
    return a


@overload(value, jit_options=_KERNEL)
def _value(a):
    if _is_float(a):
        return lambda a: a
    return lambda a: a[0, 0]


@overload(add, jit_options=_KERNEL)
def _add(a, b):
    if _is_float(a) and _is_float(b):
        return lambda a, b: a + b
    if _is_float(b):
        return lambda a, b: _shifted(a, b)
    if _is_float(a):
        return lambda a, b: _shifted(b, a)
    return lambda a, b: a + b


@overload(sub, jit_options=_KERNEL)
def _sub(a, b):
    if _is_float(a) and _is_float(b):
        return lambda a, b: a - b
    if _is_float(b):
        return lambda a, b: _shifted(a, -b)
    if _is_float(a):
        return lambda a, b: _shifted(-b, a)
    return lambda a, b: a - b


@overload(mul, jit_options=_KERNEL)
def _mul(a, b):
    if _is_float(a) or _is_float(b):
        return lambda a, b: a * b  # a constant scales value and derivatives alike
    return lambda a, b: _mul_jets(a, b)


@overload(div, jit_options=_KERNEL)
def _div(a, b):
    if _is_float(b):
        return lambda a, b: a * (1.0 / b)
    return lambda a, b: mul(a, _unary(b, 1.0 / b[0, 0], -1.0 / b[0, 0] ** 2, 2.0 / b[0, 0] ** 3))


@overload(square, jit_options=_KERNEL)
def _square(a):
    if _is_float(a):
        return lambda a: a * a
    return lambda a: _unary(a, a[0, 0] * a[0, 0], 2.0 * a[0, 0], 2.0)


@overload(sqrt, jit_options=_KERNEL)
def _sqrt(a):
    if _is_float(a):
        return lambda a: np.sqrt(a)

    def jet_sqrt(a):
        r = np.sqrt(a[0, 0])
        return _unary(a, r, 0.5 / r, -0.25 / (r * r * r))

    return jet_sqrt


@overload(atan2, jit_options=_KERNEL)
def _atan2(y, x):
    if _is_float(y) and _is_float(x):
        return lambda y, x: np.arctan2(y, x) if x * x + y * y > 0 else np.nan
    if _is_float(y):
        return lambda y, x: _atan2_jets(_shifted(0.0 * x, y), x)
    if _is_float(x):
        return lambda y, x: _atan2_jets(y, _shifted(0.0 * y, x))
    return lambda y, x: _atan2_jets(y, x)
