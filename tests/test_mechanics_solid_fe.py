"""Periodic homogenization of cell solids by P2 tetrahedra (SolidHomogenization) against closed forms.

Oracles: the isotropic tensor of the material (solid cube), the plane-stress tensor of a laminate of
separate plates (exact for P2: its solution is linear), and the SC foam's plate formulas (asymptotic,
``O(h/a)``).
"""

import manifold3d as m3
import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.mechanics import Material, solid_fe
from starvoronoi.mechanics.solid_cells import CellSolid, cubic_foam_solid, diagonal_laminate, solid_cube

E, NU = 2e9, 0.3
MATERIAL = Material(E, NU, 1.0)
A = 0.01  # cell size, m


def isotropic(E, nu):
    """The 6x6 Voigt tensor of an isotropic material from its Lame constants (engineering shears)."""
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[:3, :3] += 2 * mu * np.eye(3)
    C[3:, 3:] = mu * np.eye(3)
    return C


def voigt_strain(e):
    """Symmetric strain tensor of a Voigt vector (xx, yy, zz, yz, xz, xy; engineering shears)."""
    return np.array([[e[0], e[5] / 2, e[4] / 2], [e[5] / 2, e[1], e[3] / 2], [e[4] / 2, e[3] / 2, e[2]]])


def laminate_tensor(E, nu, fraction, normal):
    """``fraction`` times the plane-stress energy of the strain's in-plane part, for plates of unit ``normal``."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    t1 = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    in_plane = np.array([[t1 @ voigt_strain(e) @ t1, t2 @ voigt_strain(e) @ t2, 2 * t1 @ voigt_strain(e) @ t2]
                         for e in np.eye(6)]).T  # (3, 6)
    Q = E / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    return fraction * in_plane.T @ Q @ in_plane


def plate_values(h_over_a):
    """The SC foam's plate C11, C12, C44 (walls in plane stress, junctions ignored), Pa."""
    f = h_over_a / (1 - NU**2)
    return np.array([2 * E * f, NU * E * f, E * h_over_a / (2 * (1 + NU))])


def cubic_constants(C):
    return np.array([C[0, 0], C[0, 1], C[3, 3]])


@pytest.fixture(scope="module")
def cube():
    return sv.SolidHomogenization(solid_cube(A), MATERIAL, element_size=A / 3)


@pytest.fixture(scope="module")
def foam():
    """SC foam at h/a = 0.1, default element size (a/4)."""
    return sv.SolidHomogenization(cubic_foam_solid(A, 0.1 * A), MATERIAL)


def test_solid_cube_gives_the_materials_own_tensor(cube):
    C = cube.elasticity_tensor()
    assert np.allclose(C, isotropic(E, NU), rtol=0, atol=1e-9 * E)


def test_solid_cube_moduli_and_poisson_ratios_are_the_materials(cube):
    d = np.random.default_rng(1).normal(size=(5, 3))
    assert np.allclose(cube.youngs_modulus(d), E, rtol=1e-9)
    assert cube.poisson_ratio([1, 0, 0], [0, 1, 0]) == pytest.approx(NU, rel=1e-9)
    assert cube.poisson_ratio([1, 1, 0], [0, 0, 1]) == pytest.approx(NU, rel=1e-9)


def test_uniform_strain_energy_is_the_volume_times_the_energy_density(cube):
    e = np.array([1e-3, -2e-4, 5e-4, 3e-4, -1e-4, 2e-4])
    u = cube.nodes @ voigt_strain(e)
    assert cube.energy(u) == pytest.approx(0.5 * A**3 * e @ isotropic(E, NU) @ e, rel=1e-10)


def test_pure_bending_is_held_exactly(cube):
    """P2 holds quadratic fields: u = (-k z x, 0, k x^2 / 2) is the strain -k z along x alone,
    of energy (lam + 2 mu) k^2 a^5 / 24."""
    k = 0.1 / A
    x, z = cube.nodes[:, 0], cube.nodes[:, 2]
    u = np.column_stack([-k * z * x, np.zeros_like(x), 0.5 * k * x**2])
    assert cube.energy(u) == pytest.approx(isotropic(E, NU)[0, 0] * k**2 * A**5 / 24, rel=1e-10)


def test_rigid_motions_store_no_energy(foam):
    x = foam.nodes  # displacements below all of size 1e-3 a, so roundoff is alike
    strained = foam.energy(x @ voigt_strain([1e-3, 0, 0, 0, 0, 0]))
    assert foam.energy(np.broadcast_to(A * np.array([1e-3, -1e-3, 5e-4]), x.shape)) < 1e-12 * strained
    rotation = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0]]) * 1e-3  # small rotation about z (linear)
    assert foam.energy(x @ rotation.T) < 1e-12 * strained


