"""Shell elements: derivatives against finite differences, rest state, rigid motions, orientation."""

import numpy as np
import pytest

from starvoronoi.mechanics import _shell_kernels as kernels
from starvoronoi.mechanics._shell_kernels import HINGE, MEMBRANE

import naive

PARAMS = {MEMBRANE: np.array([3.0, 0.3]), HINGE: np.array([2.0, 0.0])}


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _hinge_rest(rng, fold):
    """A hinge with edge along x, wings at angle ``fold`` from flat, randomly placed."""
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.3, 1.0, 0], [0.6, -1.0, 0]])
    X[2] += rng.normal(scale=0.1, size=3) * [1, 1, 0]
    c, s = np.cos(fold), np.sin(fold)
    X[3] = [X[3, 0], -c * 1.0, s * 1.0]
    return X @ _random_rotation(rng).T + rng.normal(size=3)


def _element(kind, rng, fold=0.7):
    if kind == MEMBRANE:
        X = rng.normal(size=(3, 3))
    else:
        X = _hinge_rest(rng, fold)
    x = X + 0.15 * rng.normal(size=X.shape)
    return x, X


def _energy(x, X, kind, order=2):
    return kernels.element_energy(x, kind, kernels.element_constants(X, kind, PARAMS[kind]), order)




@pytest.mark.parametrize("kind", [MEMBRANE, HINGE])
@pytest.mark.parametrize("seed", range(4))
def test_gradient_and_hessian_match_finite_differences(kind, seed):
    rng = np.random.default_rng(seed)
    x, X = _element(kind, rng, fold=rng.uniform(-2.5, 2.5))
    energy, gradient, hessian = _energy(x, X, kind)
    assert energy > 0
    h = 1e-6
    fd_gradient = naive.central_difference(lambda z: _energy(z, X, kind, 0)[0], x, h)
    fd_hessian = naive.central_difference(lambda z: _energy(z, X, kind, 1)[1], x, h)
    np.testing.assert_allclose(gradient, fd_gradient, rtol=0, atol=1e-7 * np.abs(gradient).max())
    np.testing.assert_allclose(hessian, fd_hessian, rtol=0, atol=1e-7 * np.abs(hessian).max())
    np.testing.assert_allclose(hessian, hessian.T, atol=1e-12 * np.abs(hessian).max())
    # Order 1 gives the same gradient as order 2, and no Hessian.
    _, g1, h1 = _energy(x, X, kind, 1)
    np.testing.assert_array_equal(g1, gradient)
    assert not h1.any()


@pytest.mark.parametrize("kind", [MEMBRANE, HINGE])
@pytest.mark.parametrize("seed", range(3))
def test_rest_derivatives_match_finite_differences(kind, seed):
    rng = np.random.default_rng(10 + seed)
    x, X = _element(kind, rng, fold=rng.uniform(-2.5, 2.5))
    rest_gradient, mixed = kernels.element_rest_derivatives(x, X, kind, PARAMS[kind])
    h = 1e-6
    fd_rest = naive.central_difference(lambda Z: _energy(x, Z, kind, 0)[0], X, h)
    fd_mixed = naive.central_difference(lambda Z: _energy(x, Z, kind, 1)[1], X, h)
    np.testing.assert_allclose(rest_gradient, fd_rest, rtol=0, atol=1e-7 * np.abs(rest_gradient).max())
    np.testing.assert_allclose(mixed, fd_mixed, rtol=0, atol=1e-7 * np.abs(mixed).max())


@pytest.mark.parametrize("kind", [MEMBRANE, HINGE])
def test_zero_at_rest_and_invariant_under_rigid_motions(kind):
    rng = np.random.default_rng(3)
    x, X = _element(kind, rng)
    energy, gradient, hessian = _energy(X, X, kind)
    assert energy == pytest.approx(0.0, abs=1e-14)
    np.testing.assert_allclose(gradient, 0.0, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(hessian) > -1e-10 * np.abs(hessian).max())
    reference, _, _ = _energy(x, X, kind)
    for _ in range(3):
        R = _random_rotation(rng)
        moved = x @ R.T + rng.normal(size=3)
        assert _energy(moved, X, kind)[0] == pytest.approx(reference, rel=1e-12)
        assert _energy(X @ R.T + rng.normal(size=3), X, kind)[0] == pytest.approx(0.0, abs=1e-13)


def test_membrane_energy_is_stvk():
    """Energy of a right triangle under a known in-plane stretch, against the formula by hand."""
    ks, nu = PARAMS[MEMBRANE]
    X = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 1.0, 0]])
    F = np.diag([1.1, 0.95, 1.0])
    E = 0.5 * (F.T @ F - np.eye(3))[:2, :2]
    expected = ks * 1.0 * ((1 - nu) * np.trace(E @ E) + nu * np.trace(E) ** 2)
    assert _energy(X @ F.T, X, MEMBRANE)[0] == pytest.approx(expected, rel=1e-13)


def test_hinge_energy_matches_formula_and_ignores_orientation():
    """``k_b 3 L^2 / A (theta - theta_rest)^2`` for a hinge folded from flat, for both wing orders."""
    kb = PARAMS[HINGE][0]
    rest = np.array([[0.0, 0, 0], [2.0, 0, 0], [1.0, 1.0, 0], [0.5, -1.5, 0]])
    fold = 0.4
    folded = rest.copy()
    folded[3] = [0.5, -1.5 * np.cos(fold), 1.5 * np.sin(fold)]
    area = 0.5 * 2.0 * 1.0 + 0.5 * 2.0 * 1.5
    expected = kb * 3 * 4.0 / area * fold**2
    assert _energy(folded, rest, HINGE)[0] == pytest.approx(expected, rel=1e-12)
    swapped = [0, 1, 3, 2]
    assert _energy(folded[swapped], rest[swapped], HINGE)[0] == pytest.approx(expected, rel=1e-12)
    reversed_edge = [1, 0, 2, 3]
    assert _energy(folded[reversed_edge], rest[reversed_edge], HINGE)[0] == pytest.approx(expected, rel=1e-12)


