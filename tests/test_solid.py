"""Printable solids (issue 21): closed forms, independent winding numbers, Monte Carlo volumes, tiling,
file round trips read back with trimesh, named input errors."""

import os
import sys

import numpy as np
import pytest
import trimesh

import starvoronoi as sv
from starvoronoi.solid.mesh import closedness_defects, signed_volume
from starvoronoi.solid.periodic import compact, glue_copies
from starvoronoi.solid.pores import surface_points

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

A = 0.01
H = 3e-4


def near_box(vertices, triangles, low, high, margin):
    """The triangles whose bounding box comes within ``margin`` of the box ``[low, high]``, compacted."""
    t = vertices[triangles]
    keep = np.all((t.min(axis=1) <= high + margin) & (t.max(axis=1) >= low - margin), axis=1)
    return compact(vertices, triangles[keep])


def winding_numbers(vertices, triangles, points):
    """Generalized winding numbers by the oracle's solid angles (L'Huilier, independent of the package)."""
    return naive.winding_number(points, vertices, triangles)


def empty_space_pieces(solid, spacing):
    """Connected pieces (6-neighbours) of the grid points outside the solid (winding number below 1/2),
    on a grid a little larger than the solid: a flood fill. The outside is one piece; every trapped
    void adds one."""
    from scipy import ndimage

    low, high = solid.vertices.min(axis=0) - 2 * spacing, solid.vertices.max(axis=0) + 2 * spacing
    axes = [np.arange(low[i] + spacing / 2, high[i], spacing) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    empty = winding_numbers(solid.vertices, solid.triangles, grid.reshape(-1, 3)) < 0.5
    return ndimage.label(empty.reshape(grid.shape[:3]))[1]


def sc_shell(site):
    cell = sv.UnitCell(np.array([site]), [sv.Metric.octahedron()], A)
    return cell.shell_mesh(exclude_self=False)


def random_shell(kind, seed, n):
    """A random cell: rotated icosahedra (the paper's), tetrahedra, or octahedra with non-convex radii."""
    rng = np.random.default_rng(seed)
    if kind == "nonconvex":
        metrics = [sv.Metric.octahedron().with_radii(rng.uniform(0.5, 1.5, 6)).rotated(rng.uniform(0, 2 * np.pi, 3))
                   for _ in range(n)]
    else:
        metrics = [getattr(sv.Metric, kind)().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(n)]
    return sv.UnitCell(sv.periodic.random_sites(n, A, seed=rng), metrics, A).shell_mesh()


def tiles(solid):
    """The cut faces on opposite sides of the cube have the same vertices after translation by a."""
    for axis in range(3):
        low = solid.vertices[solid.vertices[:, axis] == -A / 2].copy()
        high = solid.vertices[solid.vertices[:, axis] == A / 2]
        low[:, axis] += A
        if sorted(map(tuple, low)) != sorted(map(tuple, high)):
            return False
    return True


def check_cell_solid(shell, solid, h, seed=0):
    """The oracles of issue 21 on a cell solid: closed and oriented, winding numbers 0 or 1, points
    within 0.4 h of a wall inside and farther than 2 h from every wall outside, Monte Carlo volume,
    tiling, and the 2x2x2 block of glued copies closed with 8 times the volume."""
    from scipy.spatial import cKDTree

    assert not any(closedness_defects(solid.triangles).values())
    rng = np.random.default_rng(seed)
    q = rng.uniform(-A / 2, A / 2, (1500, 3))
    w = winding_numbers(solid.vertices, solid.triangles, q)
    assert np.all(np.minimum(np.abs(w), np.abs(w - 1)) < 1e-6)
    fraction = np.mean(w > 0.5)
    assert abs(fraction - solid.volume / A**3) < 4 * np.sqrt(fraction * (1 - fraction) / len(q))
    v, t = shell.tiled(3)
    v, t = near_box(v - A, t, -A / 2, A / 2, 3 * h)
    tri = rng.integers(0, len(t), 300)
    p = np.einsum("ij,ijk->ik", rng.dirichlet(np.ones(3), 300), v[t[tri]])
    n = np.cross(v[t[tri, 1]] - v[t[tri, 0]], v[t[tri, 2]] - v[t[tri, 0]])
    near = p + rng.uniform(-0.4 * h, 0.4 * h, (300, 1)) * n / np.linalg.norm(n, axis=1, keepdims=True)
    near = near[np.all(np.abs(near) < A / 2 - 1e-9, axis=1)]
    assert len(near) > 50
    assert np.all(winding_numbers(solid.vertices, solid.triangles, near) > 0.5)
    samples = surface_points(v, t, 0.1 * h)
    far = cKDTree(samples).query(q)[0] > 2 * h + 0.1 * h  # samples are 0.1 h apart
    assert np.count_nonzero(far) > 20
    assert np.all(w[far] < 0.5)
    assert tiles(solid)
    v2, t2 = glue_copies(solid.vertices, solid.triangles, A, 2)
    assert not any(closedness_defects(t2).values())
    assert signed_volume(v2, t2) == pytest.approx(8 * solid.volume, rel=1e-9)


RANDOM_CELLS = [("icosahedron", 0, 3, 3e-4, 0.0), ("nonconvex", 1, 2, 4e-4, 1e-4),
                # welding the cut-face vertices of a thin fin near y = -a/2 folds it into two opposite
                # triangles (a non-manifold edge until they were dropped)
                ("nonconvex", 2, 3, 3e-4, 0.0)]
RANDOM_STUDY = [("icosahedron", 1, 3, 2e-4, 0.0), ("icosahedron", 2, 3, 6e-4, 2e-4), ("tetrahedron", 0, 4, 3e-4, 0.0),
                ("tetrahedron", 1, 4, 3e-4, 1e-4), ("tetrahedron", 3, 4, 5e-4, 0.0), ("nonconvex", 4, 2, 8e-4, 3e-4)]


@pytest.mark.parametrize("kind, seed, n, h, chamfer", RANDOM_CELLS + [
    pytest.param(*case, marks=pytest.mark.slow) for case in RANDOM_STUDY])
def test_random_cell_solids_pass_every_oracle(kind, seed, n, h, chamfer):
    shell = random_shell(kind, seed, n)
    solid = shell.cell_solid(h, chamfer=chamfer)
    check_cell_solid(shell, solid, h, seed)
    if chamfer > 0:  # the chamfer adds material at the junctions, never removes any
        assert solid.volume > shell.cell_solid(h).volume


def test_fcc_cell_solid_passes_every_oracle():
    shell = sv.UnitCell.fcc(sv.Metric.icosahedron(), size=A).shell_mesh()
    check_cell_solid(shell, shell.cell_solid(H), H)


def test_sc_block_is_the_glued_cells():
    shell = sc_shell([0.0013, -0.0021, 0.0007])
    block = shell.solid(H, k=2)
    assert not any(closedness_defects(block.triangles).values())
    assert block.volume == pytest.approx(8 * (3 * A**2 * H - 3 * A * H**2 + H**3), rel=1e-9)


def test_drain_holes_connect_every_void_to_the_outside():
    # closed-cell SC foam: every cell is a trapped void; walls 1 mm (0.5 mm on the block's faces),
    # so a flood fill on a 0.4 mm grid cannot leak through them
    shell, h = sc_shell([0.0, 0.0, 0.0]), 1e-3
    block = shell.solid(h, k=2)
    assert block.report()["trapped_voids"] == 8
    assert empty_space_pieces(block, 4e-4) == 1 + 8
    drained = shell.solid(h, k=2, drain_holes=3e-3)
    report = drained.report()
    assert report["trapped_voids"] == 0 and report["bodies"] == 1
    assert not any(closedness_defects(drained.triangles).values())
    assert empty_space_pieces(drained, 4e-4) == 1
    assert drained.volume < block.volume


@pytest.fixture(scope="module")
def bcc():
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), size=A).shell_mesh()
    return shell, shell.cell_solid(H)


