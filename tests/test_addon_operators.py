"""The add-on in headless Blender (the bpy module): registration, every operator on a sample scene."""

import threading
import time
import warnings

import addon_support  # noqa: F401  (before bpy: scratch user folder, repository on sys.path)
import numpy as np
import pytest

bpy = addon_support.import_bpy()
import addon_utils  # noqa: E402

import starvoronoi as sv  # noqa: E402
from starvoronoi import grading  # noqa: E402
from starvoronoi.mechanics import sphere_directions  # noqa: E402

ADDON = addon_support.ADDON


@pytest.fixture(scope="module")
def addon():
    module = addon_utils.enable(ADDON, default_set=True, handle_error=None)
    assert module is not None
    yield module
    addon_utils.disable(ADDON, default_set=True)


@pytest.fixture
def scene(addon):
    """A fresh scene with the add-on's default settings; its objects are removed afterwards."""
    previous = bpy.context.window.scene
    scene = bpy.data.scenes.new("starvoronoi test")
    bpy.context.window.scene = scene
    prefs = bpy.context.preferences.addons[ADDON].preferences
    prefs.python_path, prefs.backend_path, prefs.in_process = "", "", "AUTO"
    yield scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    bpy.context.window.scene = previous
    bpy.data.scenes.remove(scene)
    for mesh in [m for m in bpy.data.meshes if m.users == 0]:
        bpy.data.meshes.remove(mesh)


def prefs():
    return bpy.context.preferences.addons[ADDON].preferences


def mesh_arrays(obj):
    mesh = obj.data
    vertices = np.empty(3 * len(mesh.vertices), dtype=np.float32)
    mesh.vertices.foreach_get("co", vertices)
    loops = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    sizes = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_total", sizes)
    assert np.all(sizes == 3)
    return vertices.reshape(-1, 3), loops.reshape(-1, 3)


def flipped_edges(obj):
    """Blender's own count (an oracle independent of the backend's): manifold edges whose two faces
    traverse them the same way."""
    import bmesh

    bm = bmesh.new()
    try:
        bm.from_mesh(obj.data)
        return sum(1 for edge in bm.edges if edge.is_manifold and not edge.is_contiguous)
    finally:
        bm.free()


def same_up_to_winding(got, expected):
    """Each triangle of ``got`` is the one of ``expected`` or its reversal, in the same order."""
    reversed_ = expected[:, ::-1]
    return bool(np.all(np.all(got == expected, axis=1) | np.all(got == reversed_, axis=1)))


def smooth_faces(obj):
    smooth = np.empty(len(obj.data.polygons), dtype=bool)
    obj.data.polygons.foreach_get("use_smooth", smooth)
    return int(smooth.sum())


def attribute(obj, name):
    data = obj.data.attributes[name].data
    values = np.empty(len(data), dtype=np.int32 if obj.data.attributes[name].data_type == "INT" else np.float32)
    data.foreach_get("value", values)
    return values


def icosahedron_cell_settings(scene, tiles=2):
    cell = scene.starvoronoi.cell
    cell.lattice, cell.tiles = "bcc", tiles
    cell.metric.rotation = (0.3, 0.2, 0.1)
    cell.metric.scale = (1.25, 1.0, 1.0)
    base = sv.Metric.icosahedron()
    metric = base.with_radii(np.linalg.norm(base.directions * [1.25, 1.0, 1.0], axis=1)).rotated([0.3, 0.2, 0.1])
    return sv.UnitCell.bcc(metric, 0.01).shell_mesh(exclude_self=True)


def build_cell(scene, tiles=2):
    shell = icosahedron_cell_settings(scene, tiles)
    assert bpy.ops.starvoronoi.unit_cell() == {"FINISHED"}
    return bpy.context.active_object, shell


# ------------------------------------------------------------------ registration


