"""orient_pieces: one winding per edge-manifold piece, closed pieces outward; applied to job meshes and files."""

import threading

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import starvoronoi as sv
from starvoronoi.geometry.orientation import flipped_edges, orient_pieces
from starvoronoi.io import read_mesh, write_mesh
from starvoronoi.jobs import JOB_KINDS, run


def outward_sphere(n=40, seed=0, centre=(0.0, 0.0, 0.0)):
    """A closed convex triangle mesh; outward by the hull's own facet normals (an independent oracle)."""
    points = np.random.default_rng(seed).normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    hull = ConvexHull(points)
    faces = hull.simplices.copy()
    corners = points[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    inward = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return points + centre, faces


def same_rows_up_to_winding(a, b):
    """Each row of ``a`` is the row of ``b`` or its reversal (same order)."""
    return all(tuple(x) == tuple(y) or tuple(x) == tuple(y[::-1]) for x, y in zip(a, b))


def signed_volume(vertices, triangles):
    c = vertices[triangles]
    return np.einsum("ij,ij->", c[:, 0], np.cross(c[:, 1], c[:, 2])) / 6


def test_a_closed_mesh_with_scrambled_winding_comes_out_outward():
    vertices, outward = outward_sphere()
    rng = np.random.default_rng(1)
    for reversed_fraction in (0.3, 1.0):
        scrambled = outward.copy()
        chosen = rng.random(len(outward)) < reversed_fraction
        scrambled[chosen] = scrambled[chosen][:, ::-1]
        assert flipped_edges(scrambled) > 0 or reversed_fraction == 1.0
        np.testing.assert_array_equal(orient_pieces(vertices, scrambled), outward)


def test_a_large_mesh_is_oriented_too():
    # 60k triangles: triangle-pair keys past 2**31 (a SciPy int32 traversal order must not overflow them)
    vertices, outward = outward_sphere(30000, 4)
    scrambled = outward.copy()
    scrambled[1::2] = scrambled[1::2, ::-1]
    np.testing.assert_array_equal(orient_pieces(vertices, scrambled), outward)


def test_pieces_are_oriented_separately():
    # two closed spheres (one scrambled inward) and an open strip, in one soup; a non-manifold fan apart
    a, fa = outward_sphere(30, 2, centre=(-3.0, 0.0, 0.0))
    b, fb = outward_sphere(30, 3, centre=(3.0, 0.0, 0.0))
    strip = np.array([[x, y, 5.0] for x in range(5) for y in range(2)], dtype=float)
    fs = np.array([[2 * i, 2 * i + 2, 2 * i + 1] for i in range(4)]
                  + [[2 * i + 1, 2 * i + 2, 2 * i + 3] for i in range(4)])
    fs[[1, 5]] = fs[[1, 5]][:, ::-1]  # two of eight strip triangles wound the other way
    fan = np.array([[0, 0, 9], [1, 0, 9], [0, 1, 9], [0, -1, 9.5], [-1, 0, 9]], dtype=float)
    ff = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three triangles on one edge: no manifold edge
    vertices = np.vstack([a, b, strip, fan])
    offsets = np.cumsum([0, len(a), len(b), len(strip)])
    triangles = np.vstack([fa + offsets[0], fb[:, ::-1] + offsets[1], fs + offsets[2], ff + offsets[3]])
    got = orient_pieces(vertices, triangles)
    assert flipped_edges(got) == 0 and same_rows_up_to_winding(got, triangles)
    pieces = np.split(got, np.cumsum([len(fa), len(fb), len(fs)]))
    np.testing.assert_array_equal(pieces[0], fa + offsets[0])
    np.testing.assert_array_equal(pieces[1], fb + offsets[1])  # turned back outward
    strip_normals = np.cross(*(vertices[pieces[2][:, k]] - vertices[pieces[2][:, 0]] for k in (1, 2)))
    assert np.all(strip_normals[:, 2] > 0)  # the winding six of the eight had: normals up (+z)
    np.testing.assert_array_equal(pieces[3], ff + offsets[3])  # no manifold edge: left alone


def test_the_default_cell_job_sends_a_consistently_wound_block(tmp_path):
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    vertices, triangles = shell.tiled(2)
    assert flipped_edges(triangles) == 108  # the backend's site-to-site winding (issue 19)
    events = []
    run({"job": "j", "kind": "unit_cell", "params": {"cell": {"lattice": "bcc"}, "tiles": 2},
         "out_dir": str(tmp_path)}, events.append, threading.Event(), JOB_KINDS)
    assert events[-1]["event"] == "result", events[-1]
    with np.load(events[-1]["files"]["mesh"]) as mesh:
        np.testing.assert_allclose(mesh["vertices"], vertices)
        assert flipped_edges(mesh["triangles"]) == 0 and same_rows_up_to_winding(mesh["triangles"], triangles)
        # the BCC block's walls all separate sites 0 and 1; by cell there are several colours
        assert len(np.unique(mesh["labels"])) == 1 and len(np.unique(mesh["cells"])) >= 8


@pytest.fixture(scope="module")
def graded_beam(tmp_path_factory):
    """The graded beam of sample_files/blender/bake_graded_infill.py (cell 0.6), through the infill job."""
    folder = tmp_path_factory.mktemp("beam")
    vertices = np.array([[x, y, z] for x in (-3.0, 3.0) for y in (-0.6, 0.6) for z in (-0.6, 0.6)])
    hull = ConvexHull(vertices)
    faces = []
    for simplex, equation in zip(hull.simplices, hull.equations):
        c = vertices[simplex]
        faces.append(simplex if np.dot(np.cross(c[1] - c[0], c[2] - c[0]), equation[:3]) > 0 else simplex[::-1])
    np.savez(folder / "domain.npz", vertices=vertices, faces=np.array(faces))
    metric = {"shape": "icosahedron"}
    field = {"kind": "ranges", "axis": "x", "ranges": [
        {"lo": None, "hi": -2.0, "metric": metric}, {"lo": -0.4, "hi": 0.4, "metric": {**metric, "scale": [1.6, 1, 1]}},
        {"lo": 2.0, "hi": None, "metric": {**metric, "radii": {"random": [0.6, 1.4]}, "seed": 1}}]}
    params = {"layout": {"kind": "lattice", "lattice": "bcc", "cell_size": 0.6, "origin": [0.3, 0.3, 0.3]},
              "field": field, "exclusion": "same_metric", "skin": False}
    events = []
    run({"job": "b", "kind": "infill", "params": params, "inputs": {"domain": str(folder / "domain.npz")},
         "out_dir": str(folder / "out")}, events.append, threading.Event(), JOB_KINDS)
    assert events[-1]["event"] == "result", events[-1]
    with np.load(events[-1]["files"]["infill"]) as infill:
        return {key: infill[key] for key in infill.files}


def test_the_graded_beam_infill_is_consistently_wound(graded_beam):
    assert len(graded_beam["triangles"]) > 1000 and flipped_edges(graded_beam["triangles"]) == 0


def test_written_files_are_consistently_wound(tmp_path):
    vertices, outward = outward_sphere(24, 5)
    scrambled = outward.copy()
    scrambled[::3] = scrambled[::3, ::-1]
    labels = np.arange(len(outward)) % 4
    for suffix in (".obj", ".ply", ".stl"):
        path = tmp_path / f"sphere{suffix}"
        write_mesh(path, vertices, scrambled, labels)
        got = read_mesh(path, return_labels=suffix != ".stl")
        triangles = got[1]
        assert flipped_edges(triangles) == 0 and signed_volume(got[0], triangles) > 0
        if suffix != ".stl":
            np.testing.assert_array_equal(got[2], labels)
