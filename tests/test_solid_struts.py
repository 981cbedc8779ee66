"""Printable strut solids (issue 24): the oracles of the shell solids (tests/test_solid.py) on cylinders
joined at nodes: closed and oriented, winding numbers 0 or 1, points near strut axes inside and far
points outside (distances to the segments computed here, independently of the solid), Monte Carlo
volume, cut faces that tile and glued blocks, STL/3MF read back with trimesh, named input errors."""

import os
import sys

import numpy as np
import pytest
import trimesh

import starvoronoi as sv
from starvoronoi.solid.mesh import closedness_defects, signed_volume
from starvoronoi.solid.periodic import glue_copies

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402

A = 0.01


def segment_distances(points, p0, p1):
    """``(n_points,)`` distance from each point to the nearest of the segments ``p0 -> p1``."""
    d = p1 - p0
    best = np.full(len(points), np.inf)
    for start in range(0, len(p0), 200):
        a, b = p0[start:start + 200], d[start:start + 200]
        rel = points[:, None, :] - a[None]
        t = np.clip(np.einsum("nsi,si->ns", rel, b) / np.einsum("si,si->s", b, b), 0, 1)
        gap = np.linalg.norm(rel - t[..., None] * b[None], axis=2)
        best = np.minimum(best, gap.min(axis=1))
    return best


def sc_network(site=(0.1, 0.2, -0.15)):
    """The SC frame of an off-centre site: one node inside the cell, three struts to its images."""
    return sv.UnitCell(np.array([site]) * A, [sv.Metric.octahedron()], A).strut_network(exclude_self=False)


def kelvin_network():
    """BCC sites with the octahedron metric: the Kelvin foam's 24 struts of a / (2 sqrt 2)."""
    return sv.UnitCell.bcc(sv.Metric.octahedron(), size=A).strut_network()


def paper_network():
    """Three randomly rotated icosahedra at random sites (the paper's kind of cell)."""
    rng = np.random.default_rng(0)
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(3)]
    return sv.UnitCell(sv.periodic.random_sites(3, A, seed=rng), metrics, A).strut_network()


def check_cell_solid(net, solid, r, n_points=1500, seed=0):
    """Every oracle on a strut cell solid, against the 27 cells of segments around the cell."""
    assert not any(closedness_defects(solid.triangles).values())
    p0, p1 = struts_near_cell(net, 2 * r)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-A / 2, A / 2, (n_points, 3))
    w = naive.winding_number(q, solid.vertices, solid.triangles)
    assert np.all(np.minimum(np.abs(w), np.abs(w - 1)) < 1e-6)
    fraction = np.mean(w > 0.5)
    assert abs(fraction - solid.volume / A**3) < 4 * np.sqrt(fraction * (1 - fraction) / len(q))
    # inside: within 0.9 r of a strut's axis (the rods hold everything within 0.994 r)
    pick = rng.integers(0, len(p0), 2000)
    t = rng.uniform(0, 1, (2000, 1))
    offset = rng.normal(size=(2000, 3))
    axis = (p1 - p0)[pick]
    offset -= np.sum(offset * axis, axis=1, keepdims=True) * axis / np.sum(axis * axis, axis=1, keepdims=True)
    offset *= rng.uniform(0, 0.9 * r, (2000, 1)) / np.linalg.norm(offset, axis=1, keepdims=True)
    near = p0[pick] + t * axis + offset
    near = near[np.all(np.abs(near) < A / 2 - 1e-9, axis=1)][:400]
    assert len(near) > 100
    assert np.all(naive.winding_number(near, solid.vertices, solid.triangles) > 0.5)
    # outside: farther than 1.2 r from every axis (the balls reach 1.083 r from their node)
    far = segment_distances(q, p0, p1) > 1.2 * r
    assert np.count_nonzero(far) > 100
    assert np.all(w[far] < 0.5)
    assert tiles(solid)
    v2, t2 = glue_copies(solid.vertices, solid.triangles, A, 2)
    assert not any(closedness_defects(t2).values())
    assert signed_volume(v2, t2) == pytest.approx(8 * solid.volume, rel=1e-9)


def struts_near_cell(net, margin):
    """``(p0, p1)`` of the struts of the 27 cells around the cell that come within ``margin`` of it."""
    nodes, edges = net.tiled(3)
    p0, p1 = nodes[edges[:, 0]] - A, nodes[edges[:, 1]] - A
    near = np.all((np.minimum(p0, p1) < A / 2 + margin) & (np.maximum(p0, p1) > -A / 2 - margin), axis=1)
    return p0[near], p1[near]


def tiles(solid):
    """The cut faces on opposite sides of the cube have the same vertices after translation by a."""
    for axis in range(3):
        low = solid.vertices[solid.vertices[:, axis] == -A / 2].copy()
        high = solid.vertices[solid.vertices[:, axis] == A / 2]
        low[:, axis] += A
        if len(low) == 0 or sorted(map(tuple, low)) != sorted(map(tuple, high)):
            return False
    return True


@pytest.fixture(scope="module")
def kelvin():
    net = kelvin_network()
    return net, net.cell_solid(0.05 * A)


def test_sc_cell_solid_passes_every_oracle():
    net = sc_network()
    check_cell_solid(net, net.cell_solid(0.04 * A), 0.04 * A)


def test_kelvin_cell_solid_passes_every_oracle(kelvin):
    net, solid = kelvin
    check_cell_solid(net, solid, 0.05 * A, seed=1)


@pytest.mark.slow
def test_paper_cell_solid_passes_every_oracle():
    net = paper_network()
    r = 0.03 * A
    check_cell_solid(net, net.cell_solid(r), r, n_points=600, seed=2)


