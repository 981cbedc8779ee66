"""Mesh files: round trips through OBJ, PLY and STL, labels, foreign files."""

from pathlib import Path

import meshio
import numpy as np
import pytest

from starvoronoi import Domain
from starvoronoi.geometry.shapes import holed_box_domain, l_shape_domain
from starvoronoi.io import read_mesh, write_mesh

SAMPLE_MESHES = Path(__file__).resolve().parents[1] / "sample_files" / "meshes"


@pytest.fixture
def mesh(rng):
    """An irregular closed mesh with random labels and full-precision coordinates."""
    domain = holed_box_domain(size=0.7)
    vertices = domain.vertices + 1e-3 * rng.normal(size=domain.vertices.shape)
    labels = rng.integers(-3, 50, size=len(domain.faces))
    return vertices, domain.faces, labels


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_round_trip_with_labels_is_exact(tmp_path, mesh, suffix):
    vertices, triangles, labels = mesh
    path = tmp_path / f"mesh{suffix}"
    write_mesh(path, vertices, triangles, labels)
    read_vertices, read_triangles, read_labels = read_mesh(path, return_labels=True)
    np.testing.assert_array_equal(read_vertices, vertices)
    np.testing.assert_array_equal(read_triangles, triangles)
    np.testing.assert_array_equal(read_labels, labels)
    assert read_vertices.dtype == np.float64 and read_triangles.dtype == np.int64


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_round_trip_without_labels(tmp_path, mesh, suffix):
    vertices, triangles, _ = mesh
    path = tmp_path / f"mesh{suffix}"
    write_mesh(path, vertices, triangles)
    read_vertices, read_triangles, read_labels = read_mesh(path, return_labels=True)
    assert read_labels is None
    # STL stores single precision and each triangle's corners separately.
    atol = 1e-6 if suffix == ".stl" else 0.0
    np.testing.assert_allclose(read_vertices[read_triangles], vertices[triangles], atol=atol)
    assert len(read_vertices) == len(vertices)  # corners shared again on reading
    assert read_mesh(path)[1].shape == triangles.shape


def test_stl_ignores_labels(tmp_path, mesh):
    vertices, triangles, labels = mesh
    write_mesh(tmp_path / "mesh.stl", vertices, triangles, labels)
    assert read_mesh(tmp_path / "mesh.stl", return_labels=True)[2] is None


def test_obj_has_one_group_per_label(tmp_path, mesh):
    vertices, triangles, labels = mesh
    write_mesh(tmp_path / "mesh.obj", vertices, triangles, labels)
    groups = {line.split()[1] for line in (tmp_path / "mesh.obj").read_text().splitlines() if line.startswith("g ")}
    assert groups == {f"cell_{k}" for k in np.unique(labels)}


def test_ply_labels_are_a_face_property(tmp_path, mesh):
    vertices, triangles, labels = mesh
    write_mesh(tmp_path / "mesh.ply", vertices, triangles, labels)
    header = (tmp_path / "mesh.ply").read_bytes().split(b"end_header")[0].decode()
    assert "property int cell" in header.splitlines()


def test_reads_foreign_obj_with_quads_texture_indices_and_negative_indices(tmp_path):
    (tmp_path / "quad.obj").write_text(
        "# a unit square and a triangle\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\n"
        "f 1/1 2/1 3/1 4/1\n"
        "f -4//1 -3//1 -1//1\n"
    )
    vertices, triangles, labels = read_mesh(tmp_path / "quad.obj", return_labels=True)
    assert vertices.shape == (4, 3)
    np.testing.assert_array_equal(triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 3]])
    assert labels is None


def test_reads_meshio_ply_with_mixed_polygons(tmp_path):
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    cells = [("quad", np.array([[0, 1, 2, 3]], dtype=np.int32)), ("triangle", np.array([[0, 1, 4]], dtype=np.int32))]
    for binary in (False, True):
        path = tmp_path / f"mixed_{binary}.ply"
        meshio.write(str(path), meshio.Mesh(points, cells), binary=binary)
        vertices, triangles = read_mesh(path)
        np.testing.assert_array_equal(vertices, points)
        np.testing.assert_array_equal(triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])


def test_rejects_unknown_suffix_and_bad_labels(tmp_path, mesh):
    vertices, triangles, labels = mesh
    with pytest.raises(ValueError, match="unsupported mesh file suffix '.vtk'"):
        write_mesh(tmp_path / "mesh.vtk", vertices, triangles)
    with pytest.raises(ValueError, match="unsupported mesh file suffix"):
        read_mesh(tmp_path / "mesh.off")
    with pytest.raises(ValueError, match="cell_labels must be"):
        write_mesh(tmp_path / "mesh.ply", vertices, triangles, labels[:-1])
    with pytest.raises(ValueError, match="cell_labels must be"):
        write_mesh(tmp_path / "mesh.ply", vertices, triangles, labels.astype(float))
    with pytest.raises(ValueError, match="out of range"):
        write_mesh(tmp_path / "mesh.obj", vertices, triangles + len(vertices))


@pytest.mark.parametrize("name, build", [("l_shape.obj", l_shape_domain), ("holed_box.obj", holed_box_domain)])
def test_sample_meshes_are_the_library_domains(name, build):
    vertices, triangles = read_mesh(SAMPLE_MESHES / name)
    domain = Domain(vertices, triangles)
    expected = build()
    np.testing.assert_allclose(domain.volume, expected.volume, rtol=1e-14)
    np.testing.assert_array_equal(domain.vertices, expected.vertices)
    np.testing.assert_array_equal(domain.faces, expected.faces)
