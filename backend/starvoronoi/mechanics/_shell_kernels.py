"""Numba kernels of the discrete shell (Grinspun et al. 2003; paper §3.3, math.md §6).

Each element (a triangle for StVK stretching, a hinge of two triangles for bending)
has ``k`` vertices, deformed ``x (k, 3)`` and rest ``X (k, 3)``, and ``m = k - 1``
edge vectors from its vertex 0, ``w_j = x_{j+1} - x_0``. Its energy depends on them
only through a few *invariants*: all dot products ``w_i . w_j`` (``i <= j``) and, for
hinges, the triple product ``w_0 . (w_1 x w_2)``; these are rigid-motion invariant
by construction. The energy of the invariants is written once, with the float-or-jet
arithmetic of :mod:`._jets`; the polynomial invariants are differentiated by hand
(trivially) and the chain rule brings everything back to vertex coordinates.

From that one definition: per-element rest constants (the membrane energy is exactly a
quadratic form in the deformed metric, whose matrix the jets give once; the hinge's
rest angle and weight, evaluated by the energies' Python bodies on arrays of all elements
at once: computed once per mesh, they are not worth compiling), the Newton-time energy, gradient and Hessian (hinges: jets over
the five invariants the angle depends on), and the rest-position derivatives (jets over
deformed and rest invariants together).

Element kinds: ``MEMBRANE = 0`` (``k = 3``, parameters ``(k_s, nu)``) and
``HINGE = 1`` (``k = 4``: shared edge ``x0 x1``, opposite vertices ``x2`` and ``x3``;
parameters ``(k, rule)``: ``rule = PAPER_HINGE`` weighs ``(theta - theta_rest)^2`` by ``3 L^2 / A`` with
``k = k_b``, ``rule = KIRCHHOFF_HINGE`` by :func:`_kirchhoff_hinge_weight` with ``k = D / 2``).
Positions in m, energies in J.
"""

import numpy as np
from numba import njit

from starvoronoi.mechanics import _jets as jet

MEMBRANE = 0
HINGE = 1

PAPER_HINGE = 0.0
KIRCHHOFF_HINGE = 1.0
"""Hinge weight rules (the second hinge parameter, a float so that the parameters stay one array)."""

_KERNEL = dict(cache=True, error_model="numpy")
# Integer constants passed to kernels are wrapped in ``np.int64``: Numba types a bare literal (``0``,
# ``HINGE``) as that value and would compile the callee once more for each literal. Arrays are copied
# element by element, not by slice assignment, which compiles Numba's shape-mismatch message (string
# formatting: seconds of compile time).


@njit(**_KERNEL)
def n_invariants(kind):
    """3 dot products for a membrane; 6 dot products and the triple product for a hinge."""
    return 3 if kind == MEMBRANE else 7


# ----------------------------------------------------------------------------- invariants


@njit(**_KERNEL)
def _edge_vectors(x):
    m = x.shape[0] - 1
    w = np.empty((m, 3))
    for j in range(m):
        for c in range(3):
            w[j, c] = x[j + 1, c] - x[0, c]
    return w