def test_per_strut_radii_make_thicker_struts_thicker(kelvin):
    net, solid = kelvin
    radii = np.full(len(net.edges), 0.05 * A)
    radii[::2] = 0.07 * A
    thick = net.cell_solid(radii)
    assert not any(closedness_defects(thick.triangles).values()) and tiles(thick)
    assert thick.volume > 1.3 * solid.volume
    # a point 0.06 a off a thick strut's axis (in the cell) is solid only in the thick solid
    nodes, edges = net.tiled(3)
    nodes = nodes - A
    p0, p1 = nodes[edges[:, 0]], nodes[edges[:, 1]]
    thick_edges = np.tile(radii > 0.06 * A, 27)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1, keepdims=True)
    side = np.cross(axis, [0.6, 0.8, 0.0])
    points = 0.5 * (p0 + p1) + 0.06 * A * side / np.linalg.norm(side, axis=1, keepdims=True)
    e = np.flatnonzero(thick_edges & np.all(np.abs(points) < 0.45 * A, axis=1))[0]
    point = points[e]
    assert segment_distances(point[None], p0[~thick_edges], p1[~thick_edges])[0] > 0.06 * A  # no thin strut there
    assert naive.winding_number(point[None], thick.vertices, thick.triangles)[0] > 0.5
    assert naive.winding_number(point[None], solid.vertices, solid.triangles)[0] < 0.5


def test_block_is_glued_cells_placed_as_the_tiling(kelvin):
    net, solid = kelvin
    block = net.solid(0.05 * A, k=2)
    assert not any(closedness_defects(block.triangles).values())
    assert block.volume == pytest.approx(8 * solid.volume, rel=1e-9)
    assert np.allclose(block.vertices.min(axis=0), -A / 2) and np.allclose(block.vertices.max(axis=0), 1.5 * A)
    nodes, _ = net.tiled(2)
    inner = nodes[np.all((nodes > -A / 2 + 0.1 * A) & (nodes < 1.5 * A - 0.1 * A), axis=1)]
    assert len(inner) > 20
    assert np.all(naive.winding_number(inner, block.vertices, block.triangles) > 0.5)


def test_report_counts_the_struts(kelvin):
    net, solid = kelvin
    r = solid.report()
    assert r["relative_density"] == pytest.approx(solid.volume / A**3)
    assert r["relative_density_estimate"] == pytest.approx(net.relative_density(0.05 * A))
    assert r["bodies"] == 1 and r["trapped_voids"] == 0
    assert r["thickness"] == pytest.approx(0.1 * A)  # the strut diameter
    # no ray across a strut is longer than its diameter (rays leaving through the oblique cut faces are shorter)
    assert r["thinnest_wall"] <= 0.1 * A * 1.01


@pytest.mark.parametrize("suffix", [".stl", ".3mf"])
def test_saved_files_read_back_with_trimesh(kelvin, tmp_path, suffix):
    _, solid = kelvin
    path = tmp_path / f"struts{suffix}"
    solid.save(path)
    mesh = trimesh.load(path, force="mesh")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(solid.volume * 1e9, rel=1e-5)  # mm^3


@pytest.mark.parametrize("radius, message", [
    (0.0, "positive"), (-1e-4, "positive"), (np.nan, "finite"), ("thick", "strut radius"),
    ([1e-4, 2e-4], "one per strut"), (0.006, "half the cell size"),
])
def test_bad_radius_is_named(radius, message):
    with pytest.raises(ValueError, match=message):
        sc_network().cell_solid(radius)


def test_radius_that_swallows_the_channels_is_named():
    # Kelvin's pores stay connected through the hexagons (inradius sqrt(3) / (4 sqrt 2) a = 0.306 a) after
    # the squares (0.177 a) close: 0.25 a still builds, 0.32 a is refused
    net = kelvin_network()
    assert not any(closedness_defects(net.cell_solid(0.25 * A).triangles).values())
    with pytest.raises(ValueError, match="strut radius .* too large"):
        net.cell_solid(0.32 * A)


def test_bad_k_is_named():
    with pytest.raises(ValueError, match="k"):
        sc_network().solid(1e-4, k=0)


@pytest.mark.slow
@pytest.mark.parametrize("make, r_over_a, modulus", [(sc_network, 0.05, "C11"), (kelvin_network, 0.05, "E100")])
def test_solid_fe_is_the_frame_stiffened_at_its_nodes(make, r_over_a, modulus):
    """The solid is stiffer than the frame (the joints' material), by less than if the struts were rigid over
    a ball radius (1.083 r) at both ends: axial (SC) compliance over L - 2.17 r, bending (Kelvin) over
    (L - 2.17 r)^3. Benchmark and table: benchmarks/strut_solid_fe.py, README "Struts"."""
    net = make()
    r = r_over_a * A
    material = sv.Material(1e9, 0.3)
    C = sv.SolidHomogenization(net.cell_solid(r), material).elasticity_tensor()
    Cf = sv.FrameHomogenization(net, material, radius=r).elasticity_tensor()
    rigid = 1 - 2 * 1.083 * r / net.lengths.min()
    if modulus == "C11":
        ratio, bound = C[0, 0] / Cf[0, 0], 1 / rigid
    else:
        S, Sf = np.linalg.inv(C), np.linalg.inv(Cf)
        ratio, bound = Sf[0, 0] / S[0, 0], 1 / rigid**3
        assert -S[0, 1] / S[0, 0] == pytest.approx(-Sf[0, 1] / Sf[0, 0], abs=0.05)
    assert 1 < ratio < bound
