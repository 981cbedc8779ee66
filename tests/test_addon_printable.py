"""``bpy.ops.starvoronoi.make_printable`` in headless Blender: a unit cell's tiling becomes a new closed
manifold object beside it, the same solid as the backend's, with its report for the panel."""

import addon_support  # noqa: F401  (before bpy: scratch user folder, repository on sys.path)
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon.scene_objects import printable_report_of  # noqa: E402
from starvoronoi.solid.mesh import signed_volume  # noqa: E402
from test_addon_operators import add_cube, addon, build_cell, domain_of, mesh_arrays, scene  # noqa: E402,F401


def test_make_printable_adds_the_backends_solid_beside_the_cell(scene):
    import bmesh

    cell, shell = build_cell(scene, tiles=2)
    before = mesh_arrays(cell)
    scene.starvoronoi.mechanics.material.thickness = 4e-4
    assert bpy.ops.starvoronoi.make_printable() == {"FINISHED"}
    solid = bpy.context.active_object
    assert solid is not cell and solid.name.endswith("printable")
    expected = shell.solid(4e-4, k=2)
    vertices, triangles = mesh_arrays(solid)
    assert len(triangles) == len(expected.triangles)
    assert signed_volume(vertices.astype(float), triangles) == pytest.approx(expected.volume, rel=1e-5)
    bm = bmesh.new()
    try:  # Blender's own check, independent of the backend's: every edge manifold and consistently wound
        bm.from_mesh(solid.data)
        assert all(edge.is_manifold and edge.is_contiguous for edge in bm.edges)
    finally:
        bm.free()
    assert solid.location.x > cell.location.x  # beside the cell, not on it
    report = printable_report_of(solid)
    assert report["bodies"] == 1 and "relative density" in report["message"]
    assert all(np.array_equal(a, b) for a, b in zip(before, mesh_arrays(cell)))  # the cell is untouched


def test_make_printable_joins_an_infill_and_its_parts_skin_into_one_body(scene):
    import bmesh

    import starvoronoi as sv
    from starvoronoi import grading

    cube = add_cube(location=(1.0, 2.0, 3.0))
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.count, infill.seed = "BOUNDED", "random", 8, 1
    infill.metric.shape = "octahedron"
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    baked = bpy.context.active_object
    assert bpy.ops.starvoronoi.make_printable(thickness=0.05) == {"FINISHED"}
    solid = bpy.context.active_object
    assert solid not in (baked, cube) and solid.name == f"{baked.name} printable"
    # the backend's own infill solid (skin from the diagram's boundary triangles, not the part's faces)
    domain = domain_of(cube)
    expected = grading.graded_infill(domain, grading.random_layout(domain, 8, 1).sites, sv.Metric.octahedron(),
                                     exclusion="none").solid(0.05)
    vertices, triangles = mesh_arrays(solid)
    assert signed_volume(vertices.astype(float), triangles) == pytest.approx(expected.volume, rel=1e-5)
    bm = bmesh.new()
    try:
        bm.from_mesh(solid.data)
        assert all(edge.is_manifold and edge.is_contiguous for edge in bm.edges)
    finally:
        bm.free()
    world = vertices.astype(float) + np.array(solid.matrix_world.translation)
    assert world[:, 0].min() > 2.0 and np.allclose(world[:, 1:].min(axis=0), [1.0, 2.0], atol=1e-5)  # beside
    report = printable_report_of(solid)
    assert report["bodies"] == 1 and report["thinnest_wall"] == pytest.approx(0.05, rel=1e-4)


def test_make_printable_needs_a_unit_cell(scene):
    bpy.ops.mesh.primitive_cube_add()
    with pytest.raises(RuntimeError, match="unit cell"):
        bpy.ops.starvoronoi.make_printable()
