"""Shell–strut hybrids (``sv.HybridHomogenization``): additivity where it is exact (SC), the minimum-energy
bound on a random cell, exact derivatives of the combined energy, rigid motions, named errors."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.mechanics.frame import cayley_vector
from starvoronoi.mechanics.gauge import strain_parametrization

A = 0.01
MATERIAL = sv.Material(youngs_modulus=1e9, poisson_ratio=0.3, thickness=3e-4)


@pytest.fixture(scope="module")
def sc_parts():
    cell = sv.UnitCell.sc(sv.Metric.octahedron(), A)
    return cell.shell_mesh(exclude_self=False), cell.strut_network(exclude_self=False)


@pytest.fixture(scope="module")
def random_parts():
    cell = sv.UnitCell.random(3, sv.Metric.icosahedron(), A, seed=4)
    return cell.shell_mesh(), cell.strut_network()


def test_simple_cubic_hybrid_is_the_sum(sc_parts):
    # cube faces and cube edges, each strained uniformly by any macroscopic strain in the linear limit (no
    # fluctuation couples them): the tensors add exactly
    shell, network = sc_parts
    r = 0.03 * A
    Cs = sv.Homogenization(shell, MATERIAL).elasticity_tensor()
    Cf = sv.FrameHomogenization(network, MATERIAL, radius=r).elasticity_tensor()
    hybrid = sv.HybridHomogenization(shell, network, MATERIAL, radius=r)
    Ch = hybrid.elasticity_tensor()
    assert np.abs(Ch - Cs - Cf).max() < 1e-12 * Ch.max()
    assert Cf[0, 0] > 0.04 * Ch[0, 0]  # the struts are not negligible
    res = hybrid.stretch([1, 0, 0], 0.01)
    assert res.converged
    shell_res = sv.Homogenization(shell, MATERIAL).stretch([1, 0, 0], 0.01)
    frame_res = sv.FrameHomogenization(network, MATERIAL, radius=r).stretch([1, 0, 0], 0.01)
    # nonlinear: no longer exactly additive (the shell's transverse contraction loads the struts), but close
    assert res.energy == pytest.approx(shell_res.energy + frame_res.energy, rel=1e-2)
    assert res.energy >= shell_res.energy + frame_res.energy * (1 - 1e-9)


def test_random_hybrid_is_stiffer_than_its_parts_together(random_parts):
    # the hybrid's fluctuation is one for both parts; each part alone minimizes over its own, so
    # e^T C_h e >= e^T C_s e + e^T C_f e for every strain e
    shell, network = random_parts
    r = 0.002 * A
    Cs = sv.Homogenization(shell, MATERIAL).elasticity_tensor()
    Cf = sv.FrameHomogenization(network, MATERIAL, radius=r).elasticity_tensor()
    hybrid = sv.HybridHomogenization(shell, network, MATERIAL, radius=r)
    Ch = hybrid.elasticity_tensor()
    excess = np.linalg.eigvalsh(Ch - Cs - Cf)
    assert excess.min() > -1e-10 * Ch.max()
    assert excess.max() > 1e-5 * Ch.max()  # and it is not exactly additive here: the parts fluctuate apart
    for direction in ([1, 0, 0], [1, 1, 1]):
        assert hybrid.youngs_modulus(direction) > sv.Homogenization(shell, MATERIAL).youngs_modulus(direction)
    res = hybrid.stretch([0, 1, 0], 0.1)
    assert res.converged and res.x.shape == shell.rest_vertices.shape


def _state(hybrid, seed):
    """A perturbed configuration (positions, rotations, strain) and the dofs of it."""
    rng = np.random.default_rng(seed)
    energy = hybrid.shell_energy
    pmat = strain_parametrization(np.eye(3))
    y = hybrid._rest_free + 1e-3 * A * rng.standard_normal(hybrid._rest_free.shape)
    y[hybrid._rotation_start:] = 0.05 * rng.standard_normal((energy.n_free - hybrid._rotation_start, 3))
    t = np.array([1.02, 0.99, 1.01, 0.01, -0.02, 0.015])
    return np.concatenate([y.ravel(), t]), pmat


def test_energy_derivatives_match_finite_differences(random_parts):
    shell, network = random_parts
    hybrid = sv.HybridHomogenization(shell, network, MATERIAL, radius=0.002 * A)
    energy = hybrid.shell_energy
    q, pmat = _state(hybrid, 1)
    n = 3 * energy.n_free

    def evaluate(q, order):
        return energy.evaluate(q[:n].reshape(-1, 3), (pmat @ q[n:]).reshape(3, 3), pmat, order)

    ev = evaluate(q, 2)
    rng = np.random.default_rng(2)
    scale = np.concatenate([np.full(3 * hybrid._rotation_start, A), np.ones(n - 3 * hybrid._rotation_start + 6)])
    for _ in range(3):
        v = rng.standard_normal(len(q)) * scale
        h = 1e-6
        fd = (evaluate(q + h * v, 0).energy - evaluate(q - h * v, 0).energy) / (2 * h)
        assert fd == pytest.approx(ev.gradient @ v, rel=1e-6)
        fd_hv = (evaluate(q + h * v, 1).gradient - evaluate(q - h * v, 1).gradient) / (2 * h)
        hv = ev.hessian @ v
        assert np.linalg.norm(fd_hv - hv) < 1e-5 * np.linalg.norm(hv)


def test_rigid_motions_store_no_energy(random_parts):
    shell, network = random_parts
    hybrid = sv.HybridHomogenization(shell, network, MATERIAL, radius=0.002 * A)
    joints = hybrid._nf - hybrid._rotation_start
    angle = np.deg2rad(70)
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    x = shell.rest_vertices @ R.T + np.array([0.3, -0.2, 0.1]) * A
    reference = hybrid.stretch([1, 0, 0], 0.01).energy
    turned = hybrid.elastic_energy(x, R, cayley_vector(np.broadcast_to(R, (joints, 3, 3))))
    assert abs(sum(turned)) < 1e-12 * reference
    assert sum(hybrid.elastic_energy(x, R)) > 1e-3 * reference  # the same positions, unturned joints: struts bend


def test_bad_input_named(sc_parts):
    shell, network = sc_parts
    with pytest.raises(ValueError, match="radius"):
        sv.HybridHomogenization(shell, network, MATERIAL, radius=0.0)
    with pytest.raises(ValueError, match="radius"):
        sv.HybridHomogenization(shell, network, MATERIAL)
    with pytest.raises(ValueError, match="half the shortest strut"):
        sv.HybridHomogenization(shell, network, MATERIAL, radius=0.6 * A)
    with pytest.raises(ValueError, match="material"):
        sv.HybridHomogenization(shell, network, "steel", radius=0.01 * A)
    kelvin = sv.UnitCell.bcc(sv.Metric.octahedron(), A).strut_network()
    with pytest.raises(ValueError, match="no vertex of the shell"):
        sv.HybridHomogenization(shell, kelvin, MATERIAL, radius=0.01 * A)
    bigger = sv.UnitCell.sc(sv.Metric.octahedron(), 2 * A).strut_network(exclude_self=False)
    with pytest.raises(ValueError, match="cell size"):
        sv.HybridHomogenization(shell, bigger, MATERIAL, radius=0.01 * A)


def test_struts_off_the_shell_are_named_or_left_out():
    # an excluded shell lacks a Voronoi vertex where only excluded faces meet (this cell: one): the raw
    # network does not lie on it; struts_on_shell keeps exactly the struts with both ends on shell vertices
    from starvoronoi.design import DesignSpace, initial_design
    from starvoronoi.mechanics.hybrid import struts_on_shell, strut_vertices

    base = (sv.Metric.octahedron(),) * 2
    space = DesignSpace(base, A, initial_design(base, A, seed=3), {"sites": True, "euler": True, "radii": True})
    cell = space.cell(space.initial)
    shell, network = cell.shell_mesh(), cell.strut_network()
    with pytest.raises(ValueError, match="no vertex of the shell"):
        sv.HybridHomogenization(shell, network, MATERIAL, radius=0.002 * A)
    frame, keep = struts_on_shell(shell, network)
    assert 0 < np.sum(~keep) < 0.1 * len(keep)
    assert len(frame.edges) == np.sum(keep)
    assert np.allclose(frame.lengths, network.lengths[keep], rtol=1e-12)
    strut_vertices(shell, frame)  # every kept node is a shell vertex (raises otherwise)
    C = sv.HybridHomogenization(shell, frame, MATERIAL, radius=0.002 * A).elasticity_tensor()
    assert np.linalg.eigvalsh(C).min() > 0
