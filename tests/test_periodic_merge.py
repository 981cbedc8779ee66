"""Merging never breaks a periodic shell (issue 19, part 2): no free edge and no stacked walls on random
cells and lattices, defects counted and refused, jittered lattices either built or refused with the
remedy (snapping)."""

import naive
import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.mechanics import PeriodicShell
from starvoronoi.periodic import MERGE_TOLERANCE, UnitCell, _quotient
from starvoronoi.periodic import shell as shell_module

from test_periodic_shell import clipped_area, random_library_metrics, total_edge_length

M = sv.Metric
EXACT = dict(merge_tolerance=0.0)
SWEEP_CELLS = 200


# --------------------------------------------------------------------------- independent oracles


def periodic_edges(shell):
    """``(keys, counts)`` of the undirected edges of the periodic mesh, from the public arrays alone:
    an edge is its two free vertices and the lattice shift between its ends, up to reversal."""
    src, shift = shell.periodic_source, shell.periodic_shift
    tri = shell.triangles
    u = tri.ravel()
    v = tri[:, [1, 2, 0]].ravel()
    forward = np.column_stack([src[u], src[v], shift[v] - shift[u]])
    backward = np.column_stack([src[v], src[u], shift[u] - shift[v]])
    # the lexicographically smaller of the two directions names the edge
    smaller = np.array([tuple(f) <= tuple(b) for f, b in zip(forward.tolist(), backward.tolist())])
    keys = np.where(smaller[:, None], forward, backward)
    return np.unique(keys, axis=0, return_counts=True)


def free_edge_count(shell):
    return int(np.sum(periodic_edges(shell)[1] == 1))


def stacked_count(shell):
    """Triangles whose three corners (free vertex and relative shift, in any order) repeat another's."""
    src, shift = shell.periodic_source, shell.periodic_shift
    keys = []
    for t in shell.triangles.tolist():
        corners = sorted((int(src[v]),) + tuple(int(s) for s in shift[v]) for v in t)
        base = np.array(corners[0][1:])
        keys.append(tuple(c[0] for c in corners) + tuple(
            x for c in corners for x in (np.array(c[1:]) - base).tolist()))
    return len(keys) - len(set(keys))


def overlapping_count(shell, eps):
    """Triangles whose centroid lies strictly inside another triangle, within ``eps`` of its plane: two
    walls on one place even where they are triangulated differently."""
    t = shell.vertices[shell.triangles]
    centroid = t.mean(axis=1)
    reach = np.linalg.norm(t - centroid[:, None], axis=2).max(axis=1)
    # candidate (triangle k, centroid i) pairs: i within triangle k's circumscribing ball about its centroid
    near = cKDTree(centroid).query_ball_point(centroid, reach + eps)
    k = np.repeat(np.arange(len(t)), [len(n) for n in near])
    i = np.concatenate([np.asarray(n, dtype=np.int64) for n in near])
    k, i = k[k != i], i[k != i]
    a, u, v = t[k, 0], t[k, 1] - t[k, 0], t[k, 2] - t[k, 0]
    normal = np.cross(u, v)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    p = centroid[i] - a
    on_plane = np.abs(np.einsum("ij,ij->i", p, normal)) <= eps
    # barycentric coordinates of p in (u, v)
    uu, uv, vv = (np.einsum("ij,ij->i", x, y) for x, y in ((u, u), (u, v), (v, v)))
    pu, pv = np.einsum("ij,ij->i", p, u), np.einsum("ij,ij->i", p, v)
    det = uu * vv - uv * uv
    y, z = (vv * pu - uv * pv) / det, (uu * pv - uv * pu) / det
    inside = on_plane & (y > 1e-9) & (z > 1e-9) & (y + z < 1 - 1e-9)
    return len(np.unique(i[inside]))


def assert_valid_merged_shell(cell, exclude):
    """Every oracle a merged shell must meet (and its exact shell for reference)."""
    a = cell.size
    shell = cell.shell_mesh(exclude_self=exclude)
    exact = cell.shell_mesh(exclude_self=exclude, **EXACT)
    for s in (shell, exact):
        assert free_edge_count(s) == 0
        assert stacked_count(s) == 0
        assert overlapping_count(s, 1e-9 * a) == 0
        assert np.array_equal(s.vertices, s.vertices[s.periodic_source] + a * s.periodic_shift)
        q = s.quality()
        assert q["free_edges"] == 0 and q["stacked_triangles"] == 0 and q["overlapping_triangles"] == 0
        assert q["zero_area_triangles"] == 0
        assert "defective" not in s.connectivity["message"]
        PeriodicShell.from_mesh(s)
    # merging moved the surface by about delta a: area within delta a x the wire length
    assert abs(shell.area - exact.area) <= MERGE_TOLERANCE * a * total_edge_length(exact)
    return shell, exact