@pytest.mark.parametrize("site", [[0.0, 0.0, 0.0], [0.0013, -0.0021, 0.0007]])
def test_sc_cell_solid_volume_is_exact(site):
    solid = sc_shell(site).cell_solid(H)
    assert solid.volume == pytest.approx(3 * A**2 * H - 3 * A * H**2 + H**3, rel=1e-9)
    assert solid.cell_size == A
    assert not any(closedness_defects(solid.triangles).values())


def test_closed_oriented_and_winding_numbers_are_zero_or_one(bcc):
    shell, solid = bcc
    assert not any(closedness_defects(solid.triangles).values())
    rng = np.random.default_rng(1)
    w = winding_numbers(solid.vertices, solid.triangles, rng.uniform(-A / 2, A / 2, (300, 3)))
    assert np.all(np.minimum(np.abs(w), np.abs(w - 1)) < 1e-6)


def test_points_near_walls_inside_and_far_points_outside(bcc):
    shell, solid = bcc
    v, t = shell.tiled(3)
    v = v - A
    rng = np.random.default_rng(2)
    tri = rng.integers(0, len(t), 400)
    bary = rng.dirichlet(np.ones(3), 400)
    p = np.einsum("ij,ijk->ik", bary, v[t[tri]])
    n = np.cross(v[t[tri, 1]] - v[t[tri, 0]], v[t[tri, 2]] - v[t[tri, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    near = p + rng.uniform(-0.4 * H, 0.4 * H, (400, 1)) * n
    near = near[np.all(np.abs(near) < A / 2 - 1e-9, axis=1)]
    assert np.all(winding_numbers(solid.vertices, solid.triangles, near) > 0.5)
    from scipy.spatial import cKDTree

    samples = surface_points(*near_box(v, t, -A / 2, A / 2, 3 * H), 0.1 * H)
    q = rng.uniform(-A / 2, A / 2, (3000, 3))
    far = q[cKDTree(samples).query(q)[0] > 2 * H + 0.1 * H][:300]
    assert len(far) > 50
    assert np.all(winding_numbers(solid.vertices, solid.triangles, far) < 0.5)


def test_monte_carlo_volume(bcc):
    shell, solid = bcc
    rng = np.random.default_rng(3)
    q = rng.uniform(-A / 2, A / 2, (1500, 3))
    inside = winding_numbers(solid.vertices, solid.triangles, q) > 0.5
    fraction, sigma = inside.mean(), np.sqrt(inside.mean() * (1 - inside.mean()) / len(q))
    assert abs(fraction - solid.volume / A**3) < 4 * sigma


def test_cell_solid_copies_tile(bcc):
    shell, solid = bcc
    for axis in range(3):
        low = solid.vertices[solid.vertices[:, axis] == -A / 2]
        high = solid.vertices[solid.vertices[:, axis] == A / 2]
        shifted = low.copy()
        shifted[:, axis] += A
        assert sorted(map(tuple, shifted)) == sorted(map(tuple, high))
    block = shell.solid(H, k=2)
    assert not any(closedness_defects(block.triangles).values())
    assert block.volume == pytest.approx(8 * solid.volume, rel=1e-9)


@pytest.mark.parametrize("suffix", [".stl", ".3mf"])
def test_saved_files_read_back_with_trimesh(bcc, tmp_path, suffix):
    _, solid = bcc
    path = tmp_path / f"cell{suffix}"
    solid.save(path)
    mesh = trimesh.load(path, force="mesh")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(solid.volume * 1e9, rel=1e-5)  # mm^3


def test_report(bcc):
    shell, solid = bcc
    r = solid.report()
    assert r["relative_density"] == pytest.approx(solid.volume / A**3)
    assert r["relative_density_estimate"] == pytest.approx(shell.relative_density(H))
    assert r["bodies"] == 1 and r["watertight"]
    assert H * 0.99 <= r["thinnest_wall"] <= H * 1.01 or r["thinnest_wall"] < H


@pytest.mark.parametrize("thickness, chamfer, k, message", [
    (0.0, 0.0, 1, "positive"), (-1e-4, 0.0, 1, "positive"), (np.nan, 0.0, 1, "thickness"),
    (0.02, 0.0, 1, "cell size"), (3e-4, -1e-5, 1, "negative"), (3e-4, 4e-4, 1, "larger than the wall"),
    (3e-4, 0.0, 0, "k"),
])
def test_bad_input_is_named(thickness, chamfer, k, message):
    shell = sc_shell([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=message):
        shell.solid(thickness, k=k, chamfer=chamfer)


def test_thickness_that_closes_the_cell_names_it():
    with pytest.raises(ValueError, match="closes the cell or channel"):
        sc_shell([0.0, 0.0, 0.0]).cell_solid(0.0099)


def test_graded_infill_with_skin_passes_every_oracle():
    from pathlib import Path

    from scipy.spatial import cKDTree

    from starvoronoi.commands.solidify import _infill

    infill = _infill(Path(__file__).parents[1] / "sample_files" / "grading" / "l_shape_small.toml")
    h = 0.01  # the part is 1 m across, cells 0.25 m
    solid = infill.solid(h)  # skin as thick as the walls
    assert not any(closedness_defects(solid.triangles).values())
    d = infill.diagram
    walls, skin = d.interfaces[~infill.excluded], d.boundary
    rng = np.random.default_rng(5)
    lo, hi = d.vertices.min(axis=0), d.vertices.max(axis=0)
    q = rng.uniform(lo, hi, (1500, 3))
    w = winding_numbers(solid.vertices, solid.triangles, q)
    assert np.all(np.minimum(np.abs(w), np.abs(w - 1)) < 1e-6)
    fraction = np.mean(w > 0.5)
    volume = fraction * np.prod(hi - lo)
    assert abs(volume - solid.volume) < 4 * np.sqrt(fraction * (1 - fraction) / len(q)) * np.prod(hi - lo)
    in_part = winding_numbers(d.vertices, skin, q) > 0.5
    assert np.all(w[~in_part] < 0.5)  # nothing outside the part

    def offset_points(triangles, low, high, n=300):
        t = d.vertices[triangles[rng.integers(0, len(triangles), n)]]
        p = np.einsum("ij,ijk->ik", rng.dirichlet(np.ones(3), n), t)
        normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return p + rng.uniform(low, high, (n, 1)) * normal / np.linalg.norm(normal, axis=1, keepdims=True)

    skin_samples = cKDTree(surface_points(d.vertices, skin, 0.1 * h))
    wall_samples = cKDTree(surface_points(d.vertices, walls, 0.1 * h))
    near = offset_points(walls, -0.4 * h, 0.4 * h)
    near = near[skin_samples.query(near)[0] > 1.2 * h]  # clear of the skin (and inside: walls are)
    assert len(near) > 50 and np.all(winding_numbers(solid.vertices, solid.triangles, near) > 0.5)
    in_skin = offset_points(skin, -0.9 * h, -0.1 * h)  # the boundary faces outward: inwards is -normal
    assert np.all(winding_numbers(solid.vertices, solid.triangles, in_skin) > 0.5)
    far = (wall_samples.query(q)[0] > 2.1 * h) & (skin_samples.query(q)[0] > 2.1 * h)
    assert np.count_nonzero(far) > 100 and np.all(w[far] < 0.5)
    # the skin is rounded inside the part's concave edge by a circumscribed polygon: nowhere thinner
    # than built (an inscribed one left it cos 22.5 deg = 0.924 h there, and the report said 9.25 mm)
    assert solid.report()["thinnest_wall"] == pytest.approx(h, rel=1e-6)


def test_openings_are_rounded_by_a_circumscribed_polygon():
    """Two square walls bent 90 degrees along the z axis leave a 90 degree opening outside the bend
    (x, y < 0): every point within h/2 of the edge there is solid, nothing beyond the polygon's corners
    (two 45 degree steps: h / (2 cos 22.5 deg) = 0.541 h) is."""
    from starvoronoi.solid.mesh import checked, from_manifold
    from starvoronoi.solid.thicken import thicken

    v = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 1]], dtype=float)
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 5, 4]])
    h = 0.1
    sv_, st = checked(*from_manifold(thicken(v, t, h)))
    rng = np.random.default_rng(6)
    phi, z = rng.uniform(np.pi, 1.5 * np.pi, 300), rng.uniform(0.2, 0.8, 300)
    for radius, inside in ((0.499 * h, True), (0.545 * h, False)):
        points = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), z])
        assert np.all((winding_numbers(sv_, st, points) > 0.5) == inside)


@pytest.mark.parametrize("skin_thickness", [0.0, -0.1, np.nan, 0.6])
def test_bad_skin_thickness_is_named(skin_thickness):
    from starvoronoi import grading

    domain = sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    infill = grading.graded_infill(domain, grading.random_layout(domain, 4, 0).sites, sv.Metric.octahedron())
    with pytest.raises(ValueError, match="skin thickness"):
        infill.solid(0.05, skin_thickness=skin_thickness)