def test_register_and_unregister_cleanly_twice(addon):
    names = ("STARVORONOI_OT_unit_cell", "STARVORONOI_OT_optimize", "STARVORONOI_PT_main", "STARVORONOI_PT_mechanics")
    for _ in range(2):
        addon_utils.disable(ADDON, default_set=True)
        assert not any(hasattr(bpy.types, name) for name in names)
        assert not hasattr(bpy.types.Scene, "starvoronoi") and not hasattr(bpy.types.Object, "starvoronoi_control")
        assert bpy.context.preferences.addons.get(ADDON) is None
        addon_utils.enable(ADDON, default_set=True, handle_error=None)
        assert all(hasattr(bpy.types, name) for name in names)
        assert bpy.context.scene.starvoronoi.cell.tiles == 2
        assert bpy.context.preferences.addons[ADDON].preferences.in_process == "AUTO"
    assert set(dir(bpy.ops.starvoronoi)) >= {"unit_cell", "infill", "stretch_test", "stiffness_profile", "optimize",
                                             "cancel_job", "add_control_point"}


# ------------------------------------------------------------------ unit cell


@pytest.mark.parametrize("where", ["AUTO", "NEVER"])
def test_unit_cell_operator_matches_the_backend(scene, where, monkeypatch):
    from addon import client, preferences

    prefs().in_process = where
    started = []
    start = preferences.start_job
    monkeypatch.setattr(preferences, "start_job", lambda *a, **k: started.append(start(*a, **k)) or started[-1])
    obj, shell = build_cell(scene, tiles=2)
    assert isinstance(started[0], client.ThreadJob if where == "AUTO" else client.ProcessJob)
    vertices, triangles = shell.tiled(2)
    got_vertices, got_triangles = mesh_arrays(obj)
    assert got_vertices.shape == vertices.shape and got_triangles.shape == triangles.shape
    np.testing.assert_allclose(got_vertices, vertices, atol=1e-9)
    assert same_up_to_winding(got_triangles, triangles)
    np.testing.assert_array_equal(attribute(obj, "sv_site"), np.tile(shell.face_sites.min(axis=1), 8))
    colors = obj.data.color_attributes["sv_color"]
    assert colors.domain == "CORNER" and len(colors.data) == 3 * len(triangles)
    assert obj.data.materials[0].name == "starvoronoi colours"
    assert tuple(obj.scale) == pytest.approx((1.0,) * 3)  # real size: a 1 cm cell is 1 cm
    spec = obj["starvoronoi_cell"]
    assert '"lattice": "bcc"' in spec and '"size": 0.01' in spec and obj["starvoronoi_tiles"] == 2


def test_the_default_cell_is_flat_consistently_wound_and_coloured_by_cell(scene):
    # the defaults of the Unit cell panel: a BCC cell of regular icosahedra, 2x2x2
    assert bpy.ops.starvoronoi.unit_cell() == {"FINISHED"}
    obj = bpy.context.active_object
    assert len(obj.data.polygons) > 1000
    assert flipped_edges(obj) == 0 and smooth_faces(obj) == 0  # (108 flipped and all smooth before)
    # every wall of a BCC cell separates site 0 from site 1: by site one colour, by cell many
    assert len(np.unique(attribute(obj, "sv_site"))) == 1
    colors = np.empty(4 * len(obj.data.color_attributes["sv_color"].data), dtype=np.float32)
    obj.data.color_attributes["sv_color"].data.foreach_get("color", colors)
    assert len(np.unique(colors.reshape(-1, 4), axis=0)) >= 8
    assert len(np.unique(attribute(obj, "sv_cell"))) >= 8


def test_replace_puts_the_new_mesh_into_the_active_cell(scene):
    obj, shell = build_cell(scene, tiles=1)
    assert len(obj.data.polygons) == len(shell.triangles)
    scene.starvoronoi.cell.tiles = 2
    assert bpy.ops.starvoronoi.unit_cell(replace=True) == {"FINISHED"}
    assert bpy.context.active_object == obj and len(scene.objects) == 1
    assert obj["starvoronoi_tiles"] == 2 and len(obj.data.polygons) == 8 * len(shell.triangles)


# ------------------------------------------------------------------ mechanics


