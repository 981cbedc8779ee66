"""Periodic shell input, hinges across the identification, and the assembled energy's derivatives."""

import itertools
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from starvoronoi.mechanics import Homogenization, Material, NewtonOptions, PeriodicShell
from starvoronoi.mechanics.energy import ShellEnergy
from starvoronoi.mechanics.gauge import gauge_basis, strain_parametrization
from starvoronoi.mechanics.meshes import corrugated_sheet, cubic_foam
from starvoronoi.mechanics.shell_cell import topology
from starvoronoi.mechanics.solvers import Factorization, lowest_mode


def perturbed(shell, scale, seed):
    """The shell with its free vertices moved randomly (images follow), so nothing is symmetric."""
    rng = np.random.default_rng(seed)
    X = shell.rest_vertices.copy()
    src = shell.periodic_source
    free = src == np.arange(len(src))
    X[free] += scale * shell.size * rng.normal(size=(free.sum(), 3))
    X = X[src] + shell.size * shell.periodic_shift
    return PeriodicShell(X, shell.triangles, shell.size, src, shell.periodic_shift)


def _fields(shell):
    return dict(
        rest_vertices=shell.rest_vertices,
        triangles=shell.triangles,
        size=shell.size,
        periodic_source=shell.periodic_source,
        periodic_shift=shell.periodic_shift,
    )


# ------------------------------------------------------------------------------------- input validation


def test_valid_input_round_trips_and_duck_types():
    shell = cubic_foam(0.01, 2)
    again = PeriodicShell.from_mesh(SimpleNamespace(**_fields(shell)))
    np.testing.assert_array_equal(again.rest_vertices, shell.rest_vertices)
    assert again.periodic_shift.dtype == np.int64 and again.triangles.dtype == np.int64
    assert PeriodicShell.from_mesh(shell) is shell
    assert again.volume == pytest.approx(1e-6)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda f: f.update(rest_vertices=f["rest_vertices"][:, :2]), "rest_vertices"),
        (lambda f: f.update(size=-1.0), "size"),
        (lambda f: f.update(triangles=f["triangles"] + 1000), "triangle indices"),
        (lambda f: f.update(triangles=f["triangles"][:, :2]), "triangles"),
        (lambda f: f.update(periodic_shift=f["periodic_shift"] + 0.5), "integers"),
        (lambda f: f.update(periodic_source=f["periodic_source"][:-1]), "periodic_source"),
    ],
)
def test_bad_shapes_and_types_are_rejected(change, message):
    fields = _fields(cubic_foam(0.01, 2))
    change(fields)
    with pytest.raises(ValueError, match=message):
        PeriodicShell(**fields)


def test_inconsistent_periodicity_is_rejected():
    shell = cubic_foam(0.01, 2)
    image = int(np.flatnonzero(shell.periodic_source != np.arange(len(shell.periodic_source)))[0])
    fields = _fields(shell)
    fields["periodic_shift"] = shell.periodic_shift.copy()
    fields["periodic_shift"][image] *= 2
    with pytest.raises(ValueError, match="not at its source"):
        PeriodicShell(**fields)
    fields = _fields(shell)
    fields["periodic_source"] = shell.periodic_source.copy()
    other_image = int(np.flatnonzero(shell.periodic_source != np.arange(len(shell.periodic_source)))[1])
    fields["periodic_source"][image] = other_image
    with pytest.raises(ValueError, match="not a free vertex"):
        PeriodicShell(**fields)
    fields = _fields(shell)
    fields["periodic_shift"] = shell.periodic_shift.copy()
    fields["periodic_shift"][shell.periodic_source[image]] = [1, 0, 0]
    with pytest.raises(ValueError, match="free vertex .* nonzero shift"):
        PeriodicShell(**fields)