def test_hinge_angle_wraps_through_a_full_fold():
    """A hinge almost folded shut at rest stays smooth when it folds past pi (no 2 pi jump)."""
    rest = _hinge_rest(np.random.default_rng(5), np.pi - 0.05)
    before = _hinge_rest(np.random.default_rng(5), np.pi - 0.02)
    after = _hinge_rest(np.random.default_rng(5), np.pi + 0.02)  # angle wraps to -pi + 0.02
    e_before = _energy(before, rest, HINGE)[0]
    e_after = _energy(after, rest, HINGE)[0]
    assert e_after / e_before == pytest.approx((0.07 / 0.03) ** 2, rel=1e-9)


def test_membrane_energy_holds_far_from_rest():
    """The precomputed quadratic form is the StVK energy for large, out-of-plane deformations too."""
    rng = np.random.default_rng(7)
    ks, nu = PARAMS[MEMBRANE]
    for _ in range(5):
        X = rng.normal(size=(3, 3))
        x = X + 0.5 * rng.normal(size=(3, 3))
        w, wr = x[1:] - x[0], X[1:] - X[0]
        g, gr = w @ w.T, wr @ wr.T
        E = 0.5 * np.linalg.solve(gr, g - gr)  # Green strain in the rest edge basis
        expected = ks * 0.5 * np.sqrt(np.linalg.det(gr)) * ((1 - nu) * np.trace(E @ E) + nu * np.trace(E) ** 2)
        assert _energy(x, X, MEMBRANE, 0)[0] == pytest.approx(expected, rel=1e-12)


def test_collapsed_hinge_has_no_energy():
    """A wing collapsed onto the edge leaves the angle undefined: nan, which line searches reject."""
    rest = np.array([[0.0, 0, 0], [2.0, 0, 0], [1.0, 1.0, 0], [0.5, -1.5, 0.25]])
    collapsed = rest.copy()
    collapsed[2] = [1.0, 0.0, 0.0]
    assert np.isnan(_energy(collapsed, rest, HINGE, 0)[0])


def test_needle_membrane_energy_is_accurate():
    """A triangle 1e-6 times as high as long: its StVK energy matches exact rational arithmetic.

    The energy is evaluated in the rest-orthonormal frame; through the edge metric (whose inverse
    has condition ~1e12 here) rounding would swamp it.
    """
    from fractions import Fraction

    rng = np.random.default_rng(5)
    rotation = _random_rotation(rng)
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.37, 1e-6, 0.0]])
    X = flat @ rotation.T + rng.normal(size=3)
    F = rotation @ (np.eye(3) + 1e-2 * rng.normal(size=(3, 3))) @ rotation.T
    x = X @ F.T
    ks, nu = PARAMS[MEMBRANE]
    energy = _energy(x, X, MEMBRANE, 0)[0]

    def gram(points):
        w = [[Fraction(float(c)) for c in p] for p in points[1:] - points[0]]
        return [[sum(a * b for a, b in zip(u, v)) for v in w] for u in w]

    G, R = gram(x), gram(X)  # the float coordinates, exactly
    det = R[0][0] * R[1][1] - R[0][1] * R[1][0]
    inverse = [[R[1][1] / det, -R[0][1] / det], [-R[1][0] / det, R[0][0] / det]]
    M = [[sum(inverse[i][k] * (G[k][j] - R[k][j]) / 2 for k in range(2)) for j in range(2)] for i in range(2)]
    trace = M[0][0] + M[1][1]
    trace_sq = M[0][0] ** 2 + M[1][1] ** 2 + 2 * M[0][1] * M[1][0]
    exact = ks * np.sqrt(float(det)) / 2 * float((1 - Fraction(nu)) * trace_sq + Fraction(nu) * trace**2)
    assert energy == pytest.approx(exact, rel=1e-8)


def test_rest_constants_in_numpy_are_the_kernels_float_arithmetic():
    """``all_constants`` evaluates the energies' Python bodies on arrays: the same bits as the kernels on floats."""
    rng = np.random.default_rng(11)
    hinges = np.array([_hinge_rest(rng, rng.uniform(-2.5, 2.5)) for _ in range(20)])
    constants = kernels.all_constants(hinges, HINGE, PARAMS[HINGE])
    for X, (theta_rest, weight) in zip(hinges, constants):
        P, _ = kernels.invariants(kernels._edge_vectors(X), np.int64(HINGE))
        assert theta_rest == kernels._dihedral(P[0], P[1], P[2], P[4], P[6])
        assert weight == PARAMS[HINGE][0] * kernels._hinge_weight(P)
    triangles = rng.normal(size=(20, 3, 3))
    b = kernels.all_constants(triangles, MEMBRANE, PARAMS[MEMBRANE])[:, :3]
    for X, (b0, b1, b2) in zip(triangles, b):
        f0, f1 = b0 * (X[1] - X[0]), b1 * (X[1] - X[0]) + b2 * (X[2] - X[0])  # the rest frame: orthonormal
        assert np.allclose([f0 @ f0, f0 @ f1, f1 @ f1], [1.0, 0.0, 1.0], atol=1e-12)