def test_stretch_test_adds_keyframed_shape_keys(scene):
    obj, shell = build_cell(scene, tiles=2)
    mechanics = scene.starvoronoi.mechanics
    mechanics.direction, mechanics.max_strain, mechanics.steps, mechanics.frame_step = (1.0, 0.0, 0.0), 0.06, 3, 4
    scene.frame_start = 1
    assert bpy.ops.starvoronoi.stretch_test() == {"FINISHED"}
    keys = obj.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", "strain 0.02", "strain 0.04", "strain 0.06"]
    # the first step against the solver, mapped onto the block: x[source] + F a shift
    result = sv.Homogenization(shell, sv.Material()).stretch([1.0, 0.0, 0.0], 0.02)
    rest, _, sources = shell.tiled(2, return_sources=True)
    shifts = np.rint((rest - shell.vertices[sources]) / shell.size)
    expected = result.x[sources] + shell.size * shifts @ result.F.T
    co = np.empty(3 * len(rest), dtype=np.float32)
    keys[1].data.foreach_get("co", co)
    np.testing.assert_allclose(co.reshape(-1, 3), expected, atol=1e-8)
    # one F-curve per key, a keyframe per step frame, linear: halfway between steps blends two keys
    from addon.scene_objects import action_fcurves

    curves = {fc.data_path: fc for fc in action_fcurves(obj.data.shape_keys.animation_data.action)}
    assert len(curves) == 3 and scene.frame_end == 13
    for i, name in enumerate(["strain 0.02", "strain 0.04", "strain 0.06"]):
        curve = curves[f'key_blocks["{name}"].value']
        assert [p.co[0] for p in curve.keyframe_points] == [1, 5, 9, 13]
        assert all(p.interpolation == "LINEAR" for p in curve.keyframe_points)
        assert curve.evaluate(5 + 4 * i) == pytest.approx(1.0)
    assert curves['key_blocks["strain 0.02"].value'].evaluate(7) == pytest.approx(0.5)
    assert curves['key_blocks["strain 0.04"].value'].evaluate(7) == pytest.approx(0.5)


def test_stretch_test_after_applying_a_scale(scene):
    # a cell scaled by 100 and the scale applied (the mesh then is in centimetres as metres): the shape keys
    # follow the scaled mesh
    obj, shell = build_cell(scene, tiles=1)
    obj.scale = (100.0, 100.0, 100.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    mechanics = scene.starvoronoi.mechanics
    mechanics.direction, mechanics.max_strain, mechanics.steps = (1.0, 0.0, 0.0), 0.02, 1
    assert bpy.ops.starvoronoi.stretch_test() == {"FINISHED"}
    result = sv.Homogenization(shell, sv.Material()).stretch([1.0, 0.0, 0.0], 0.02)
    rest, _, sources = shell.tiled(1, return_sources=True)
    shifts = np.rint((rest - shell.vertices[sources]) / shell.size)
    expected = 100.0 * (result.x[sources] + shell.size * shifts @ result.F.T)
    co = np.empty(3 * len(rest), dtype=np.float32)
    obj.data.shape_keys.key_blocks[1].data.foreach_get("co", co)
    np.testing.assert_allclose(co.reshape(-1, 3), expected, atol=1e-6)


def test_stretch_test_refuses_a_changed_mesh_and_a_plain_object(scene):
    obj, _ = build_cell(scene, tiles=1)
    obj.data.vertices[0].co.x += 1e-3  # moved, not scaled
    with pytest.raises(RuntimeError, match="moved since the cell was built"):
        bpy.ops.starvoronoi.stretch_test()
    obj.data.vertices.add(1)
    with pytest.raises(RuntimeError, match="vertices"):
        bpy.ops.starvoronoi.stretch_test()
    assert obj.data.shape_keys is None
    bpy.ops.mesh.primitive_cube_add()
    assert not bpy.ops.starvoronoi.stiffness_profile.poll()
    with pytest.raises(RuntimeError, match="unit cell the active object"):  # the poll's message
        bpy.ops.starvoronoi.stiffness_profile()


def test_stiffness_profile_mesh(scene):
    obj, shell = build_cell(scene, tiles=1)
    mechanics = scene.starvoronoi.mechanics
    mechanics.profile_directions, mechanics.profile_linear, mechanics.profile_radius = 12, True, 2.0
    assert bpy.ops.starvoronoi.stiffness_profile() == {"FINISHED"}
    profile = bpy.context.active_object
    assert profile.name == f"{obj.name} profile"
    direct = sv.Homogenization(shell, sv.Material()).stiffness_profile(sphere_directions(12), 0.01, linear=True)
    vertices, triangles = mesh_arrays(profile)
    assert len(vertices) == 12 and len(triangles) == 20  # hull of 12 points in convex position
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 2.0 * direct.energy / direct.energy.max(), rtol=1e-6)
    np.testing.assert_allclose(attribute(profile, "sv_energy"), direct.energy, rtol=1e-6)
    np.testing.assert_allclose(attribute(profile, "sv_deviation"), direct.energy / direct.energy.mean() - 1, atol=1e-6)
    assert profile.data.color_attributes["sv_color"].domain == "POINT"
    assert profile.location.x > obj.location.x + max(obj.dimensions)


