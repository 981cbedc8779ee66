"""Second-order forward-mode differentiation ("jets") for Numba kernels.

A jet over ``n`` variables is an ``(n + 1, n + 1)`` float array in bordered form::

    [[ value,     gradient^T ],
     [ gradient,  Hessian    ]]

so that linear operations (sums, scaling) act on the whole array at once. Every
shell element energy is written once as a function of such jets; its gradient and
Hessian are read off the result (``jet[0, 1:]`` and ``jet[1:, 1:]``). ``n = 0``
gives plain values at the cost of a few tiny allocations.

Numba's on-disk cache does not track calls across modules: after editing this file,
delete the cached ``*.nbi``/``*.nbc`` files of :mod:`._shell_kernels` (``__pycache__``).
"""

import numpy as np
from numba import njit


@njit(cache=True)
def variable(value, index, n):
    """The jet of variable ``index`` (of ``n``) at ``value``."""
    jet = np.zeros((n + 1, n + 1))
    jet[0, 0] = value
    jet[0, 1 + index] = 1.0
    jet[1 + index, 0] = 1.0
    return jet


@njit(cache=True)
def constant(value, n):
    """A jet with zero derivatives."""
    jet = np.zeros((n + 1, n + 1))
    jet[0, 0] = value
    return jet


@njit(cache=True)
def _unary(a, f0, f1, f2):
    """``f(a)`` from ``f``, ``f'`` and ``f''`` at ``a``'s value (chain rule)."""
    n = a.shape[0] - 1
    out = np.empty_like(a)
    for i in range(n + 1):
        for j in range(n + 1):
            out[i, j] = f1 * a[i, j]
    out[0, 0] = f0
    for i in range(n):
        for j in range(n):
            out[1 + i, 1 + j] += f2 * a[0, 1 + i] * a[0, 1 + j]
    return out


@njit(cache=True)
def _binary(a, b, f0, fa, fb, faa, fab, fbb):
    """``f(a, b)`` from ``f`` and its first and second partial derivatives at the values."""
    n = a.shape[0] - 1
    out = np.empty_like(a)
    for i in range(n + 1):
        for j in range(n + 1):
            out[i, j] = fa * a[i, j] + fb * b[i, j]
    out[0, 0] = f0
    for i in range(n):
        ai = a[0, 1 + i]
        bi = b[0, 1 + i]
        for j in range(n):
            aj = a[0, 1 + j]
            bj = b[0, 1 + j]
            out[1 + i, 1 + j] += faa * ai * aj + fab * (ai * bj + bi * aj) + fbb * bi * bj
    return out


@njit(cache=True)
def add(a, b):
    return a + b


@njit(cache=True)
def sub(a, b):
    return a - b


@njit(cache=True)
def scale(a, s):
    """``s * a`` for a float ``s``."""
    return s * a


@njit(cache=True)
def shift(a, s):
    """``a + s`` for a float ``s``."""
    out = a.copy()
    out[0, 0] += s
    return out


@njit(cache=True)
def mul(a, b):
    return _binary(a, b, a[0, 0] * b[0, 0], b[0, 0], a[0, 0], 0.0, 1.0, 0.0)


@njit(cache=True)
def square(a):
    v = a[0, 0]
    return _unary(a, v * v, 2.0 * v, 2.0)


@njit(cache=True)
def reciprocal(a):
    v = a[0, 0]
    return _unary(a, 1.0 / v, -1.0 / (v * v), 2.0 / (v * v * v))


@njit(cache=True)
def div(a, b):
    return mul(a, reciprocal(b))


@njit(cache=True)
def sqrt(a):
    r = np.sqrt(a[0, 0])
    return _unary(a, r, 0.5 / r, -0.25 / (r * r * r))


@njit(cache=True)
def atan2(y, x):
    """The angle of ``(x, y)``, in ``(-pi, pi]``; ``nan`` at ``x = y = 0``, where it is undefined."""
    yv = y[0, 0]
    xv = x[0, 0]
    r2 = xv * xv + yv * yv
    r4 = r2 * r2
    return _binary(
        y, x, np.arctan2(yv, xv) if r2 > 0 else np.nan, xv / r2, -yv / r2, -2.0 * xv * yv / r4, (yv * yv - xv * xv) / r4, 2.0 * xv * yv / r4
    )