def sweep_cell(seed):
    """A random cell: 1-6 sites, library metrics (tetrahedra and icosahedra among them), some rotated,
    some with random radii (non-convex)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    return UnitCell.random(n, random_library_metrics(rng, n), size=0.01, seed=seed)


# --------------------------------------------------------------------------- the issue's cells


def test_stacked_walls_become_one():
    """The issue's example had two triangles with the same corners, opposite winding, different sites."""
    cell = UnitCell.random(4, M.icosahedron(), size=0.01, seed=0)
    shell, _ = assert_valid_merged_shell(cell, True)
    assert shell.quality()["stacked_merged"] > 0  # there were walls to merge


def test_no_hole_where_a_fin_collapsed():
    """16 icosahedral sites, seed 7: free edges inside the cell and along the seams, reported as
    connected (the exact shell's oracles are the sweep's)."""
    cell = UnitCell.random(16, M.icosahedron(), size=0.01, seed=7)
    shell = cell.shell_mesh()
    assert free_edge_count(shell) == 0 and stacked_count(shell) == 0
    assert overlapping_count(shell, 1e-9 * cell.size) == 0
    PeriodicShell.from_mesh(shell)
    q = shell.quality()
    assert q["stacked_merged"] > 0 and q["fin_triangles_removed"] > 0
    assert shell.connectivity["message"] == "connected, spans the tiling in all three directions"


# seeds of sweep_cell whose default shells had free edges (25, 137) or stacked triangles (5, 25, 38)
# before the fix, or 21 zero-area triangles left by the overlay (22, refused only by the mechanics); 11
# is a single site
@pytest.mark.parametrize("seed", [5, 11, 22, 25, 38, 137])
def test_random_cells(seed):
    cell = sweep_cell(seed)
    assert_valid_merged_shell(cell, len(cell.sites) > 1)


@pytest.mark.parametrize("lattice, shape", [("sc", "subdivided_octahedron"), ("bcc", "tetrahedron"),
                                            ("bcc", "icosahedron"), ("fcc", "tetrahedron"), ("fcc", "icosahedron")])
def test_lattices(lattice, shape):
    cell = getattr(UnitCell, lattice)(getattr(M, shape)().rotated([0.4, 0.3, 0.2]), size=0.01)
    assert_valid_merged_shell(cell, lattice != "sc")


@pytest.mark.parametrize("seed", [80])
def test_walls_folded_onto_a_cell_plane_become_one(seed):
    """A cell thinner than the merge tolerance over a cell plane: both its walls were put onto the plane,
    triangulated through their own crossing lines, and overlapped by a triangle (about 3e-5 a^2) without
    sharing corners; now they are refined to their common overlay there and made one wall."""
    cell = sweep_cell(seed)
    shell, _ = assert_valid_merged_shell(cell, True)
    q = shell.quality()
    assert q["plane_splits"] > 0 and q["stacked_merged"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(SWEEP_CELLS))
def test_random_cell_sweep(seed):
    cell = sweep_cell(seed)
    assert_valid_merged_shell(cell, len(cell.sites) > 1)


def test_refined_merged_shell_stays_closed():
    cell = UnitCell.random(4, M.icosahedron(), size=0.01, seed=0)
    shell = cell.shell_mesh(target_edge_length=0.002)
    assert free_edge_count(shell) == 0 and stacked_count(shell) == 0
    assert shell.quality()["max_edge"] <= 0.2 + 1e-12


def assert_jacobian_matches_differences(sites0, metrics):
    """Central differences of rebuilt shells (vertices matched by position) against ``jacobian()``."""
    shell = UnitCell(sites0, metrics, 1.0).shell_mesh()
    j = shell.jacobian()[:, :sites0.size]
    v = np.random.default_rng(3).normal(size=sites0.shape)
    fd = naive.matched_central_difference(lambda x: UnitCell(x, metrics, 1.0).shell_mesh().vertices, sites0, v,
                                          1e-7, shell.vertices)
    np.testing.assert_allclose((j @ v.ravel()).reshape(-1, 3), fd, atol=1e-5)
    return shell


