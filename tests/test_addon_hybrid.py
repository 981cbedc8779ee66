"""The add-on's Hybrid structure (issue 24) in headless Blender: a hybrid cell is the backend's shell with the
strut solid on it, its stretch test is :class:`HybridHomogenization`'s, a hybrid infill is the walls then the
strut solid of their edges, and the shell-only operators and a refined hybrid are refused by name."""

import addon_support  # noqa: F401  (before bpy)
import numpy as np
import pytest

bpy = addon_support.import_bpy()

import starvoronoi as sv  # noqa: E402
from starvoronoi import grading, specs  # noqa: E402
from starvoronoi.periodic.tiling import tiling  # noqa: E402
from test_addon_operators import add_cube, addon, domain_of, mesh_arrays, scene  # noqa: E402,F401


def hybrid_cell(scene, tiles=1, radius=4.0):
    cell = scene.starvoronoi.cell
    cell.lattice, cell.tiles, cell.structure, cell.strut_radius = "bcc", tiles, "hybrid", radius
    cell.metric.shape = "octahedron"
    assert bpy.ops.starvoronoi.unit_cell() == {"FINISHED"}
    unit = sv.UnitCell.bcc(sv.Metric.octahedron(), 0.01)
    return bpy.context.active_object, unit.shell_mesh(exclude_self=True), unit.strut_network(exclude_self=True)


def test_hybrid_cell_is_the_shell_and_the_strut_solid(scene):
    obj, shell, network = hybrid_cell(scene, tiles=2)
    walls, wall_triangles = tiling(shell, 2)[:2]
    struts = network.solid(0.04 * 0.01, k=2)
    vertices, triangles = mesh_arrays(obj)
    np.testing.assert_allclose(vertices, np.vstack([walls, struts.vertices]), atol=1e-9)
    np.testing.assert_array_equal(triangles, np.vstack([wall_triangles, struts.triangles + len(walls)]))
    assert obj.name.startswith("SV hybrid") and '"structure": "hybrid"' in obj["starvoronoi_structure"]


def test_hybrid_stretch_test_is_the_hybrid_homogenizations(scene):
    obj, shell, network = hybrid_cell(scene)
    mechanics = scene.starvoronoi.mechanics
    mechanics.direction, mechanics.max_strain, mechanics.steps = (1.0, 0.0, 0.0), 0.1, 2
    mechanics.material.poisson_ratio = 0.3
    assert bpy.ops.starvoronoi.stretch_test() == {"FINISHED"}
    keys = obj.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", "strain 0.05", "strain 0.1"]
    co = np.empty(3 * len(obj.data.vertices), dtype=np.float32)
    keys[2].data.foreach_get("co", co)
    material = specs.material_from_spec(mechanics.material.spec())
    simulation = sv.HybridHomogenization(shell, network, material, radius=4e-4)
    result = simulation.stretch([1.0, 0.0, 0.0], 0.1, initial=simulation.stretch([1.0, 0.0, 0.0], 0.05).dofs)
    # the walls' vertices (first in the mesh) are the hybrid equilibrium's (single precision in Blender)
    rest, _, sources, shifts, _, _ = tiling(shell, 1)
    walls = co.reshape(-1, 3)[:len(rest)]
    np.testing.assert_allclose(walls, result.x[sources] + shell.size * shifts @ result.F.T, atol=1e-8)
    assert np.max(np.linalg.norm(result.x - shell.vertices @ result.F.T, axis=1)) > 1e-5  # not affine


def test_shell_only_operators_and_refinement_refuse_hybrids_by_name(scene):
    hybrid_cell(scene)
    with pytest.raises(RuntimeError, match="is a hybrid"):
        bpy.ops.starvoronoi.stiffness_profile()
    with pytest.raises(RuntimeError, match="is a hybrid"):
        bpy.ops.starvoronoi.make_printable()
    scene.starvoronoi.cell.refine = True
    with pytest.raises(RuntimeError, match="walls are not refined.*turn Refine off"):
        bpy.ops.starvoronoi.unit_cell()


def test_hybrid_infill_of_the_active_mesh_is_its_walls_then_its_struts(scene):
    cube = add_cube(location=(0.0, 0.0, 0.0), size=1.0)
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.lattice, infill.cell_size = "BOUNDED", "lattice", "bcc", 0.5
    infill.metric.shape = "octahedron"
    infill.structure, infill.strut_radius = "hybrid", 0.02
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    obj = bpy.context.active_object
    vertices, triangles = mesh_arrays(obj)
    domain = domain_of(cube)
    layout = grading.lattice_layout(domain, "bcc", cell_size=0.5, origin=(0.25, 0.25, 0.25))
    result = grading.graded_infill(domain, layout, sv.Metric.octahedron(), exclusion="none")
    walls, struts = result.shell(skin=True), result.struts().solid(0.02, skin=False)
    assert len(triangles) == len(walls.triangles) + len(struts.triangles)
    np.testing.assert_allclose(vertices[len(walls.vertices):], struts.vertices, atol=1e-6)
    assert '"structure": "hybrid"' in obj["starvoronoi_structure"]
    with pytest.raises(RuntimeError, match="is a hybrid infill"):
        bpy.ops.starvoronoi.make_printable()
