"""Strut frames (``sv.FrameHomogenization``): closed forms of the simple cubic frame, the Kelvin foam's
bending-dominated modulus, cubic symmetry, exact derivatives of the corotational beam energy, objectivity
under finite rotations, nonlinear stretch tests, per-strut radii and named errors."""

import itertools

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.mechanics.frame import FrameHomogenization, PeriodicFrame, cayley, cayley_vector
from starvoronoi.mechanics.gauge import gauge_basis, strain_parametrization

M = sv.Metric
A = 0.01
E = 1e9
MATERIAL = sv.Material(youngs_modulus=E, poisson_ratio=0.3)


@pytest.fixture(scope="module")
def sc_network():
    return sv.UnitCell.sc(M.octahedron(), A).strut_network(exclude_self=False)


@pytest.fixture(scope="module")
def kelvin_network():
    """BCC sites with the octahedron (L1) metric: the Kelvin foam (truncated octahedra, edge a / 2 sqrt 2)."""
    return sv.UnitCell.bcc(M.octahedron(), A).strut_network()


@pytest.fixture(scope="module")
def random_network():
    return sv.UnitCell.random(3, M.icosahedron(), A, seed=4).strut_network()


def _section(r):
    return np.pi * r**2, np.pi * r**4 / 4


def test_simple_cubic_frame_closed_forms(sc_network):
    r = 0.03 * A
    h = FrameHomogenization(sc_network, MATERIAL, radius=r)
    area, inertia = _section(r)
    C = h.elasticity_tensor()
    expected = np.zeros((6, 6))
    expected[:3, :3] = np.eye(3) * E * area / A**2  # C11 = E pi r^2 / a^2, C12 = 0
    # shear: each strut's chord turns by gamma / 2 against its (common, unturned) end rotations: 6 EI / a^4
    expected[3:, 3:] = np.eye(3) * 6 * E * inertia / A**4
    assert np.abs(C - expected).max() < 1e-12 * expected.max()
    assert h.poisson_ratio([1, 0, 0], [0, 1, 0]) == pytest.approx(0.0, abs=1e-12)
    for eps in (0.01, 0.15):
        res = h.stretch([1, 0, 0], eps)
        assert res.converged
        # the x struts stretch by eps a, nothing else is loaded: 1/2 E A eps^2 a, to the solver's tolerance
        assert res.energy == pytest.approx(0.5 * E * area * eps**2 * A, rel=1e-9)
        assert np.allclose(res.transverse_strains, 0.0, atol=1e-9)


def test_kelvin_foam_is_bending_dominated(kelvin_network):
    length = A / (2 * np.sqrt(2))
    assert np.allclose(kelvin_network.lengths, length)
    moduli = []
    for r in (0.002 * A, 0.004 * A, 0.05 * A):
        h = FrameHomogenization(kelvin_network, MATERIAL, radius=r)
        area, inertia = _section(r)
        # Warren & Kraynik (1997), Kelvin foam under [100]: bending gives E = 6 sqrt(2) E I / l^4; the axial
        # compliance of the struts adds in series, 12 I / (A l^2) = 3 (r / l)^2 of it
        x = 12 * inertia / (area * length**2)
        e100 = h.youngs_modulus([1, 0, 0])
        assert e100 == pytest.approx(6 * np.sqrt(2) * E * inertia / length**4 / (1 + x), rel=1e-9)
        assert h.poisson_ratio([1, 0, 0], [0, 1, 0]) == pytest.approx((1 - x) / (2 * (1 + x)), rel=1e-9)
        moduli.append(e100)
    assert np.log2(moduli[1] / moduli[0]) == pytest.approx(4.0, abs=1e-3)  # E ~ r^4 at small r / a


def _cube_group():
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            yield np.eye(3)[list(perm)] * np.array(signs)[:, None]