def test_tensor_is_symmetric(foam):
    C = foam.elasticity_tensor()
    assert np.abs(C - C.T).max() < 1e-9 * np.abs(C).max()
    assert np.all(np.linalg.eigvalsh(C) > 0)


def test_sc_foam_has_cubic_symmetry_to_mesh_accuracy(foam):
    C = foam.elasticity_tensor()
    c11, c12, c44 = np.diag(C)[:3], C[[0, 0, 1], [1, 2, 2]], np.diag(C)[3:]
    for group in (c11, c12, c44):
        assert np.ptp(group) < 1e-3 * group.mean()
    coupling = C.copy()
    coupling[:3, :3] = 0
    coupling[3:, 3:] -= np.diag(c44)
    assert np.abs(coupling).max() < 1e-3 * C[0, 0]


def test_walls_on_the_cell_faces_enclose_a_cavity_that_is_not_meshed(foam):
    """Centred on the cell's corner, the foam's cell is a hollow box: its cavity must stay empty."""
    corner = sv.SolidHomogenization(cubic_foam_solid(A, 0.1 * A, centre=(A / 2,) * 3), MATERIAL)
    C, D = foam.elasticity_tensor(), corner.elasticity_tensor()
    assert np.linalg.norm(D - C) < 0.01 * np.linalg.norm(C)


def test_diagonal_laminate_is_exactly_the_plane_stress_plates():
    """Separate plates of normal (1,1,0)/sqrt(2) crossing the cell obliquely: exact at any mesh (P2 holds linear fields)."""
    sim = sv.SolidHomogenization(diagonal_laminate(A, 0.1 * A), MATERIAL)
    expected = laminate_tensor(E, NU, 0.2, [1, 1, 0])
    assert np.allclose(sim.elasticity_tensor(), expected, rtol=0, atol=1e-8 * E)


def test_convergence_of_an_exact_case_reports_no_change():
    sim = sv.SolidHomogenization(diagonal_laminate(A, 0.1 * A), MATERIAL, element_size=0.25 * A)
    study = sim.convergence(steps=1, ratio=1.6)
    assert study.element_sizes == pytest.approx([0.4 * A, 0.25 * A])
    assert study.unknowns[0] < study.unknowns[1]
    assert np.isnan(study.changes[0]) and study.changes[1] < 1e-9
    assert np.array_equal(study.tensors[-1], sim.elasticity_tensor())


def test_tensor_does_not_depend_on_where_the_cell_is_cut(foam):
    shifted = sv.SolidHomogenization(cubic_foam_solid(A, 0.1 * A, centre=(0.3 * A, -0.47 * A, 0.1 * A)), MATERIAL)
    C, D = foam.elasticity_tensor(), shifted.elasticity_tensor()
    assert np.linalg.norm(D - C) < 0.01 * np.linalg.norm(C)  # the mesh's own change at this size: 1.1 %


def test_laminate_cut_elsewhere_is_exact_too():
    """The same plates shifted along x by a/3 (cut faces elsewhere): still exactly the plates."""
    sim = sv.SolidHomogenization(diagonal_laminate(A, 0.1 * A, offset=A / 3), MATERIAL)
    assert np.allclose(sim.elasticity_tensor(), laminate_tensor(E, NU, 0.2, [1, 1, 0]), rtol=0, atol=1e-8 * E)


@pytest.mark.parametrize("h_over_a", [0.1, pytest.param(0.05, marks=pytest.mark.slow)])
def test_sc_foam_approaches_the_plate_formulas_like_h_over_a(h_over_a):
    """At element_size = 4 h (similar meshes), the deviation from the plates halves with h/a."""
    deviations = []
    for h in (h_over_a, h_over_a / 2):
        sim = sv.SolidHomogenization(cubic_foam_solid(A, h * A), MATERIAL, element_size=4 * h * A)
        deviations.append(cubic_constants(sim.elasticity_tensor()) / plate_values(h) - 1)
    coarse, fine = np.array(deviations)
    assert np.all(np.abs(coarse) < 4 * h_over_a)
    assert np.all((coarse / fine > 1.6) & (coarse / fine < 2.4))


@pytest.mark.slow
def test_sc_foam_plate_study():
    """h/a = 0.08, 0.04, 0.02 at element size 4 h: the deviation divided by h/a is the same (it is O(h/a))."""
    rows = []
    for h in (0.08, 0.04, 0.02):
        sim = sv.SolidHomogenization(cubic_foam_solid(A, h * A), MATERIAL, element_size=4 * h * A)
        rows.append((cubic_constants(sim.elasticity_tensor()) / plate_values(h) - 1) / h)
    assert np.all(np.abs(np.array(rows) - rows[-1]) < 0.15)