# ------------------------------------------------------------------ infill


def add_cube(location=(1.0, 2.0, 3.0), size=2.0):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    return bpy.context.active_object


def domain_of(obj):
    from addon.scene_objects import domain_arrays

    vertices, triangles = domain_arrays(bpy.context, obj)
    return sv.Domain(vertices, triangles)


def test_domain_arrays_are_world_space_and_outward(scene):
    cube = add_cube(location=(1.0, 2.0, 3.0))
    cube.scale = (1.0, -1.0, 1.0)  # a mirror must not turn the faces inward
    bpy.context.view_layer.update()
    domain = domain_of(cube)
    assert domain.volume == pytest.approx(8.0)
    np.testing.assert_allclose(domain.bounds[0], [0.0, 1.0, 2.0])
    np.testing.assert_allclose(domain.bounds[1], [2.0, 3.0, 4.0])


def test_bounded_infill_of_the_active_mesh(scene):
    cube = add_cube()
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.count, infill.seed = "BOUNDED", "random", 10, 1
    infill.metric.shape = "octahedron"
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.name == f"{cube.name} infill" and cube.display_type == "WIRE"
    domain = domain_of(cube)
    sites = grading.random_layout(domain, 10, 1).sites
    d = sv.voronoi(sites, sv.Metric.octahedron(), domain)
    vertices, triangles = mesh_arrays(obj)
    assert len(triangles) == len(d.interfaces) + len(d.boundary)
    assert len(vertices) == len(np.unique(np.vstack([d.interfaces, d.boundary])))
    cells = attribute(obj, "sv_cell")
    np.testing.assert_array_equal(np.sort(cells), np.sort(np.concatenate([d.interface_sites[:, 0], d.boundary_sites])))
    assert len(obj.data.color_attributes["sv_color"].data) == 3 * len(triangles)


def test_baking_again_with_the_result_selected_rebakes_its_part(scene):
    cube = add_cube()
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.count, infill.seed = "BOUNDED", "random", 8, 1
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    result = bpy.context.active_object
    first = len(result.data.polygons)
    assert result != cube and flipped_edges(result) == 0 and smooth_faces(result) == 0
    infill.count = 12
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}  # the result is active: its part is baked again
    assert bpy.context.active_object == result and set(scene.objects) == {cube, result}
    domain = domain_of(cube)
    d = sv.voronoi(grading.random_layout(domain, 12, 1).sites, sv.Metric.icosahedron(), domain)
    assert len(result.data.polygons) == len(d.interfaces) + len(d.boundary) != first


def test_a_config_infill_keeps_its_files_in_the_output_folder(scene, tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text("""name = "tiny"
[domain]
box = { lo = [0.0, 0.0, 0.0], hi = [1.0, 1.0, 1.0] }
[layout]
kind = "random"
count = 6
[metrics.A]
shape = "octahedron"
[field]
kind = "constant"
metric = "A"
[stiffness]
enabled = false
""")
    infill = scene.starvoronoi.infill
    infill.source, infill.config_file, infill.config_domain = "CONFIG", str(config), "CONFIG"
    infill.out_dir = str(tmp_path / "run")
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    assert (tmp_path / "run" / "result.json").is_file() and list((tmp_path / "run").glob("shell.*"))
    assert bpy.context.active_object.name == "tiny infill"


def test_infill_of_a_rotated_cube_with_its_rotation_applied(scene):
    # applying the rotation stores rotated float32 coordinates: each face's two triangles are coplanar only
    # to rounding, which the domain makes flat again; the diagram then has closed cells (no warning)
    cube = add_cube(location=(0.3, -0.2, 0.1), size=1.5)
    cube.rotation_euler = (0.4, 0.7, 1.1)
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=False)
    from addon.scene_objects import domain_arrays

    vertices, triangles = domain_arrays(bpy.context, cube)
    assert len(sv.Domain(vertices, triangles, coplanar_tolerance=0).plane_offsets) > 6  # split by rounding
    domain = sv.Domain(vertices, triangles)
    assert len(domain.plane_offsets) == 6 and domain.flattened > 0
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.count, infill.seed = "BOUNDED", "random", 12, 4
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    sites = grading.random_layout(domain, 12, 4).sites
    with warnings.catch_warnings():
        warnings.simplefilter("error", sv.DiagramDefectWarning)
        d = sv.voronoi(sites, sv.Metric.icosahedron(), domain)
    vertices, triangles = mesh_arrays(bpy.context.active_object)
    assert len(triangles) == len(d.interfaces) + len(d.boundary)