def _rotate_voigt(C, R):
    """The 6x6 Voigt tensor (engineering shear) rotated by ``R``."""
    idx = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    full = np.zeros((3, 3, 3, 3))
    for m, (i, j) in enumerate(idx):
        for n, (k, l) in enumerate(idx):
            for p, q in {(i, j), (j, i)}:
                for s, t in {(k, l), (l, k)}:
                    full[p, q, s, t] = C[m, n]
    rotated = np.einsum("ai,bj,ck,dl,ijkl->abcd", R, R, R, R, full)
    return np.array([[rotated[i, j, k, l] for k, l in idx] for i, j in idx])


@pytest.mark.parametrize("lattice", ["bcc", "fcc"])
def test_cubic_symmetry_on_regular_metrics(lattice):
    net = getattr(sv.UnitCell, lattice)(M.octahedron(), A).strut_network()
    C = FrameHomogenization(net, MATERIAL, radius=0.02 * A).elasticity_tensor()
    for R in _cube_group():
        assert np.abs(_rotate_voigt(C, R) - C).max() < 1e-10 * C[0, 0]
    assert C[3, 3] > 0 and C[0, 1] > 0


def test_energy_derivatives_match_finite_differences(random_network):
    h = FrameHomogenization(random_network, MATERIAL, radius=0.005 * A)
    energy = h.shell_energy
    nf = len(energy.topology.free)
    rng = np.random.default_rng(0)
    pmat = strain_parametrization(gauge_basis(rng.normal(size=3)))
    t = np.array([1.1, 0.95, 1.02, 0.05, -0.03, 0.08])
    y = np.vstack([random_network.nodes[energy.topology.free] + 0.03 * A * rng.normal(size=(nf, 3)),
                   0.3 * rng.normal(size=(nf, 3))])
    q = np.concatenate([y.ravel(), t])

    def at(q, order):
        return energy.evaluate(q[:-6].reshape(-1, 3), (pmat @ q[-6:]).reshape(3, 3), pmat, order)

    ev = at(q, 2)
    scale = np.concatenate([np.full(3 * nf, A), np.ones(3 * nf + 6)])
    n = len(q)
    for k in np.concatenate([rng.choice(3 * nf, 4, replace=False), 3 * nf + rng.choice(3 * nf, 4, replace=False),
                             np.arange(n - 6, n)]):  # positions, rotations, strains
        step = 1e-6 * scale[k]
        plus, minus = q.copy(), q.copy()
        plus[k] += step
        minus[k] -= step
        fd = (at(plus, 0).energy - at(minus, 0).energy) / (2 * step)
        assert fd == pytest.approx(ev.gradient[k], rel=1e-6, abs=1e-8 * np.abs(ev.gradient).max())
        fd_h = (at(plus, 1).gradient - at(minus, 1).gradient) / (2 * step)
        column = ev.hessian[:, k].toarray().ravel()
        assert np.abs(fd_h - column).max() < 1e-6 * np.abs(column).max() + 1e-9 * abs(ev.hessian).max()


def test_finite_rigid_rotations_cost_nothing(random_network):
    h = FrameHomogenization(random_network, MATERIAL, radius=0.005 * A)
    P = cayley(np.array([0.9, -0.5, 1.3]))  # about 90 degrees
    X = random_network.nodes
    nf = len(h.shell_energy.topology.free)
    stretched = sum(h.elastic_energy(X, np.diag([1.01, 1, 1])))
    rotated = sum(h.elastic_energy(X @ P.T + 0.3 * A, P, np.tile(cayley_vector(P), (nf, 1))))
    assert stretched > 0 and rotated < 1e-20 * stretched
    assert np.allclose(cayley(cayley_vector(P)), P, atol=1e-14)


