"""Infills of the meshes people bring: Blender's primitives (made by ``bpy``, triangulated, float32), an object
with unapplied mirroring and rotation, a float32 STL round trip and a cube with many coplanar faces.

Their flat quads are coplanar only to float32 rounding, and every vertex of a quad mesh lies on four or
more of them; ``Domain`` must make them exactly flat and the diagram's cells must pass every oracle of
``naive.check_diagram`` (closed, oriented cells; volumes summing to the part; equidistant interfaces;
nearest-site labels), not only come without a warning.
"""

import os
import sys
import warnings

import addon_support  # noqa: F401  (before bpy: a scratch Blender user folder)
import bpy
import bmesh  # after bpy, which provides it
import numpy as np
import pytest

import starvoronoi as sv
from addon.meshdata import world_triangles
from starvoronoi import grading
from starvoronoi.io import read_mesh, write_mesh

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402


def blender_part(add, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), bevel=None,
                 cuts=0, subdivision=0, **options):
    """``(vertices, triangles)`` of a new Blender primitive as the add-on reads it: float32 local
    coordinates, triangulated, then moved by the object's unapplied transform (``addon.meshdata``)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    add(**options)
    obj = bpy.context.active_object
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale  # left unapplied
    if cuts:
        bm = bmesh.new()
        bm.from_mesh(obj.data)
        bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=cuts, use_grid_fill=True)
        bm.to_mesh(obj.data)
        bm.free()
    if bevel is not None:
        modifier = obj.modifiers.new("bevel", "BEVEL")
        modifier.width, modifier.segments = bevel
    if subdivision:
        modifier = obj.modifiers.new("subdivision", "SUBSURF")
        modifier.levels = modifier.render_levels = subdivision
    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    mesh.calc_loop_triangles()
    vertices = np.empty(3 * len(mesh.vertices), dtype=np.float32)
    mesh.vertices.foreach_get("co", vertices)
    triangles = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    matrix = np.array(obj.matrix_world)
    obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh_clear()
    return world_triangles(vertices.reshape(-1, 3), triangles.reshape(-1, 3), matrix)


def mesh_volume(vertices, triangles):
    """Enclosed volume of a closed outward mesh, by the divergence theorem (independent of ``Domain``)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    centre = vertices.mean(axis=0)
    return float(np.einsum("ij,ij->i", a - centre, np.cross(b - centre, c - centre)).sum() / 6.0)


def check_infill(vertices, triangles, cell_size, kind="bcc", seed=None):
    """The part's lattice (or seeded random) infill passes every oracle, and its cells fill the part as read."""
    domain = sv.Domain(vertices, triangles)
    size = np.linalg.norm(domain.bounds[1] - domain.bounds[0])
    assert np.abs(domain.vertices - vertices).max() <= 2e-6 * size  # flattening moves within the tolerance
    corners = domain.vertices[domain.faces]
    residual = np.einsum("fd,fkd->fk", domain.plane_normals[domain.face_plane], corners) \
        + domain.plane_offsets[domain.face_plane][:, None]
    assert np.abs(residual).max() < 1e-13 * size  # every triangle exactly on its plane
    if seed is None:
        layout = grading.lattice_layout(domain, kind, cell_size=cell_size)
    else:
        layout = grading.random_layout(domain, int(domain.volume / cell_size**3), seed=seed)
    metric = sv.Metric.icosahedron().with_radii(np.full(12, 0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        infill = grading.graded_infill(domain, layout, metric, exclusion="none")
    stats = naive.check_diagram(infill.diagram, layout.sites, metric, domain, n_winding_points=200)
    assert sum(stats["volumes"]) == pytest.approx(mesh_volume(vertices, triangles), rel=1e-6)
    return domain, layout


def test_blenders_torus_is_made_exactly_flat_and_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_torus_add, major_segments=12, minor_segments=6)
    # 12 x 6 quads, of which the two flat rings (top, bottom) are one plane each: 48 + 2 planes
    assert len(sv.Domain(vertices, triangles, coplanar_tolerance=0).plane_offsets) > 50
    domain, layout = check_infill(vertices, triangles, 0.3)
    assert len(domain.plane_offsets) == 50 and len(layout.sites) > 50


def test_a_uv_sphere_is_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_uv_sphere_add, segments=16, ring_count=8)
    domain, _ = check_infill(vertices, triangles, 0.45, seed=1)
    assert len(domain.plane_offsets) == 16 * 8  # each quad one plane (16 x 6 quads, 2 x 16 pole triangles)