# seeds of sweep_cell once refused with a RuntimeError naming an overlap: 52, a flip across a crease of
# one piece laid a triangle over the piece's other facet; 146, the flips after a cap split laid a triangle
# over a coplanar wall inside the cell (not in a cell plane, where the overlay would resolve it)
@pytest.mark.parametrize("seed", [52, 146])
def test_flips_never_lay_a_triangle_over_another(seed):
    cell = sweep_cell(seed)
    shell, _ = assert_valid_merged_shell(cell, len(cell.sites) > 1)
    assert shell.quality()["min_angle"] >= 0.5


def test_jacobian_of_a_shell_with_merged_walls():
    sites0 = UnitCell.random(4, M.icosahedron(), size=1.0, seed=0).sites.copy()
    shell = assert_jacobian_matches_differences(sites0, M.icosahedron())
    assert shell.quality()["stacked_merged"] > 0


def test_jacobian_of_walls_refined_in_a_cell_plane():
    """Seed 80's fold: crossing points of two walls' edges in a cell plane are new vertices, whose
    derivative is the chain rule of the two lines' intersection (the cell at a = 1; gauges scale)."""
    cell = sweep_cell(80)
    shell = assert_jacobian_matches_differences(cell.sites / cell.size, cell.metrics)
    assert shell.quality()["plane_splits"] > 0


# --------------------------------------------------------------------------- defects are refused


def test_defects_are_counted_and_a_defective_shell_is_refused(monkeypatch):
    cell = UnitCell.random(4, M.icosahedron(), size=0.01, seed=0)
    shell = cell.shell_mesh()
    mesh = shell._mesh
    # a stacked copy of a triangle, reversed, and a triangle missing: counted, and said
    mesh.tri_class = np.vstack([mesh.tri_class[1:], mesh.tri_class[1:2, ::-1]])
    mesh.tri_shift = np.concatenate([mesh.tri_shift[1:], mesh.tri_shift[1:2, ::-1]])
    mesh.tri_group = np.concatenate([mesh.tri_group[1:], mesh.tri_group[1:2]])
    assert shell.defects["stacked_triangles"] == 1
    assert shell.defects["free_edges"] >= 1
    q = shell.quality()
    assert q["stacked_triangles"] == 1 and q["free_edges"] == shell.defects["free_edges"]
    assert "defective" in shell.connectivity["message"]
    # without the merge of stacked walls, the construction refuses the mesh instead of returning it
    monkeypatch.setattr(_quotient, "merge_stacked", lambda mesh, sites, same: (mesh, sites))
    with pytest.raises(RuntimeError, match="stacked triangle"):
        cell.shell_mesh()


def test_a_zero_area_triangle_is_a_defect_and_refused():
    """A triangle whose corners lie on one line (the mechanics has no rest state for it) is counted with
    the other defects, named in the connectivity message and refused by the construction's final check."""
    cell = UnitCell.random(4, M.icosahedron(), size=0.01, seed=0)
    shell = cell.shell_mesh()
    mesh = shell._mesh
    assert shell.defects["zero_area_triangles"] == 0
    # move one corner of a triangle onto the midpoint of its other two: that triangle has no area left
    corners = mesh.corners()
    t = 0
    c0, s0 = mesh.tri_class[t, 0], mesh.tri_shift[t, 0]
    mesh.position = mesh.position.copy()
    mesh.position[c0] = 0.5 * (corners[t, 1] + corners[t, 2]) - cell.size * s0
    t_corners = mesh.corners()[t]
    assert np.linalg.norm(np.cross(t_corners[1] - t_corners[0], t_corners[2] - t_corners[0])) < 1e-18
    assert shell.defects["zero_area_triangles"] >= 1
    assert shell.quality()["zero_area_triangles"] == shell.defects["zero_area_triangles"]
    assert "zero-area triangle" in shell.connectivity["message"]
    with pytest.raises(RuntimeError, match=r"the shell has .* [1-9]\d* zero-area triangle"):
        shell_module._check_closed(mesh)


# --------------------------------------------------------------------------- jittered lattices