def test_nonlinear_stretch_tests(random_network):
    h = FrameHomogenization(random_network, MATERIAL, radius=0.005 * A)
    d = np.array([1.0, 0.4, -0.3])
    small = h.stretch(d, 1e-4)
    linear = 0.5 * h.volume * h.youngs_modulus(d) * 1e-8
    assert small.converged and small.energy == pytest.approx(linear, rel=1e-3)
    u = np.cross(d, [0, 0, 1.0])
    assert small.poisson_ratio(u) == pytest.approx(h.poisson_ratio(d, u), rel=1e-2, abs=1e-3)
    curve = h.stress_strain(d, np.linspace(0.0, 0.2, 5))
    assert curve.converged.all() and np.all(np.diff(curve.energy) > 0)
    # the reported stress is dU/deps / V at equilibrium
    e0 = 0.1
    plus, minus = h.stretch(d, e0 + 1e-5), h.stretch(d, e0 - 1e-5)
    assert curve.stress[2] == pytest.approx((plus.energy - minus.energy) / 2e-5 / h.volume, rel=1e-5)
    assert abs(np.linalg.norm(curve.F[-1] @ (d / np.linalg.norm(d))) - 1.2) < 1e-12


def test_per_strut_radii(kelvin_network):
    m = len(kelvin_network.edges)
    r = 0.01 * A
    one = FrameHomogenization(kelvin_network, MATERIAL, radius=r).elasticity_tensor()
    each = FrameHomogenization(kelvin_network, MATERIAL, radius=np.full(m, r)).elasticity_tensor()
    assert np.abs(one - each).max() <= 1e-12 * one.max()
    # one strut twice as thick: stiffer in some axis direction, and denser
    radii = np.full(m, r)
    radii[0] = 2 * r
    thicker = FrameHomogenization(kelvin_network, MATERIAL, radius=radii)
    assert thicker.elasticity_tensor()[0, 0] > one[0, 0] or thicker.elasticity_tensor()[1, 1] > one[1, 1]
    assert thicker.relative_density() > FrameHomogenization(kelvin_network, MATERIAL, radius=r).relative_density()


def test_bad_input_is_named(sc_network, kelvin_network):
    shortest = kelvin_network.lengths.min()
    for radius, message in [(0.0, "radius must be positive"), (-1e-4, "radius must be positive"),
                            (np.nan, "radius must be positive"), (None, "radius .* is required"),
                            (0.51 * shortest, "larger than half the shortest strut"),
                            (np.full(3, 1e-4), "one per strut")]:
        with pytest.raises(ValueError, match=message):
            FrameHomogenization(kelvin_network, MATERIAL, radius=radius)
    with pytest.raises(ValueError, match="material must be a Material"):
        FrameHomogenization(sc_network, "steel", radius=1e-4)
    with pytest.raises(ValueError, match="needs the attributes"):
        FrameHomogenization(object(), MATERIAL, radius=1e-4)
    with pytest.raises(ValueError, match="not at its source"):
        PeriodicFrame(sc_network.nodes + 1e-4 * np.arange(len(sc_network.nodes))[:, None], sc_network.edges, A,
                      sc_network.periodic_source, sc_network.periodic_shift)


def test_sensitivities_match_finite_differences(random_network):
    r = 0.005 * A
    h = FrameHomogenization(random_network, MATERIAL, radius=r)
    d = np.array([0.3, 1.0, 0.2])
    res = h.stretch(d, 0.08)
    sens = h.sensitivities(res)
    top = h.shell_energy.topology
    V = np.random.default_rng(5).normal(size=(len(top.free), 3))
    moved = V[top.vertex_free]  # images move with their free node

    def stretched(eps):
        frame = PeriodicFrame(random_network.nodes + eps * moved, random_network.edges, A,
                              random_network.periodic_source, random_network.periodic_shift)
        out = FrameHomogenization(frame, MATERIAL, radius=r).stretch(d, 0.08, initial=res.dofs)
        assert out.converged
        return out

    step = 1e-7 * A
    plus, minus = stretched(step), stretched(-step)
    fd_energy = (plus.energy - minus.energy) / (2 * step)
    assert np.sum(sens.energy * moved) == pytest.approx(fd_energy, rel=1e-5)
    fd_F = (plus.F - minus.F) / (2 * step)
    analytic_F = np.einsum("ijvc,vc->ij", sens.F, moved)
    assert np.abs(analytic_F).max() > 0
    assert np.abs(analytic_F - fd_F).max() < 1e-5 * np.abs(fd_F).max()