def test_a_cylinder_is_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_cylinder_add, vertices=16)
    domain, _ = check_infill(vertices, triangles, 0.5)
    assert len(domain.plane_offsets) == 18


def test_a_bevelled_subdivided_cube_is_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_cube_add, bevel=(0.2, 2), cuts=1)
    check_infill(vertices, triangles, 0.5)


@pytest.mark.parametrize("levels", [1, 2, pytest.param(3, marks=pytest.mark.slow)])
def test_a_cube_smoothed_by_subdivision_surface_is_filled_right(levels):
    # no two triangles coplanar, those of one quad 1e-4 apart; float32 puts vertices on the cube's diagonal
    # mirror planes (y = -z, ...), where the centred lattice has bisectors, 3e-8 off them (issue 19: 54 open
    # cell edges at level 2, 50 at level 3)
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_cube_add, subdivision=levels)
    assert len(triangles) == 12 * 4**levels
    domain, _ = check_infill(vertices, triangles, 0.5)
    assert len(domain.plane_offsets) == len(triangles)


def test_a_smoothed_uv_sphere_is_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_uv_sphere_add, segments=8, ring_count=4,
                                       subdivision=1)
    check_infill(vertices, triangles, 0.5)


def test_a_mirrored_rotated_torus_with_its_transform_unapplied_is_filled_right():
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_torus_add, major_segments=12, minor_segments=6,
                                       location=(3.0, -1.0, 0.5), rotation=(0.4, -0.3, 1.1),
                                       scale=(-1.2, 1.0, 0.9))
    check_infill(vertices, triangles, 0.35, kind="fcc")


def test_a_float32_stl_of_a_rotated_part_with_many_coplanar_faces_is_filled_right(tmp_path):
    # a cube cut 3 times along every edge: 16 coplanar triangles per side, rotated, stored as STL (float32)
    vertices, triangles = blender_part(bpy.ops.mesh.primitive_cube_add, cuts=3, rotation=(0.3, 0.7, -0.2),
                                       scale=(1.0, 0.6, 0.8))
    write_mesh(tmp_path / "part.stl", vertices, triangles)
    stl_vertices, stl_triangles = read_mesh(tmp_path / "part.stl")[:2]
    assert np.array_equal(stl_vertices, stl_vertices.astype(np.float32))  # float32, as CAD writes it
    domain, _ = check_infill(stl_vertices, stl_triangles, 0.45)
    assert len(domain.plane_offsets) == 6


def test_an_infill_whose_diagram_has_defects_is_refused(monkeypatch):
    # whatever the cause, a diagram that warns of defects never becomes an infill (a file, a Blender object)
    def broken_voronoi(sites, metrics, domain):
        warnings.warn(sv.DiagramDefectWarning("the diagram has 6 open cell edge(s)"))
        raise AssertionError("not reached: the warning is an error in graded_infill")

    monkeypatch.setattr(grading.infill, "voronoi", broken_voronoi)
    box = sv.Box([0, 0, 0], [1, 1, 1])
    with pytest.raises(sv.DiagramDefectError, match="6 open cell edge"):
        grading.graded_infill(box, [[0.3, 0.4, 0.5], [0.7, 0.6, 0.5]], sv.Metric.octahedron())
    assert issubclass(sv.DiagramDefectError, ValueError)  # what the CLI and the job protocol report