def test_graded_infill_with_position_ranges(scene):
    cube = add_cube(location=(0.0, 0.0, 0.0))
    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.lattice, infill.cell_size = "GRADED", "lattice", "bcc", 0.5
    infill.field, infill.axis, infill.exclusion, infill.skin = "RANGES", "x", "same_metric", False
    for lo, hi, open_lo, open_hi, stretch in ((0.0, -0.5, True, False, 1.0), (0.5, 0.0, False, True, 1.5)):
        item = infill.ranges.add()
        item.lo, item.hi, item.open_lo, item.open_hi = lo, hi, open_lo, open_hi
        item.metric.scale = (stretch, 1.0, 1.0)
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    obj = bpy.context.active_object
    domain = domain_of(cube)
    base = sv.Metric.icosahedron()
    stretched = base.with_radii(np.linalg.norm(base.directions * [1.5, 1.0, 1.0], axis=1))
    layout = grading.lattice_layout(domain, "bcc", 0.5, [0.25, 0.25, 0.25])
    direct = grading.graded_infill(domain, layout, grading.AxisRanges([base, stretched], [[-np.inf, -0.5], [0.5, np.inf]]),
                                   "same_metric")
    shell = direct.shell(skin=False)
    vertices, triangles = mesh_arrays(obj)
    assert len(vertices) == len(shell.vertices) and len(triangles) == len(shell.triangles)
    np.testing.assert_allclose(vertices, shell.vertices, atol=1e-6)
    metric = attribute(obj, "sv_metric")
    np.testing.assert_array_equal(metric, direct.metric_index[shell.triangle_cells[:, 0]])
    assert len(np.unique(metric)) > 2


def test_graded_infill_from_control_empties(scene):
    cube = add_cube(location=(0.0, 0.0, 0.0))
    infill = scene.starvoronoi.infill
    infill.layout_kind, infill.count, infill.seed, infill.power = "random", 12, 2, 2.0
    for location, scale in (((-0.8, 0.0, 0.0), (1.0, 1.0, 1.0)), ((0.8, 0.0, 0.0), (1.6, 1.0, 1.0))):
        scene.cursor.location = location
        assert bpy.ops.starvoronoi.add_control_point() == {"FINISHED"}
        bpy.context.active_object.scale = scale
    assert infill.mode == "GRADED" and infill.field == "EMPTIES"
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = cube
    assert bpy.ops.starvoronoi.infill() == {"FINISHED"}
    obj = bpy.context.active_object
    domain = domain_of(cube)
    base = sv.Metric.icosahedron()
    metrics = [base, base.with_radii(np.linalg.norm(base.directions * [1.6, 1.0, 1.0], axis=1))]
    field = grading.ControlPoints([[-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]], metrics, 2.0)
    direct = grading.graded_infill(domain, grading.random_layout(domain, 12, 2), field, "same_metric")
    shell = direct.shell(skin=True)
    assert len(obj.data.vertices) == len(shell.vertices) and len(obj.data.polygons) == len(shell.triangles)
    assert len(np.unique(attribute(obj, "sv_metric"))) == len(direct.distinct) == 12