def test_degenerate_and_unused_input_is_rejected():
    fields = _fields(cubic_foam(0.01, 2))
    tri = fields["triangles"].copy()
    tri[0, 2] = tri[0, 1]
    fields["triangles"] = tri
    with pytest.raises(ValueError, match="degenerate"):
        PeriodicShell(**fields)
    fields = _fields(cubic_foam(0.01, 2))
    n = len(fields["periodic_source"])
    fields["rest_vertices"] = np.vstack([fields["rest_vertices"], [[0.001, 0.002, 0.003]]])
    fields["periodic_source"] = np.append(fields["periodic_source"], n)
    fields["periodic_shift"] = np.vstack([fields["periodic_shift"], [[0, 0, 0]]])
    with pytest.raises(ValueError, match="used by no triangle"):
        PeriodicShell(**fields)
    with pytest.raises(ValueError, match="attributes"):
        PeriodicShell.from_mesh(SimpleNamespace(rest_vertices=fields["rest_vertices"]))


# ------------------------------------------------------------------------------------- hinges


def _naive_hinges(shell):
    """Oracle: wing pairs that share an edge in the infinite tiling, as sorted (edge length, |rest angle|) pairs."""
    X, tri, a = shell.rest_vertices, shell.triangles, shell.size
    found = []
    for i, j in itertools.combinations_with_replacement(range(len(tri)), 2):
        for delta in itertools.product((-1, 0, 1), repeat=3):
            if i == j and delta <= (0, 0, 0):
                continue  # a triangle and its own image: count each of +-delta once
            A, B = X[tri[i]], X[tri[j]] + a * np.array(delta)
            close = np.linalg.norm(A[:, None] - B[None], axis=2) < 1e-9 * a
            if close.sum() != 2:
                continue
            ia, ib = np.nonzero(close)
            oa = A[[k for k in range(3) if k not in ia][0]]
            ob = B[[k for k in range(3) if k not in ib][0]]
            e0, e1 = A[ia[0]], A[ia[1]]
            na = np.cross(e1 - e0, oa - e0)
            nb = np.cross(ob - e0, e1 - e0)
            angle = np.arctan2(np.linalg.norm(np.cross(na, nb)), na @ nb)
            found.append((round(np.linalg.norm(e1 - e0) / a, 9), round(angle, 9)))
    return found


def _hinge_signature(shell):
    hinges = topology(shell).hinges
    r = hinges.rest
    e = r[:, 1] - r[:, 0]
    na = np.cross(e, r[:, 2] - r[:, 0])
    nb = np.cross(r[:, 3] - r[:, 0], e)
    angle = np.arctan2(np.linalg.norm(np.cross(na, nb), axis=1), np.sum(na * nb, axis=1))
    return [(round(np.linalg.norm(ei) / shell.size, 9), round(t, 9)) for ei, t in zip(e, angle)]


@pytest.mark.parametrize("shell", [cubic_foam(0.01, 2), perturbed(cubic_foam(0.01, 2, 0.05), 0.01, 0)])
def test_hinges_match_a_brute_force_search_in_the_tiling(shell):
    ours = _hinge_signature(shell)
    assert len(ours) > 0
    assert sorted(ours) == sorted(_naive_hinges(shell))


def test_foam_junctions_have_six_hinges_and_flat_walls_none_folded():
    """Where two walls cross (4 triangles on an edge) every pair is a hinge; elsewhere walls are flat."""
    shell = cubic_foam(0.01, 2)
    angles = np.array([t for _, t in _hinge_signature(shell)])
    # Per junction edge: 2 flat pairs (a wall continuing) and 4 at 90 degrees.
    n_right = np.sum(np.isclose(angles, np.pi / 2))
    n_flat = np.sum(np.isclose(angles, 0.0))
    assert n_right + n_flat == angles.size
    # Junction lines: 3 lines of 2 edges each (n = 2), through the periodic boundary too.
    assert n_right == 3 * 2 * 4


def test_sheet_hinges_cross_the_periodic_boundary():
    shell = corrugated_sheet(0.01, 4, 0.05)
    top = topology(shell)
    # Every edge of a closed periodic sheet has exactly two triangles: edges = 3/2 triangles.
    assert top.hinges.source.shape[0] == 3 * shell.triangles.shape[0] // 2
    assert np.any(top.hinges.shift[:, 3] != 0)
    assert len(top.gauge) == 1


