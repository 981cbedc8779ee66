"""The add-on's Shell / Struts choice (issue 24) in headless Blender: strut cells and infills are the
backend's strut solids, their stretch test moves the solid with the frame model's struts, and the
shell-only operators refuse them by name."""

import addon_support  # noqa: F401  (before bpy)
import numpy as np
import pytest

bpy = addon_support.import_bpy()

import starvoronoi as sv  # noqa: E402
from starvoronoi import grading  # noqa: E402
from starvoronoi.solid.mesh import closedness_defects  # noqa: E402
from test_addon_operators import addon, add_cube, domain_of, mesh_arrays, scene  # noqa: E402,F401


def strut_cell(scene, tiles=2, radius=4.0):
    cell = scene.starvoronoi.cell
    cell.lattice, cell.tiles, cell.structure, cell.strut_radius = "bcc", tiles, "struts", radius
    cell.metric.shape = "octahedron"
    assert bpy.ops.starvoronoi.unit_cell() == {"FINISHED"}
    network = sv.UnitCell.bcc(sv.Metric.octahedron(), 0.01).strut_network()
    return bpy.context.active_object, network


def test_strut_cell_is_the_backends_strut_solid(scene):
    obj, network = strut_cell(scene)
    expected = network.solid(0.04 * 0.01, k=2)
    vertices, triangles = mesh_arrays(obj)
    np.testing.assert_allclose(vertices, expected.vertices, atol=1e-9)
    np.testing.assert_array_equal(triangles, expected.triangles)
    assert not any(closedness_defects(triangles.astype(np.int64)).values())
    assert obj.name.startswith("SV struts") and '"structure": "struts"' in obj["starvoronoi_structure"]


def test_strut_stretch_test_follows_the_frame(scene):
    obj, network = strut_cell(scene, tiles=1)
    mechanics = scene.starvoronoi.mechanics
    mechanics.direction, mechanics.max_strain, mechanics.steps = (1.0, 0.0, 0.0), 0.1, 2
    mechanics.material.poisson_ratio = 0.3
    assert bpy.ops.starvoronoi.stretch_test() == {"FINISHED"}
    keys = obj.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", "strain 0.05", "strain 0.1"]
    rest, _ = mesh_arrays(obj)
    co = np.empty(rest.size, dtype=np.float32)
    keys[2].data.foreach_get("co", co)
    co = co.reshape(-1, 3)
    # the frame's own equilibrium at 10 %: each node of the solid's struts is where the frame puts it
    material = sv.Material(mechanics.material.youngs_modulus, 0.3)
    result = sv.FrameHomogenization(network, material, radius=4e-4).stretch([1.0, 0.0, 0.0], 0.1)
    assert np.ptp(co[:, 0]) == pytest.approx(1.1 * np.ptp(rest[:, 0]), rel=2e-3)
    # the solid's vertices at a node (its ball) move with that node: within the chord's share of the
    # struts' non-affine motion (t < 0.13 of up to 2.6e-4 m here), while the frame's nodes are up to
    # 1.3e-4 m off the affine map
    affine_miss = 0.0
    checked = 0
    for v in np.flatnonzero(network.periodic_source == np.arange(len(network.nodes))):
        offset = rest - network.nodes[v]
        at_node = np.linalg.norm(offset, axis=1) < 1.15 * 4e-4
        moved = co[at_node] - offset[at_node] @ result.F.T
        np.testing.assert_allclose(moved, np.broadcast_to(result.x[v], moved.shape), atol=4e-5)
        affine_miss = max(affine_miss, np.linalg.norm(result.x[v] - result.F @ network.nodes[v]))
        checked += np.count_nonzero(at_node)
    assert checked > 100 and affine_miss > 1e-4


def test_shell_only_operators_refuse_strut_cells_by_name(scene):
    strut_cell(scene, tiles=1)
    with pytest.raises(RuntimeError, match="runs on shell cells"):
        bpy.ops.starvoronoi.stiffness_profile()
    with pytest.raises(RuntimeError, match="runs on shell cells"):
        bpy.ops.starvoronoi.make_printable()


def test_strut_infill_of_the_active_mesh(scene):
    cube = add_cube(location=(0.0, 0.0, 0.0), size=1.0)
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.lattice, infill.cell_size = "BOUNDED", "lattice", "bcc", 0.5
    infill.metric.shape = "octahedron"
    infill.structure, infill.strut_radius = "struts", 0.02
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    obj = bpy.context.active_object
    vertices, triangles = mesh_arrays(obj)
    domain = domain_of(cube)
    layout = grading.lattice_layout(domain, "bcc", cell_size=0.5, origin=(0.25, 0.25, 0.25))
    expected = grading.graded_infill(domain, layout, sv.Metric.octahedron(), exclusion="none").struts().solid(0.02)
    assert len(triangles) == len(expected.triangles)
    np.testing.assert_allclose(np.sort(vertices, axis=0), np.sort(expected.vertices, axis=0), atol=1e-6)
    assert not any(closedness_defects(triangles.astype(np.int64)).values())