def test_infill_errors_become_reports(scene):
    infill = scene.starvoronoi.infill
    assert not bpy.ops.starvoronoi.infill.poll()
    with pytest.raises(RuntimeError, match="mesh object to fill"):
        bpy.ops.starvoronoi.infill()
    bpy.ops.mesh.primitive_plane_add()
    with pytest.raises(RuntimeError, match="domain"):  # the backend rejects an open mesh
        bpy.ops.starvoronoi.infill()
    add_cube()
    infill.mode, infill.field = "GRADED", "RANGES"
    with pytest.raises(RuntimeError, match="at least one range"):
        bpy.ops.starvoronoi.infill()
    infill.field = "EMPTIES"
    with pytest.raises(RuntimeError, match="no control points"):
        bpy.ops.starvoronoi.infill()
    assert not any(o.name.endswith("infill") for o in scene.objects)


# ------------------------------------------------------------------ optimize


def test_panel_design_configs_are_valid():
    from starvoronoi.design import validate_config

    settings = bpy.context.scene.starvoronoi.optimize
    for objective in ("profile", "auxetic_l1", "auxetic_l2"):
        settings.objective = objective
        config = validate_config(settings.config())
        assert config["objective"]["type"] == objective and config["cell"]["sites"] == settings.sites
    settings.sites = 4
    for symmetry in ("mirror_yz", "quarter_turns_x", "none"):
        settings.symmetry = symmetry
        assert validate_config(settings.config())["cell"]["symmetry"] == symmetry
    settings.sites, settings.symmetry = 3, "mirror_yz"
    with pytest.raises(ValueError, match="must be a multiple of it"):
        validate_config(settings.config())
    settings.symmetry = "none"
    for algorithm in ("adam", "mma"):
        settings.algorithm = algorithm
        assert validate_config(settings.config())["optimizer"]["algorithm"] == algorithm


def test_optimize_from_a_config_file(scene, tmp_path):
    config = tmp_path / "design.toml"
    config.write_text("""name = "tiny"
[cell]
sites = 1
seed = 1
[mesh]
exclude_self = false
[objective]
type = "profile"
directions = 4
model = "linear"
[optimizer]
max_iterations = 0
[output]
plots = false
""")
    settings = scene.starvoronoi.optimize
    settings.source, settings.config_file, settings.out_dir, settings.name = "CONFIG", str(config), str(tmp_path / "run"), "tiny"
    scene.starvoronoi.cell.tiles = 1
    assert bpy.ops.starvoronoi.optimize() == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.name == "SV tiny" and (tmp_path / "run" / "result.json").is_file()
    import json

    spec = json.loads(obj["starvoronoi_cell"])
    metrics = [getattr(sv.Metric, m["shape"])().with_radii(m["radii"]).rotated(m["euler"]) for m in spec["metric"]]
    shell = sv.UnitCell(spec["sites"], metrics, spec["size"]).shell_mesh(exclude_self=False)
    expected_vertices, expected_triangles = shell.tiled(1)
    vertices, triangles = mesh_arrays(obj)
    assert vertices.shape == expected_vertices.shape and triangles.shape == expected_triangles.shape
    np.testing.assert_allclose(vertices, expected_vertices, atol=1e-9)
    np.testing.assert_array_equal(triangles, expected_triangles)


# ------------------------------------------------------------------ jobs: cancel and failures


def test_cancel_stops_a_running_job(scene):
    from addon import operators

    cell = scene.starvoronoi.cell
    cell.lattice, cell.exclude_self, cell.tiles = "sc", False, 1
    cell.metric.shape = "octahedron"
    assert bpy.ops.starvoronoi.unit_cell() == {"FINISHED"}
    obj = bpy.context.active_object
    scene.starvoronoi.mechanics.steps, scene.starvoronoi.mechanics.max_strain = 400, 0.2
    asked = []

    def cancel_when_under_way():
        deadline = time.monotonic() + 600  # generous: a first run may compile Numba kernels
        while time.monotonic() < deadline:
            if operators.ACTIVE_JOBS and operators.ACTIVE_JOBS[0].extra.get("step", 0) >= 1:
                asked.append(operators.cancel_jobs())
                return
            time.sleep(0.02)

    thread = threading.Thread(target=cancel_when_under_way)
    thread.start()
    assert bpy.ops.starvoronoi.stretch_test() == {"CANCELLED"}
    thread.join()
    assert asked == [1]
    assert obj.data.shape_keys is None and not operators.ACTIVE_JOBS
    assert bpy.ops.starvoronoi.cancel_job() == {"FINISHED"}  # nothing running: just a note