# ------------------------------------------------------------------------------------- assembled derivatives


def _generic_state(shell, seed):
    rng = np.random.default_rng(seed)
    energy = ShellEnergy(shell, Material())
    top = energy.topology
    basis = gauge_basis(rng.normal(size=3))
    pmat = strain_parametrization(basis)
    t = np.array([1.03, 0.98, 1.01, 0.02, -0.015, 0.01])
    y = shell.rest_vertices[top.free] + 0.01 * shell.size * rng.normal(size=(top.free.size, 3))
    return energy, pmat, y, t


def _energy_of(energy, pmat, q):
    nf = energy.n_free
    ev = energy.evaluate(q[: 3 * nf].reshape(nf, 3), (pmat @ q[3 * nf :]).reshape(3, 3), pmat, order=2)
    return ev


def test_assembled_gradient_and_hessian_match_finite_differences():
    shell = perturbed(cubic_foam(0.01, 2, 0.05), 0.01, 1)
    energy, pmat, y, t = _generic_state(shell, 2)
    q = np.concatenate([y.ravel(), t])
    ev = _energy_of(energy, pmat, q)
    scale = np.concatenate([np.full(3 * energy.n_free, shell.size), np.ones(6)])
    h = 1e-6 * scale
    fd_g = np.empty_like(q)
    fd_h = np.empty((q.size, q.size))
    for i in range(q.size):
        qp, qm = q.copy(), q.copy()
        qp[i] += h[i]
        qm[i] -= h[i]
        ep, em = _energy_of(energy, pmat, qp), _energy_of(energy, pmat, qm)
        fd_g[i] = (ep.energy - em.energy) / (2 * h[i])
        fd_h[:, i] = (ep.gradient - em.gradient) / (2 * h[i])
    hess = ev.hessian.toarray()
    assert ev.bend > 0 and ev.stretch > 0
    np.testing.assert_allclose(ev.gradient * scale, fd_g * scale, rtol=0, atol=1e-7 * np.abs(ev.gradient * scale).max())
    hs = hess * scale[:, None] * scale[None]
    np.testing.assert_allclose(hs, fd_h * scale[:, None] * scale[None], rtol=0, atol=1e-6 * np.abs(hs).max())
    np.testing.assert_allclose(hess, hess.T, atol=1e-12 * np.abs(hess).max())


def test_mixed_hessian_matches_finite_differences():
    shell = perturbed(cubic_foam(0.01, 2, 0.05), 0.01, 3)
    energy, pmat, y, t = _generic_state(shell, 4)
    top = energy.topology
    F = (pmat @ t).reshape(3, 3)
    gauge = top.gauge
    y[gauge] = shell.rest_vertices[top.free[gauge]]
    rest_gradient, mixed = energy.rest_derivatives(y, F, pmat, gauge)
    # A periodic-consistent rest perturbation: images move with their sources.
    rng = np.random.default_rng(5)
    delta = rng.normal(size=(top.free.size, 3))[top.vertex_free]
    h = 1e-7 * shell.size

    def at(sign):
        X = shell.rest_vertices + sign * h * delta
        moved = ShellEnergy(PeriodicShell(X, shell.triangles, shell.size, shell.periodic_source, shell.periodic_shift), Material())
        ym = y.copy()
        ym[gauge] = X[top.free[gauge]]  # the gauge vertex stays at its rest position
        return moved.evaluate(ym, F, pmat, order=1)

    plus, minus = at(1), at(-1)
    fd_energy = (plus.energy - minus.energy) / (2 * h)
    fd_gradient = (plus.gradient - minus.gradient) / (2 * h)
    assert np.sum(rest_gradient * delta) == pytest.approx(fd_energy, rel=1e-6)
    directional = mixed @ delta.ravel()
    np.testing.assert_allclose(directional, fd_gradient, rtol=0, atol=1e-6 * np.abs(fd_gradient).max())