@njit(**_KERNEL)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**_KERNEL)
def _cross_into(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(**_KERNEL)
def invariants(w, kind):
    """Invariant values ``(ni,)`` and their gradients ``(ni, 3 m)`` with respect to the edge vectors ``w (m, 3)``."""
    m = w.shape[0]
    ni = n_invariants(kind)
    values = np.empty(ni)
    grads = np.zeros((ni, 3 * m))
    a = 0
    for i in range(m):
        for j in range(i, m):
            values[a] = _dot(w[i], w[j])
            for c in range(3):
                grads[a, 3 * i + c] += w[j, c]
                grads[a, 3 * j + c] += w[i, c]
            a += 1
    if kind == HINGE:
        t = ni - 1
        _cross_into(w[1], w[2], grads[t, 0:3])
        _cross_into(w[2], w[0], grads[t, 3:6])
        _cross_into(w[0], w[1], grads[t, 6:9])
        values[t] = _dot(w[0], grads[t, 0:3])
    return values, grads


@njit(**_KERNEL)
def _bilinear(d, f, e):
    """``d^T f e`` for ``d (ni, r)``, ``f (ni, nj)``, ``e (nj, s)``, without BLAS (tiny sizes)."""
    ni, r = d.shape
    nj, s = e.shape
    fe = np.zeros((ni, s))
    for a in range(ni):
        for b in range(nj):
            fab = f[a, b]
            if fab != 0.0:
                for j in range(s):
                    fe[a, j] += fab * e[b, j]
    out = np.zeros((r, s))
    for a in range(ni):
        for i in range(r):
            dai = d[a, i]
            if dai != 0.0:
                for j in range(s):
                    out[i, j] += dai * fe[a, j]
    return out


@njit(**_KERNEL)
def _transpose_times(d, f):
    """``d^T f`` for ``d (ni, r)`` and a vector ``f (ni,)``."""
    ni, r = d.shape
    out = np.zeros(r)
    for a in range(ni):
        for i in range(r):
            out[i] += d[a, i] * f[a]
    return out


@njit(**_KERNEL)
def _add_invariant_curvature(hess, w, weights, kind):
    """``hess += sum_a weights[a] * d^2 p_a / dw^2`` (the constant or linear second derivatives)."""
    m = w.shape[0]
    a = 0
    for i in range(m):
        for j in range(i, m):
            for c in range(3):
                hess[3 * i + c, 3 * j + c] += weights[a]
                hess[3 * j + c, 3 * i + c] += weights[a]
            a += 1
    if kind == HINGE:
        # d^2 (w0 . w1 x w2) / dw_{a,i} dw_{b,j} = eps_abc eps_ijk w_{c,k}, a != b.
        wt = weights[n_invariants(kind) - 1]
        for a in range(3):
            b = (a + 1) % 3
            c = (a + 2) % 3
            for i in range(3):
                j = (i + 1) % 3
                k = (i + 2) % 3
                # eps_ijk = +1, eps_ikj = -1
                hess[3 * a + i, 3 * b + j] += wt * w[c, k]
                hess[3 * a + i, 3 * b + k] -= wt * w[c, j]
                hess[3 * b + j, 3 * a + i] += wt * w[c, k]
                hess[3 * b + k, 3 * a + i] -= wt * w[c, j]


# ----------------------------------------------------------------------------- energies of invariants (jets)


@njit(**_KERNEL)
def _membrane_energy(p, P, nu):
    """StVK energy over ``k_s``: ``A ((1 - nu) tr(E^2) + nu tr(E)^2)`` from the metrics ``g = p``, ``g_rest = P``.

    With ``M = g_rest^-1 (g - g_rest) / 2`` (the Green strain in the rest edge basis),
    ``tr E = tr M`` and ``tr E^2 = tr M^2``; ``A = sqrt(det g_rest) / 2``. Quadratic in ``p``.
    """
    a, b, c = P[0], P[1], P[2]
    det = jet.sub(jet.mul(a, c), jet.square(b))
    half_inverse_det = jet.div(0.5, det)
    d11 = jet.sub(p[0], a)
    d12 = jet.sub(p[1], b)
    d22 = jet.sub(p[2], c)
    m11 = jet.mul(jet.sub(jet.mul(c, d11), jet.mul(b, d12)), half_inverse_det)
    m12 = jet.mul(jet.sub(jet.mul(c, d12), jet.mul(b, d22)), half_inverse_det)
    m21 = jet.mul(jet.sub(jet.mul(a, d12), jet.mul(b, d11)), half_inverse_det)
    m22 = jet.mul(jet.sub(jet.mul(a, d22), jet.mul(b, d12)), half_inverse_det)
    trace = jet.add(m11, m22)
    trace_sq = jet.add(jet.add(jet.square(m11), jet.square(m22)), jet.mul(jet.mul(m12, m21), 2.0))
    density = jet.add(jet.mul(trace_sq, 1.0 - nu), jet.mul(jet.square(trace), nu))
    return jet.mul(jet.mul(jet.sqrt(det), 0.5), density)


@njit(**_KERNEL)
def _dihedral(ee, eu, ev, uv, tau):
    """Signed dihedral angle of a hinge from the invariants of ``e = x1 - x0``, ``u = x2 - x0``, ``v = x3 - x0``.

    With normals ``n_A = e x u`` and ``n_B = v x e``: ``n_A . n_B = (e.u)(e.v) - |e|^2 (u.v)`` and
    ``(n_A x n_B) . e / |e| = -|e| e.(u x v)`` (``tau = e.(u x v)``). The angle is 0 for a flat
    hinge; swapping the two wings flips its sign, which leaves ``(theta - theta_rest)^2``
    unchanged, so triangle orientations do not matter.
    """
    sin_part = jet.mul(jet.mul(jet.sqrt(ee), tau), -1.0)
    cos_part = jet.sub(jet.mul(eu, ev), jet.mul(ee, uv))
    return jet.atan2(sin_part, cos_part)


@njit(**_KERNEL)
def _hinge_weight(P):
    """``3 L^2 / A`` from the rest invariants: ``L^2 = e.e``, ``A`` the sum of the two rest triangle areas."""
    area_a = jet.sqrt(jet.sub(jet.mul(P[0], P[3]), jet.square(P[1])))
    area_b = jet.sqrt(jet.sub(jet.mul(P[0], P[5]), jet.square(P[2])))
    return jet.div(jet.mul(P[0], 6.0), jet.add(area_a, area_b))


@njit(**_KERNEL)
def _kirchhoff_hinge_weight(P):
    """A hinge weight over ``D / 2`` that gives the Kirchhoff plate's ``D kappa^2 / 2`` per area on average over
    the directions of a cylindrical bending, on any triangulation (the paper's ``3 L^2 / A`` gives 3 to 5 times it).

    To first order in a curvature ``S`` of a flat rest mesh (the 2x2 second fundamental form in the rest
    plane, wing B unfolded into it), the dihedral angle is ``theta = g : S`` with
    ``g = sym(a0 a1^T) / (2 h_A) + sym(b0 b1^T) / (2 h_B)``, where ``a0, a1`` (``b0, b1``) go from the edge's
    ends to wing A's (B's) apex and ``h`` are the wings' heights: the jump of the normal slope of the
    piecewise linear interpolant of ``S``. Averaged over cylinder directions ``S = kappa d d^T``,
    ``<theta^2> = kappa^2 ((tr g)^2 / 8 + |g|^2 / 4)``; the weight ``(A_e / 3) / <theta^2 / kappa^2>``
    (``A_e`` the two wings' area, each triangle shared by three hinges) makes the hinge's share exactly
    ``D kappa^2 A_e / 6``. On an equilateral mesh it is a third of ``3 L^2 / A`` (so exact in every
    direction there); in the frame of the edge ``e = (L, 0)``, ``u = (p, h_A)``, ``v = (q, -h_B)``.
    """
    ee, eu, ev, uu, vv = P[0], P[1], P[2], P[3], P[5]
    length = jet.sqrt(ee)
    cross_a = jet.sqrt(jet.sub(jet.mul(ee, uu), jet.square(eu)))  # L h_A
    cross_b = jet.sqrt(jet.sub(jet.mul(ee, vv), jet.square(ev)))  # L h_B
    h_a = jet.div(cross_a, length)
    h_b = jet.div(cross_b, length)
    p = jet.div(eu, length)
    q = jet.div(ev, length)
    g_xx = jet.add(jet.div(jet.mul(p, jet.sub(p, length)), jet.mul(h_a, 2.0)),
                   jet.div(jet.mul(q, jet.sub(q, length)), jet.mul(h_b, 2.0)))
    g_yy = jet.mul(jet.add(h_a, h_b), 0.5)
    g_xy = jet.mul(jet.sub(p, q), 0.5)
    trace = jet.add(g_xx, g_yy)
    norm_sq = jet.add(jet.add(jet.square(g_xx), jet.square(g_yy)), jet.mul(jet.square(g_xy), 2.0))
    mean_sq = jet.add(jet.mul(jet.square(trace), 0.125), jet.mul(norm_sq, 0.25))
    return jet.div(jet.div(jet.add(cross_a, cross_b), 6.0), mean_sq)


@njit(**_KERNEL)
def _weight_of_rule(P, rule):
    """The hinge weight of ``rule`` (:data:`PAPER_HINGE` or :data:`KIRCHHOFF_HINGE`) from the rest invariants."""
    if rule == KIRCHHOFF_HINGE:
        return _kirchhoff_hinge_weight(P)
    return _hinge_weight(P)


@njit(**_KERNEL)
def _hinge_energy(theta, theta_rest, weight):
    """Hinge energy over ``k_b``: ``weight (theta - theta_rest)^2``."""
    delta = jet.sub(theta, theta_rest)
    # The angle difference wraps into (-pi, pi]; a constant shift leaves its derivatives alone.
    delta = jet.add(delta, -2.0 * np.pi * np.round(jet.value(delta) / (2.0 * np.pi)))
    return jet.mul(weight, jet.square(delta))


_THETA_INPUTS = (0, 1, 2, 4, 6)
"""Hinge invariants the dihedral angle depends on: ``ee, eu, ev, uv, tau``."""


# ----------------------------------------------------------------------------- per-element constants


def _rows_dot(a, b):
    """Row-wise ``a . b`` of ``(ne, 3)`` arrays, summed in the order of :func:`_dot`."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _rows_cross(a, b):
    """Row-wise ``a x b`` of ``(ne, 3)`` arrays, as :func:`_cross_into` computes it."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


@njit(**_KERNEL)
def _unit_membrane_hessian(nu):
    """Hessian ``(3, 3)`` of :func:`_membrane_energy` at the rest metric ``(1, 0, 1)`` (a triangle of area 1/2)."""
    unit = np.array([1.0, 0.0, 1.0])
    return _membrane_energy(_seeded(unit, np.int64(0), np.int64(3)), unit, nu)[1:, 1:].copy()


def membrane_constants(w, ks, nu):
    """Rest frames ``b (ne, 3)`` and the constant Hessians ``K (ne, 3, 3)`` of the membrane energy in the frame
    metric, from the rest edge vectors ``w (ne, 2, 3)``.

    ``b`` maps the edges to the rest-orthonormal frame edges ``f`` (:func:`_frame_edges`),
    whose metric ``c = (f0.f0, f0.f1, f1.f1)`` is ``(1, 0, 1)`` at rest, so the Green strain
    is ``(c - (1, 0, 1)) / 2`` componentwise and the StVK energy is exactly
    ``U = (c - (1, 0, 1))^T K (c - (1, 0, 1)) / 2``, ``K`` of order ``k_s A``. The same energy
    as :func:`_membrane_energy` of the edge metric, but evaluated without the cancellation
    that the ill-conditioned edge metric of a needle triangle brings (there its energy's
    rounding error would dwarf the strain energy of the whole cell's equilibrium search).
    The frame comes from the edges' cross product, not their metric, for the same reason.
    """
    w0, w1 = w[:, 0], w[:, 1]
    normal = _rows_cross(w0, w1)
    r11 = np.sqrt(_rows_dot(w0, w0))
    twice_area = np.sqrt(_rows_dot(normal, normal))
    r12 = _rows_dot(w0, w1) / r11
    r22 = twice_area / r11
    b = np.stack([1.0 / r11, -r12 / (r11 * r22), 1.0 / r22], axis=1)
    return b, (ks * twice_area)[:, None, None] * _unit_membrane_hessian(nu)


@njit(**_KERNEL)
def _frame_edges(w, b):
    """Frame edges ``f0 = b0 w0``, ``f1 = b1 w0 + b2 w1`` (orthonormal at rest, see :func:`membrane_constants`)."""
    f = np.empty((2, 3))
    for c in range(3):
        f[0, c] = b[0] * w[0, c]
        f[1, c] = b[1] * w[0, c] + b[2] * w[1, c]
    return f


@njit(**_KERNEL)
def _frame_to_edge_gradient(gf, b):
    """Gradient over the edges ``(6,)`` from the gradient over the frame edges (the transpose of :func:`_frame_edges`)."""
    gw = np.empty(6)
    for c in range(3):
        gw[c] = b[0] * gf[c] + b[1] * gf[3 + c]
        gw[3 + c] = b[2] * gf[3 + c]
    return gw


@njit(**_KERNEL)
def _frame_to_edge_matrix(hf, b):
    """``L^T hf L`` for the linear map ``f = L w`` of :func:`_frame_edges`: ``(6, 6) -> (6, 6)``."""
    tmp = np.empty((6, 6))
    for j in range(6):
        column = _frame_to_edge_gradient(hf[:, j].copy(), b)  # contiguous: one specialization
        for i in range(6):
            tmp[i, j] = column[i]
    out = np.empty((6, 6))
    for i in range(6):
        row = _frame_to_edge_gradient(tmp[i, :], b)
        for j in range(6):
            out[i, j] = row[j]
    return out


def hinge_constants(w, params):
    """Rest angles ``theta_rest (ne,)`` (rad) and ``k * weight (ne,)`` (J) of hinges from their rest edge
    vectors ``w (ne, 3, 3)`` and parameters ``(k, rule)``: :func:`_dihedral` and the rule's weight of the
    invariants, on arrays of floats."""
    e, u, v = w[:, 0], w[:, 1], w[:, 2]
    P = np.array([_rows_dot(e, e), _rows_dot(e, u), _rows_dot(e, v), _rows_dot(u, u), _rows_dot(u, v),
                  _rows_dot(v, v), _rows_dot(e, _rows_cross(u, v))])  # the order of invariants()
    weight = _kirchhoff_hinge_weight.py_func(P) if params[1] == KIRCHHOFF_HINGE else _hinge_weight.py_func(P)
    return _dihedral.py_func(P[0], P[1], P[2], P[4], P[6]), params[0] * weight


# ----------------------------------------------------------------------------- element derivatives


@njit(**_KERNEL)
def _seeded(values, first, n):
    """Jets ``(ni, n+1, n+1)`` of invariant values, as variables ``first, first+1, ...`` of ``n``."""
    ni = values.shape[0]
    out = np.zeros((ni, n + 1, n + 1))
    for a in range(ni):
        out[a, 0, 0] = values[a]
        out[a, 0, 1 + first + a] = 1.0
        out[a, 1 + first + a, 0] = 1.0
    return out


@njit(**_KERNEL)
def _edge_to_vertex_gradient(gw):
    """Gradient over vertices ``(3 k,)`` from the gradient over edge vectors ``(3 m,)``, ``w_j = z_{j+1} - z_0``."""
    m = gw.shape[0] // 3
    gz = np.zeros(3 * (m + 1))
    for j in range(m):
        for c in range(3):
            gz[3 * (j + 1) + c] += gw[3 * j + c]
            gz[c] -= gw[3 * j + c]
    return gz


@njit(**_KERNEL)
def _edge_to_vertex_matrix(hw):
    """``L^T hw L`` for ``w = L z`` on both sides: ``(3 m, 3 m) -> (3 k, 3 k)``."""
    r = hw.shape[0]
    hz = np.zeros((r + 3, r + 3))
    for i in range(r):
        ci = i % 3
        for j in range(r):
            h = hw[i, j]
            cj = j % 3
            hz[3 + i, 3 + j] += h
            hz[ci, 3 + j] -= h
            hz[3 + i, cj] -= h
            hz[ci, cj] += h
    return hz


@njit(**_KERNEL)
def _element_edges(x, kind, constants):
    """The vectors whose invariants the Newton-time energy takes: the frame edges of a membrane, the edges of a hinge."""
    w = _edge_vectors(x)
    return _frame_edges(w, constants[:3]) if kind == MEMBRANE else w


@njit(**_KERNEL)
def _invariant_derivatives(p, kind, constants, order):
    """Energy and its derivatives in the element's deformed invariants ``p`` (of :func:`_element_edges`).

    ``constants`` is ``(b (3), K (3x3))`` flattened for a membrane and ``(theta_rest, weight)``
    for a hinge. Returns ``(energy, fp (ni,), fpp (ni, ni))``.
    """
    ni = p.shape[0]
    fp = np.zeros(ni)
    fpp = np.zeros((ni, ni))
    if kind == MEMBRANE:
        # Twice the Green strain in the rest-orthonormal frame: c - (1, 0, 1).
        strain = np.array([p[0] - 1.0, p[1], p[2] - 1.0])
        energy = 0.0
        for a in range(3):
            for b in range(3):
                fpp[a, b] = constants[3 + 3 * a + b]
                fp[a] += fpp[a, b] * strain[b]
            energy += 0.5 * fp[a] * strain[a]
        return energy, fp, fpp
    if order == 0:
        theta = _dihedral(p[0], p[1], p[2], p[4], p[6])
        return _hinge_energy(theta, constants[0], constants[1]), fp, fpp
    inputs = np.empty(5)
    for a in range(5):
        inputs[a] = p[_THETA_INPUTS[a]]
    v = _seeded(inputs, np.int64(0), np.int64(5))
    u = _hinge_energy(_dihedral(v[0], v[1], v[2], v[3], v[4]), constants[0], constants[1])
    for a in range(5):
        fp[_THETA_INPUTS[a]] = u[0, 1 + a]
        for b in range(5):
            fpp[_THETA_INPUTS[a], _THETA_INPUTS[b]] = u[1 + a, 1 + b]
    return u[0, 0], fp, fpp


@njit(**_KERNEL)
def element_energy(x, kind, constants, order):
    """Energy of one element and, for ``order >= 1``, its gradient and Hessian in the deformed positions.

    Parameters
    ----------
    x : (k, 3) float array
        Deformed vertex positions, m.
    kind : int
        ``MEMBRANE`` or ``HINGE``.
    constants : float array
        The element's rest constants: ``membrane_constants`` as ``(b, K.ravel())`` (12,) or
        ``hinge_constants`` as ``(theta_rest, weight)`` (2,).
    order : int
        0: energy only; 1: and gradient; 2: and Hessian.

    Returns
    -------
    energy : float
        J; ``inf`` or ``nan`` where undefined (a degenerate deformed hinge).
    gradient : (3 k,) float array
        ``dU/dx`` in N, vertex-major (``x0, y0, z0, x1, ...``); zeros for ``order = 0``.
    hessian : (3 k, 3 k) float array
        ``d^2U/dx^2`` in N/m; zeros for ``order < 2``.
    """
    k = x.shape[0]
    w = _element_edges(x, kind, constants)
    p, dp = invariants(w, kind)
    energy, fp, fpp = _invariant_derivatives(p, kind, constants, order)
    if order == 0:
        return energy, np.zeros(3 * k), np.zeros((3 * k, 3 * k))
    gw = _transpose_times(dp, fp)
    if kind == MEMBRANE:
        gw = _frame_to_edge_gradient(gw, constants[:3])
    if order == 1:
        return energy, _edge_to_vertex_gradient(gw), np.zeros((3 * k, 3 * k))
    hw = _bilinear(dp, fpp, dp)
    _add_invariant_curvature(hw, w, fp, kind)
    if kind == MEMBRANE:
        hw = _frame_to_edge_matrix(hw, constants[:3])
    return energy, _edge_to_vertex_gradient(gw), _edge_to_vertex_matrix(hw)


@njit(**_KERNEL)
def _full_energy(p, P, kind, params):
    """The element energy as a jet of deformed invariants ``p`` and rest invariants ``P`` together."""
    if kind == MEMBRANE:
        return jet.mul(_membrane_energy(p, P, params[1]), params[0])
    theta = _dihedral(p[0], p[1], p[2], p[4], p[6])
    theta_rest = _dihedral(P[0], P[1], P[2], P[4], P[6])
    return jet.mul(_hinge_energy(theta, theta_rest, _weight_of_rule(P, params[1])), params[0])


@njit(**_KERNEL)
def element_rest_derivatives(x, X, kind, params):
    """Derivatives of one element's energy with respect to its rest positions.

    Parameters
    ----------
    x, X : (k, 3) float arrays
        Deformed and rest vertex positions, m.
    kind : int
        ``MEMBRANE`` or ``HINGE``.
    params : (2,) float array
        ``(k_s, nu)`` for a membrane, ``(k, rule)`` for a hinge.

    Returns
    -------
    rest_gradient : (3 k,) float array
        ``dU/dX`` in N.
    mixed : (3 k, 3 k) float array
        ``d^2U/dx dX`` in N/m, ``mixed[i, j] = d^2U / dx_i dX_j``.
    """
    w = _edge_vectors(x)
    wr = _edge_vectors(X)
    p, dp = invariants(w, kind)
    P, dP = invariants(wr, kind)
    ni = p.shape[0]
    n = 2 * ni
    u = _full_energy(_seeded(p, np.int64(0), n), _seeded(P, ni, n), kind, params)
    gw_rest = _transpose_times(dP, u[0, 1 + ni :])
    mixed_w = _bilinear(dp, np.ascontiguousarray(u[1 : 1 + ni, 1 + ni :]), dP)  # one specialization
    return _edge_to_vertex_gradient(gw_rest), _edge_to_vertex_matrix(mixed_w)


def element_constants(X, kind, params):
    """The rest constants :func:`element_energy` takes, as one flat array (:func:`all_constants` of one element)."""
    return all_constants(np.asarray(X, dtype=np.float64)[None], kind, params)[0]


# ----------------------------------------------------------------------------- assembly over a periodic cell


@njit(**_KERNEL)
def _slot_positions(y, F, a, source, shift):
    """Deformed positions ``(k, 3)`` of an element's slots: ``y[source] + a F shift``."""
    k = source.shape[0]
    x = np.empty((k, 3))
    for j in range(k):
        for i in range(3):
            x[j, i] = y[source[j], i] + a * (F[i, 0] * shift[j, 0] + F[i, 1] * shift[j, 1] + F[i, 2] * shift[j, 2])
    return x


@njit(**_KERNEL)
def _lattice_jacobian(shift, a, pmat):
    """``B (3 k, 6)``: derivative of the slot positions with respect to the 6 strain parameters ``t``.

    ``vec(F) = pmat @ t`` (row-major ``vec``), so ``d x_{j,i} / d t_m = a sum_c pmat[3 i + c, m] shift[j, c]``.
    """
    k = shift.shape[0]
    B = np.zeros((3 * k, 6))
    for j in range(k):
        for i in range(3):
            for m in range(6):
                s = 0.0
                for c in range(3):
                    s += pmat[3 * i + c, m] * shift[j, c]
                B[3 * j + i, m] = a * s
    return B


@njit(**_KERNEL)
def _is_shifted(shift):
    for j in range(shift.shape[0]):
        for c in range(3):
            if shift[j, c] != 0.0:
                return True
    return False


@njit(**_KERNEL)
def assemble(kind, source, shift, constants, y, F, a, pmat, order, block_map, data, gradient):
    """Add the energy, gradient and Hessian of all elements of one kind over the cell's degrees of freedom.

    Degrees of freedom: the free vertex positions ``y (nf, 3)`` (dofs ``3 v + c``) and the
    strain parameters ``t (6,)`` (dofs ``3 nf + m``) with ``vec(F) = pmat @ t``.

    Parameters
    ----------
    kind : int
    source : (ne, k) int array
        Free vertex of each slot.
    shift : (ne, k, 3) float array
        Lattice shift of each slot.
    constants : (ne, c) float array
        :func:`element_constants` of each element.
    y : (nf, 3) float array
        Free vertex positions, m.
    F : (3, 3) float array
        Deformation gradient, ``F = reshape(pmat @ t)``.
    a : float
        Cell size, m.
    pmat : (9, 6) float array
    order : int
        0 energy, 1 and gradient, 2 and Hessian.
    block_map : (ne, k + 2, k + 2) int array
        Index in ``data`` of the 3x3 block coupling element nodes ``A`` and ``B`` (nodes
        ``0..k-1`` the slots, ``k, k+1`` the two blocks of ``t``); -1 for absent blocks.
    data : (nblocks, 3, 3) float array
        Hessian blocks, added to in place (order 2).
    gradient : (3 nf + 6,) float array
        Added to in place (order >= 1).

    Returns
    -------
    float
        The elements' total energy, J (``nan`` or ``inf`` if any element is undefined).
    """
    ne, k = source.shape
    nf = (gradient.shape[0] - 6) // 3
    total = 0.0
    for e in range(ne):
        x = _slot_positions(y, F, a, source[e], shift[e])
        energy, g, H = element_energy(x, kind, constants[e], order)
        total += energy
        if order == 0:
            continue
        shifted = _is_shifted(shift[e])
        B = _lattice_jacobian(shift[e], a, pmat) if shifted else np.empty((0, 6))
        for j in range(k):
            for i in range(3):
                gradient[3 * source[e, j] + i] += g[3 * j + i]
        if shifted:
            for m in range(6):
                s = 0.0
                for r in range(3 * k):
                    s += B[r, m] * g[r]
                gradient[3 * nf + m] += s
        if order < 2:
            continue
        for j in range(k):
            for l in range(k):
                blk = block_map[e, j, l]
                for i in range(3):
                    for c in range(3):
                        data[blk, i, c] += H[3 * j + i, 3 * l + c]
        if not shifted:
            continue
        HB = np.zeros((3 * k, 6))
        for r in range(3 * k):
            for s_ in range(3 * k):
                h = H[r, s_]
                if h != 0.0:
                    for m in range(6):
                        HB[r, m] += h * B[s_, m]
        BHB = np.zeros((6, 6))
        for r in range(3 * k):
            for m in range(6):
                b = B[r, m]
                if b != 0.0:
                    for mm in range(6):
                        BHB[m, mm] += b * HB[r, mm]
        for j in range(k):
            for tb in range(2):
                blk = block_map[e, j, k + tb]
                blk_t = block_map[e, k + tb, j]
                for i in range(3):
                    for c in range(3):
                        data[blk, i, c] += HB[3 * j + i, 3 * tb + c]
                        data[blk_t, c, i] += HB[3 * j + i, 3 * tb + c]
        for tb in range(2):
            for tc in range(2):
                blk = block_map[e, k + tb, k + tc]
                for i in range(3):
                    for c in range(3):
                        data[blk, i, c] += BHB[3 * tb + i, 3 * tc + c]
    return total


@njit(**_KERNEL)
def assemble_rest(kind, source, shift, rest, rest_vertex, constants, params, y, F, a, pmat, gauge_vertex, rows, cols, vals, rest_gradient):
    """Rest-position derivatives of all elements of one kind: ``dU/dX`` and ``d^2U/dq dX`` (COO).

    ``q`` are the degrees of freedom of :func:`assemble`; ``X`` the mesh rest positions
    (``3 v + c``). A gauge vertex is held at its rest position, so the slots it feeds
    also move with ``X`` (``gauge_vertex[f]`` is the mesh vertex of free vertex ``f`` if
    it is a gauge vertex, else -1).

    Returns
    -------
    int
        Number of COO entries written to ``rows, cols, vals`` (preallocated large enough).
    """
    ne, k = source.shape
    nf = y.shape[0]
    count = 0
    for e in range(ne):
        x = _slot_positions(y, F, a, source[e], shift[e])
        gX, M = element_rest_derivatives(x, rest[e], kind, params)
        # Columns: the slots' rest vertices, then the gauge vertices some slots sit on.
        ncol = k
        for j in range(k):
            if gauge_vertex[source[e, j]] >= 0:
                ncol += 1
        col_vertex = np.empty(ncol, dtype=np.int64)
        Mx = np.zeros((3 * k, 3 * ncol))
        for r in range(3 * k):
            for c in range(3 * k):
                Mx[r, c] = M[r, c]
        for j in range(k):
            col_vertex[j] = rest_vertex[e, j]
            for c in range(3):
                rest_gradient[3 * rest_vertex[e, j] + c] += gX[3 * j + c]
        if ncol > k:
            _, g, H = element_energy(x, kind, constants[e], np.int64(2))
            col = k
            for j in range(k):
                gv = gauge_vertex[source[e, j]]
                if gv >= 0:
                    col_vertex[col] = gv
                    for r in range(3 * k):
                        for c in range(3):
                            Mx[r, 3 * col + c] = H[r, 3 * j + c]
                    for c in range(3):
                        rest_gradient[3 * gv + c] += g[3 * j + c]
                    col += 1
        for j in range(k):
            for i in range(3):
                for cc in range(ncol):
                    for c in range(3):
                        rows[count] = 3 * source[e, j] + i
                        cols[count] = 3 * col_vertex[cc] + c
                        vals[count] = Mx[3 * j + i, 3 * cc + c]
                        count += 1
        if _is_shifted(shift[e]):
            B = _lattice_jacobian(shift[e], a, pmat)
            for m in range(6):
                for cc in range(ncol):
                    for c in range(3):
                        s = 0.0
                        for r in range(3 * k):
                            s += B[r, m] * Mx[r, 3 * cc + c]
                        rows[count] = 3 * nf + m
                        cols[count] = 3 * col_vertex[cc] + c
                        vals[count] = s
                        count += 1
    return count


def all_constants(rest, kind, params):
    """The rest constants :func:`element_energy` takes, of every element with rest positions ``rest (ne, k, 3)``:
    ``(b, K.ravel())`` of :func:`membrane_constants` ``(ne, 12)`` or ``(theta_rest, weight)`` of
    :func:`hinge_constants` ``(ne, 2)``.

    Computed once per mesh, so in NumPy, with the kernels' floating-point operations in their order (the same
    bits): compiling them would cost seconds of a first use for milliseconds of work.
    """
    w = rest[:, 1:] - rest[:, :1]  # edge vectors, as _edge_vectors
    with np.errstate(all="ignore"):  # degenerate elements give inf / nan, as in the kernels
        if kind == MEMBRANE:
            b, K = membrane_constants(w, params[0], params[1])
            return np.concatenate([b, K.reshape(len(w), 9)], axis=1)
        theta_rest, weight = hinge_constants(w, params)
        return np.stack([theta_rest, weight], axis=1)