def test_jittered_lattice_of_the_issue_is_exact():
    """The issue's jittered BCC octahedra: the exact shell is the tiled diagram's interfaces cut to the
    cell (an independent clip), and within the jitter of the snapped lattice's."""
    sites = [[-0.0025] * 3, [0.0025 + 1e-9, 0.0025, 0.0025]]
    cell = UnitCell(sites, M.octahedron(), size=0.01)
    a = cell.size
    shell = cell.shell_mesh(exclude_self=False, **EXACT)
    d = cell.periodic_diagram
    assert shell.area == pytest.approx(clipped_area(d.vertices, d.interfaces, np.full(3, -a / 2),
                                                   np.full(3, a / 2)), rel=1e-9)
    snapped = cell.snapped().shell_mesh(exclude_self=False, **EXACT)
    assert abs(shell.area - snapped.area) <= 1e-6 * total_edge_length(snapped)
    for s in (shell, cell.shell_mesh(exclude_self=False)):
        assert free_edge_count(s) == 0 and stacked_count(s) == 0
        PeriodicShell.from_mesh(s)


JITTERED = [  # the tiled diagram has open cell edges or flat triangles, or its cut has free edges
    (M.cube(), [[-0.0025] * 3, [0.0025] * 3], 1e-9, 1, "open cell edge"),
    (M.icosahedron(), [[-0.0025] * 3, [0.0025, -0.0025, -0.0025]], 1e-9, 1, "open cell edge"),
    (M.cube(), [[-0.0025] * 3, [0.0025, -0.0025, -0.0025]], 1e-7, 1, "flat triangle"),
    (M.octahedron(), [[-0.0025] * 3, [0.0025] * 3], 1e-8, 2, "have a single face"),
]


@pytest.mark.parametrize("metric, sites, jitter, seed, problem", JITTERED)
def test_jittered_lattices_say_to_snap(metric, sites, jitter, seed, problem):
    rng = np.random.default_rng(seed)
    sites = np.array(sites) + jitter * 0.01 * rng.uniform(-1, 1, (2, 3))
    cell = UnitCell(sites, metric, size=0.01)
    with pytest.raises(ValueError, match=rf"{problem}.*cell\.snapped\(\)"):
        cell.shell_mesh(exclude_self=False, **EXACT)
    snapped = cell.snapped()
    assert np.abs(snapped.sites - cell.sites).max() <= 2.0**-17 * cell.size
    assert_valid_merged_shell(snapped, False)


def test_snapped_cell_stays_in_the_half_open_cell():
    a = 0.01
    cell = UnitCell([[0.5 * a - 1e-9, 0.1 * a, 0.0], [0.2 * a, -0.5 * a + 1e-10, 0.3 * a]], M.octahedron(), a)
    snapped = cell.snapped()
    assert np.all((snapped.sites >= -0.5 * a) & (snapped.sites < 0.5 * a))
    assert snapped.sites[0, 0] == -0.5 * a  # the + face is the - face of the next cell
    assert snapped.sites[1, 1] == -0.5 * a
    steps = (snapped.sites + 0.5 * a) / a * 2**16
    assert np.abs(steps - np.round(steps)).max() < 1e-9
    assert snapped.metrics == cell.metrics


def test_overlapping_triangles_are_counted_periodically():
    """``overlap_count`` on a small hand-made quotient mesh: a triangle inside another of the same plane
    (also through a lattice translation) overlaps it; a neighbour across a shared edge, a triangle lifted
    off the plane or the same corners (a stack, counted apart) do not."""
    from scipy.sparse import csr_matrix

    position = np.array([[0, 0, 0.1], [0.2, 0, 0.1], [0, 0.2, 0.1], [0.05, 0.05, 0.1], [0.1, -0.1, 0.1],
                         [0.05, 0.05, 0.1 + 1e-3]])

    def count(triangles, shifts=None):
        tri = np.array(triangles)
        shift = np.zeros((len(tri), 3, 3), dtype=np.int64) if shifts is None else np.array(shifts)
        mesh = _quotient.QuotientMesh(size=1.0, position=position, on_plane=np.zeros((6, 3), dtype=bool),
                                      weights=csr_matrix((18, 18)), kind=np.zeros(6, dtype=np.int64),
                                      tri_class=tri, tri_shift=shift, tri_group=np.zeros(len(tri), dtype=np.int64))
        return _quotient.overlap_count(mesh, 1e-9)

    assert count([[0, 1, 2], [0, 1, 3]]) == 2
    assert count([[0, 1, 2], [0, 1, 3]], [[[1, 0, 0]] * 3, [[0, 0, 0]] * 3]) == 2  # seen across the seam
    assert count([[0, 1, 2], [1, 0, 4]]) == 0
    assert count([[0, 1, 2], [0, 1, 5]]) == 0
    assert count([[0, 1, 2], [2, 1, 0]]) == 0