def test_backend_failures_become_reports(scene, tmp_path):
    prefs().in_process = "NEVER"
    prefs().python_path = str(tmp_path / "no-such-python")
    icosahedron_cell_settings(scene, tiles=1)
    with pytest.raises(RuntimeError, match="cannot start the backend interpreter"):
        bpy.ops.starvoronoi.unit_cell()
    # an interpreter whose starvoronoi does not import: the process dies, its last words are reported
    broken = tmp_path / "broken" / "starvoronoi"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise ImportError('this starvoronoi is broken on purpose')\n")
    prefs().python_path, prefs().backend_path = "", str(tmp_path / "broken")
    with pytest.raises(RuntimeError, match="broken on purpose"):
        bpy.ops.starvoronoi.unit_cell()
    assert not scene.objects


def test_cell_errors_name_the_panel_settings(scene):
    cell = scene.starvoronoi.cell
    cell.lattice, cell.tiles, cell.exclude_self = "sc", 1, True  # one site: every face is excluded
    with pytest.raises(RuntimeError) as error:
        bpy.ops.starvoronoi.unit_cell()
    assert "'Interface exclusion' off" in str(error.value) and "exclude_self" not in str(error.value)


def test_a_refinement_past_the_triangle_limit_is_refused_before_it_runs(scene):
    from starvoronoi.specs import MAX_TRIANGLES

    cell = scene.starvoronoi.cell
    cell.refine, cell.edge_length, cell.tiles = True, 0.5, 2  # 0.5 % of the cell: millions of triangles
    start = time.monotonic()
    with pytest.raises(RuntimeError, match=f"over the limit of {MAX_TRIANGLES:,}.*longer 'Edge length'"):
        bpy.ops.starvoronoi.unit_cell()
    assert time.monotonic() - start < 20 and not scene.objects


def test_range_list_editing(scene):
    infill = scene.starvoronoi.infill
    assert bpy.ops.starvoronoi.range_edit(action="ADD") == {"FINISHED"}
    infill.ranges[0].hi = 2.5
    bpy.ops.starvoronoi.range_edit(action="ADD")
    assert len(infill.ranges) == 2 and infill.ranges[1].lo == pytest.approx(3.5) and infill.range_index == 1
    bpy.ops.starvoronoi.range_edit(action="REMOVE")
    assert len(infill.ranges) == 1 and infill.range_index == 0


def test_optimize_reports_stiffness_per_weight_in_the_panel(scene, tmp_path):
    """After an optimize job the cell object keeps result.json's final stiffness per weight, and the Optimize
    panel's lines show E/(rho Es), the HS bound at that density and the ratio."""
    import json

    from addon import panels, scene_objects

    config = tmp_path / "iso.toml"
    config.write_text("""name = "iso"
[cell]
sites = 1
seed = 1
[mesh]
exclude_self = false
[objective]
type = "specific_stiffness"
[optimizer]
max_iterations = 0
[output]
plots = false
""")
    settings = scene.starvoronoi.optimize
    settings.source, settings.config_file, settings.out_dir, settings.name = "CONFIG", str(config), str(tmp_path / "run"), "iso"
    scene.starvoronoi.cell.tiles = 1
    assert bpy.ops.starvoronoi.optimize() == {"FINISHED"}
    expected = json.loads((tmp_path / "run" / "result.json").read_text())["properties"]["final"]["stiffness_per_weight"]
    report = scene_objects.design_report_of(bpy.context.active_object)
    assert report["stiffness_per_weight"] == expected
    lines = panels.design_lines(report)
    assert f"E/(rho Es) {expected['specific_modulus']:.3f}" in lines[0]
    assert lines[1] == f"HS bound {expected['hs_specific_modulus']:.3f}: ratio {expected['ratio_to_hs']:.3f}"
    assert expected["ratio_to_hs"] == pytest.approx(expected["specific_modulus"] / expected["hs_specific_modulus"])