@pytest.mark.slow
def test_sc_foam_mesh_convergence():
    """h/a = 0.1 meshed at 4h, 2h, h: the tensor's change shrinks and is below 5 %."""
    sim = sv.SolidHomogenization(cubic_foam_solid(A, 0.1 * A), MATERIAL, element_size=0.1 * A)
    changes = sim.convergence(steps=2, ratio=2.0).changes
    assert changes[2] < changes[1] < 0.05


def make_solid(manifold):
    mesh = manifold.to_mesh64()
    return CellSolid(np.asarray(mesh.vert_properties[:, :3]), np.asarray(mesh.tri_verts, dtype=np.int64), A)


def box(lo, hi):
    return m3.Manifold.cube(tuple(np.subtract(hi, lo))).translate(tuple(lo))


def test_cut_faces_that_do_not_match_are_refused():
    slab = box([-A / 2, -A / 2, -0.05 * A], [A / 2, A / 2, 0.05 * A])
    bump = box([0.4 * A, 0.1 * A, 0.0], [A / 2, 0.2 * A, 0.2 * A])  # reaches the face x = +a/2 only
    with pytest.raises(ValueError, match="does not tile.*x = -a/2 and x = \\+a/2"):
        sv.SolidHomogenization(make_solid(slab + bump), MATERIAL)


def test_a_loose_piece_is_refused():
    slab = box([-A / 2, -A / 2, -0.05 * A], [A / 2, A / 2, 0.05 * A])
    island = box([-0.1 * A, -0.1 * A, 0.2 * A], [0.1 * A, 0.1 * A, 0.3 * A])
    with pytest.raises(ValueError, match="falls apart into 2 pieces"):
        sv.SolidHomogenization(make_solid(slab + island), MATERIAL, element_size=0.25 * A)


@pytest.mark.parametrize("size", [0.0, -1e-3, float("nan"), "big"])
def test_element_size_must_be_positive(size):
    with pytest.raises(ValueError, match="element_size must be a positive finite number"):
        sv.SolidHomogenization(solid_cube(A), MATERIAL, element_size=size)


def test_element_size_too_small_is_refused_before_meshing():
    with pytest.raises(ValueError, match="element_size 1e-06 is too small"):
        sv.SolidHomogenization(solid_cube(A), MATERIAL, element_size=1e-6)


def test_surface_defects_are_refused():
    cube = solid_cube(A)
    with pytest.raises(ValueError, match="not closed: 3 edges"):
        sv.SolidHomogenization(CellSolid(cube.vertices, cube.triangles[1:], A), MATERIAL)
    with pytest.raises(ValueError, match="its triangles must face outward"):
        sv.SolidHomogenization(CellSolid(cube.vertices, cube.triangles[:, ::-1], A), MATERIAL)
    with pytest.raises(ValueError, match="reaches outside its cell"):
        sv.SolidHomogenization(CellSolid(1.1 * cube.vertices, cube.triangles, A), MATERIAL)
    with pytest.raises(ValueError, match="cell_solid.cell_size must be a positive"):
        sv.SolidHomogenization(CellSolid(cube.vertices, cube.triangles, 0.0), MATERIAL)
    with pytest.raises(ValueError, match="cell_solid.triangles must be an \\(m, 3\\) integer array"):
        sv.SolidHomogenization(CellSolid(cube.vertices, cube.triangles.astype(float), A), MATERIAL)


def test_flat_caps_on_the_surface_are_dropped_and_other_flat_tetrahedra_refused():
    nodes = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1e-12], [0.3, 0.3, 0.5], [0.5, 0.2, 0.0]])
    surface = solid_fe.PeriodicSurface(nodes[:4], np.array([[0, 1, 3], [0, 3, 2]]), None, 4.0)
    tets = np.array([[0, 1, 2, 4], [0, 1, 2, 3], [0, 1, 3, 5]])  # a regular one; caps over the surface's plane
    np.testing.assert_array_equal(solid_fe._without_flat_caps(nodes, tets, surface), tets[:1])
    nodes[5, 0] = 2.0  # (2, 0.2, 0) is in the plane but off the surface: not a cap
    with pytest.raises(ValueError, match="1 flat tetrahedra inside"):
        solid_fe._without_flat_caps(nodes, tets, surface)


def test_a_tensor_above_the_voigt_bound_or_indefinite_is_refused():
    material = sv.Material(E, NU)
    C = 0.5 * isotropic(E, NU)
    solid_fe.check_tensor(C, material, 0.5)  # the bound itself passes
    with pytest.raises(RuntimeError, match="Voigt bound"):
        solid_fe.check_tensor(C, material, 0.4)
    C[0, 0] = -1e-3 * E
    with pytest.raises(RuntimeError, match="positive semidefinite"):
        solid_fe.check_tensor(C, material, 1.0)
