"""Struts of graded infills (issue 24): the Voronoi edges of the bounded diagram checked by brute-force
star distances (three sites equally near), and their printable solid with the shell solids' oracles
(closed, winding numbers 0/1, Monte Carlo volume, points near axes and in the skin inside, far points
and points outside the part outside)."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading
from starvoronoi.solid.mesh import closedness_defects

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402
from test_solid_struts import segment_distances  # noqa: E402

SAMPLES = Path(__file__).parents[1] / "sample_files" / "grading"


@pytest.fixture(scope="module")
def l_shape():
    from starvoronoi.commands.solidify import _infill

    return _infill(SAMPLES / "l_shape_small.toml")


@pytest.fixture(scope="module")
def box():
    part = sv.Box([0.0, 0.0, 0.0], [0.6, 0.5, 0.5])
    layout = grading.lattice_layout(part, "bcc", cell_size=0.25, origin=(0.125, 0.125, 0.125))
    metric = sv.Metric.octahedron().with_radii([1.3, 1.3, 0.8, 0.8, 1.0, 1.0])
    return grading.graded_infill(part, layout, metric, exclusion="none")


def check_voronoi_edges(infill, struts):
    """Every strut's midpoint (and quarter points) has three sites at the same star distance, nearer than
    every other site; degree-1 ends lie on the part's boundary, and no strut runs along it."""
    d = infill.diagram
    p0, p1 = struts.nodes[struts.edges[:, 0]], struts.nodes[struts.edges[:, 1]]
    points = np.vstack([p0 + s * (p1 - p0) for s in (0.25, 0.5, 0.75)])
    distances = np.sort(naive.distance_matrix(points, infill.sites, infill.metrics), axis=1)
    scale = distances[:, 0]
    assert np.all(distances[:, 2] - distances[:, 0] <= 1e-7 * scale)
    ends = np.flatnonzero(np.bincount(struts.edges.ravel()) == 1)
    on_part = naive.point_mesh_distance(struts.nodes[ends], struts.part_vertices, struts.part_faces)[0]
    assert np.all(on_part < 1e-9)
    middle = naive.point_mesh_distance(0.5 * (p0 + p1), struts.part_vertices, struts.part_faces)[0]
    assert np.all(middle > 1e-6)


def test_l_shape_struts_are_voronoi_edges(l_shape):
    struts = l_shape.struts()
    assert len(struts.edges) > 300
    check_voronoi_edges(l_shape, struts)
    # the interfaces' triangulation put no degree-2 node on a straight edge: those were joined
    degree = np.bincount(struts.edges.ravel())
    for v in np.flatnonzero(degree == 2):
        a, b = [e[1] if e[0] == v else e[0] for e in struts.edges[np.any(struts.edges == v, axis=1)]]
        u, w = struts.nodes[a] - struts.nodes[v], struts.nodes[b] - struts.nodes[v]
        assert u @ w / (np.linalg.norm(u) * np.linalg.norm(w)) > -1 + 1e-12


def test_exclusion_drops_edges_that_bound_only_excluded_faces(box):
    struts = box.struts()
    check_voronoi_edges(box, struts)
    # BCC: "lattice" drops the square faces (same sublattice), but every edge also bounds two hexagons
    kept = grading.graded_infill(box.diagram.domain, box.layout, box.metrics[0], exclusion="lattice").struts()
    assert np.array_equal(kept.edges, struts.edges)
    # SC: "lattice" drops every face, so no edge is left
    sc = grading.lattice_layout(box.diagram.domain, "sc", cell_size=0.25, origin=(0.125, 0.125, 0.125))
    # (2 x 2 x 2 sites: their cells are boxes, one corner inside where six struts run to the boundary)
    plain = grading.graded_infill(box.diagram.domain, sc, box.metrics[0], exclusion="none").struts()
    assert len(plain.edges) == 6 and np.bincount(plain.edges.ravel()).max() == 6
    with pytest.raises(ValueError, match="no Voronoi edges"):
        grading.graded_infill(box.diagram.domain, sc, box.metrics[0], exclusion="lattice").struts()