def test_energy_invariant_under_rigid_motions_of_the_cell():
    shell = perturbed(cubic_foam(0.01, 2, 0.05), 0.01, 6)
    sim = Homogenization(shell)
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q if np.linalg.det(q) > 0 else -q
    X = shell.rest_vertices
    assert sum(sim.elastic_energy(X @ R.T + 0.003, R)) == pytest.approx(0.0, abs=1e-18)
    F = np.eye(3) + 0.02 * rng.normal(size=(3, 3))
    x = X @ F.T + 1e-4 * rng.normal(size=X.shape)
    stretch, bend = sim.elastic_energy(x, F)
    moved = sim.elastic_energy(x @ R.T + [0.001, -0.002, 0.0005], R @ F)
    assert moved[0] == pytest.approx(stretch, rel=1e-10)
    assert moved[1] == pytest.approx(bend, rel=1e-10)
    assert bend > 0


# ------------------------------------------------------------------------------------- solvers


def test_factorization_certifies_definiteness():
    rng = np.random.default_rng(0)
    a = sp.random(40, 40, density=0.1, random_state=1)
    spd = (a @ a.T + sp.eye(40)).tocsc()
    fac = Factorization(spd)
    assert fac.positive_definite
    b = rng.normal(size=40)
    np.testing.assert_allclose(spd @ fac.solve(b), b, atol=1e-10)
    assert not Factorization(spd - 2.5 * sp.eye(40)).positive_definite
    assert not Factorization(sp.diags([1.0, 0.0, 2.0])).positive_definite
    mode = lowest_mode(sp.diags([3.0, -2.0, 1.0, -0.5]).tocsc(), np.ones(4))
    np.testing.assert_allclose(np.abs(mode), [0, 1, 0, 0], atol=1e-8)
    assert lowest_mode(spd, np.ones(40)) is None


def test_newton_reports_failure_honestly():
    sim = Homogenization(cubic_foam(0.01, 2), options=NewtonOptions(max_iterations=0))
    result = sim.stretch([1, 1, 0], 0.05, initial=np.concatenate([sim.shell.rest_vertices[sim.shell_energy.topology.free].ravel(), [1, 1, 1, 0, 0, 0]]))
    assert not result.converged
    assert result.residual > sim.options.tolerance
    assert "maximum" in result.message


def test_a_mechanism_is_reported():
    """A single sheet does not resist the lattice vector normal to it: no tensor, no converged stretch."""
    sim = Homogenization(corrugated_sheet(0.01, 4, 0.05))
    C = sim.elasticity_tensor()
    np.testing.assert_array_equal(C[2:5], 0.0)  # zz, yz, xz: nothing depends on the z lattice vector
    assert C[0, 0] > 0 and C[1, 1] > 0
    # Along x, F's z column (T13, T23, T33) is free and costs nothing: a singular Hessian.
    result = sim.stretch([1, 0, 0], 0.01)
    assert not result.converged
    assert "not positive definite" in result.message


def test_disconnected_components_each_get_a_gauge():
    """Two interpenetrating, unconnected foams: each translates freely, so each is anchored; stiffness adds."""
    one = cubic_foam(0.01, 2, 0.05)
    nv = one.rest_vertices.shape[0]
    two = PeriodicShell(
        rest_vertices=np.vstack([one.rest_vertices, one.rest_vertices + 0.005]),
        triangles=np.vstack([one.triangles, one.triangles + nv]),
        size=one.size,
        periodic_source=np.concatenate([one.periodic_source, one.periodic_source + nv]),
        periodic_shift=np.vstack([one.periodic_shift, one.periodic_shift]),
    )
    assert len(topology(two).gauge) == 2
    single, double = Homogenization(one), Homogenization(two)
    np.testing.assert_allclose(double.elasticity_tensor(), 2 * single.elasticity_tensor(), rtol=1e-9, atol=1e-6)
    r1 = single.stretch([1, 0.3, 0], 0.02)
    r2 = double.stretch([1, 0.3, 0], 0.02)
    assert r1.converged and r2.converged
    assert r2.energy == pytest.approx(2 * r1.energy, rel=1e-9)