def check_part_solid(struts, solid, r, skin, rng, n_points=1500):
    assert not any(closedness_defects(solid.triangles).values())
    lo, hi = struts.part_vertices.min(axis=0), struts.part_vertices.max(axis=0)
    q = rng.uniform(lo, hi, (n_points, 3))
    w = naive.winding_number(q, solid.vertices, solid.triangles)
    assert np.all(np.minimum(np.abs(w), np.abs(w - 1)) < 1e-6)
    fraction = np.mean(w > 0.5)
    box_volume = np.prod(hi - lo)
    sigma = np.sqrt(fraction * (1 - fraction) / len(q)) * box_volume
    assert abs(fraction * box_volume - solid.volume) < 4 * sigma
    in_part = naive.winding_number(q, struts.part_vertices, struts.part_faces) > 0.5
    assert np.all(w[~in_part] < 0.5)
    p0, p1 = struts.nodes[struts.edges[:, 0]], struts.nodes[struts.edges[:, 1]]
    pick = rng.integers(0, len(p0), 600)
    axis = (p1 - p0)[pick]
    offset = rng.normal(size=(600, 3))
    offset -= np.sum(offset * axis, axis=1, keepdims=True) * axis / np.sum(axis * axis, axis=1, keepdims=True)
    offset *= rng.uniform(0, 0.9 * r, (600, 1)) / np.linalg.norm(offset, axis=1, keepdims=True)
    near = p0[pick] + rng.uniform(0, 1, (600, 1)) * axis + offset
    near = near[naive.winding_number(near, struts.part_vertices, struts.part_faces) > 0.5][:300]
    assert len(near) > 100
    assert np.all(naive.winding_number(near, solid.vertices, solid.triangles) > 0.5)
    to_surface = naive.point_mesh_distance(q, struts.part_vertices, struts.part_faces)[0]
    far = (segment_distances(q, p0, p1) > 1.2 * r) & (to_surface > (2.1 * r if skin else 0))
    assert np.count_nonzero(far) > 100
    assert np.all(w[far] < 0.5)
    if skin:
        inner = q[in_part & (to_surface < 0.9 * 2 * r)]
        assert len(inner) > 10 and np.all(naive.winding_number(inner, solid.vertices, solid.triangles) > 0.5)
        assert solid.report()["bodies"] == 1


@pytest.mark.parametrize("skin", [False, True])
def test_box_strut_solid_passes_every_oracle(box, skin):
    struts = box.struts()
    r = 0.012
    solid = struts.solid(r, skin=skin)
    check_part_solid(struts, solid, r, skin, np.random.default_rng(3 + skin))
    assert solid.report()["relative_density_estimate"] == pytest.approx(struts.relative_density(r))


@pytest.mark.slow
def test_l_shape_strut_solid_with_skin_passes_every_oracle(l_shape):
    struts = l_shape.struts()
    r = 0.01
    check_part_solid(struts, struts.solid(r), r, True, np.random.default_rng(7), n_points=1000)


@pytest.mark.parametrize("radius, message", [(0.0, "positive"), (np.nan, "finite"), (0.3, "fill the part"),
                                             (0.2, "too large")])
def test_bad_radius_is_named(box, radius, message):
    with pytest.raises(ValueError, match=message):
        box.struts().solid(radius)


def test_export_writes_polylines(box, tmp_path):
    struts = box.struts()
    struts.export(tmp_path / "struts.obj")
    text = (tmp_path / "struts.obj").read_text().split("\n")
    assert sum(line.startswith("l ") for line in text) == len(struts.edges)
    with pytest.raises(ValueError, match="obj"):
        struts.export(tmp_path / "struts.stl")
