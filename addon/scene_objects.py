"""Blender data from job results: mesh objects, attributes, colour material, shape keys and keyframes."""

import json

import bpy
import numpy as np
from mathutils import Matrix

from . import meshdata

COLOR_ATTRIBUTE = "sv_color"
MATERIAL_NAME = "starvoronoi colours"
CELL_PROPERTY = "starvoronoi_cell"  # JSON cell spec on unit-cell objects, read by the Mechanics operators
TILES_PROPERTY = "starvoronoi_tiles"
DOMAIN_PROPERTY = "starvoronoi_domain"  # on infill results: the name of the part they fill
STRUCTURE_PROPERTY = "starvoronoi_structure"  # JSON job parameters of a strut cell ({} or absent: a shell)


def fill_mesh(mesh, vertices, triangles, flat=True):
    """Replace ``mesh``'s geometry by ``vertices (n, 3)`` and ``triangles (t, 3)``, exactly (no merging,
    no clean-up), so its counts equal the backend's; ``flat``: flat-shaded faces (the walls of a diagram
    are planar, smooth shading would streak them)."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    triangles = np.ascontiguousarray(triangles, dtype=np.int32)
    mesh.clear_geometry()
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", vertices.ravel())
    mesh.loops.add(3 * len(triangles))
    mesh.loops.foreach_set("vertex_index", triangles.ravel())
    mesh.polygons.add(len(triangles))
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(triangles), 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.polygons.foreach_set("use_smooth", np.full(len(triangles), not flat))
    return mesh


def set_face_labels(mesh, name, labels):
    """An integer face attribute."""
    attribute = mesh.attributes.get(name) or mesh.attributes.new(name, "INT", "FACE")
    attribute.data.foreach_set("value", np.ascontiguousarray(labels, dtype=np.int32))


def set_point_values(mesh, name, values):
    """A float point attribute."""
    attribute = mesh.attributes.get(name) or mesh.attributes.new(name, "FLOAT", "POINT")
    attribute.data.foreach_set("value", np.ascontiguousarray(values, dtype=np.float32))


def set_colors(mesh, colors, domain):
    """The colour attribute (``CORNER`` or ``POINT`` RGBA), made active for display and rendering."""
    existing = mesh.color_attributes.get(COLOR_ATTRIBUTE)
    if existing is not None and existing.domain != domain:
        mesh.color_attributes.remove(existing)
        existing = None
    attribute = existing or mesh.color_attributes.new(COLOR_ATTRIBUTE, "FLOAT_COLOR", domain)
    attribute.data.foreach_set("color", np.ascontiguousarray(colors, dtype=np.float32).ravel())
    mesh.color_attributes.active_color_name = COLOR_ATTRIBUTE
    mesh.attributes.default_color_name = COLOR_ATTRIBUTE


def color_material():
    """One shared material showing the colour attribute (Attribute node into the base colour)."""
    material = bpy.data.materials.get(MATERIAL_NAME)
    if material is not None:
        return material
    material = bpy.data.materials.new(MATERIAL_NAME)
    material.use_nodes = True
    nodes = material.node_tree.nodes
    shader = nodes.get("Principled BSDF") or nodes.new("ShaderNodeBsdfPrincipled")
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = COLOR_ATTRIBUTE
    attribute.location = (shader.location.x - 300, shader.location.y)
    material.node_tree.links.new(attribute.outputs["Color"], shader.inputs["Base Color"])
    material.use_backface_culling = False
    return material


def new_object(context, name, mesh):
    """A new object of ``mesh`` in the active collection, selected and active."""
    obj = bpy.data.objects.new(name, mesh)
    context.collection.objects.link(obj)
    for other in context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    return obj


def colored_mesh(name, vertices, triangles, color_labels):
    """A mesh whose faces get the palette colour of their label, with the shared colour material."""
    mesh = fill_mesh(bpy.data.meshes.new(name), vertices, triangles)
    set_colors(mesh, meshdata.corner_colors(meshdata.label_colors(color_labels)), "CORNER")
    mesh.materials.append(color_material())
    return mesh


def replace_mesh(obj, mesh):
    """Give ``obj`` the new ``mesh`` (its shape keys go with the old one, which is removed if unused)."""
    old = obj.data
    if old.shape_keys is not None:
        obj.shape_key_clear()
    obj.data = mesh
    if old.users == 0:
        bpy.data.meshes.remove(old)
    return obj


def cell_object(context, name, arrays, cell_spec, tiles, target=None, structure=None):
    """The object of a ``unit_cell`` result (``mesh`` archive arrays): new, or ``target``'s mesh replaced.

    At real size (metres, object scale 1). Faces carry ``sv_site`` (the lower site they separate) and
    ``sv_cell`` (the cell of the block they bound), coloured by cell so that the cells of a lattice read
    apart; the object keeps the cell spec so that Mechanics can rebuild the same cell.
    """
    mesh = colored_mesh(name, arrays["vertices"], arrays["triangles"], arrays["cells"])
    set_face_labels(mesh, "sv_site", arrays["labels"])
    set_face_labels(mesh, "sv_cell", arrays["cells"])
    obj = new_object(context, name, mesh) if target is None else replace_mesh(target, mesh)
    obj[CELL_PROPERTY] = json.dumps(cell_spec)
    obj[TILES_PROPERTY] = int(tiles)
    obj[STRUCTURE_PROPERTY] = json.dumps(structure or {})
    return obj


DESIGN_PROPERTY = "starvoronoi_design"
"""Custom property of an optimize job's cell object: the final design's figures (JSON), shown in the Optimize
panel."""


def set_design_report(obj, figures):
    """Keep an optimize job's figures on its cell object (none: remove a replaced cell's old ones)."""
    if figures:
        obj[DESIGN_PROPERTY] = json.dumps(figures)
    elif DESIGN_PROPERTY in obj:
        del obj[DESIGN_PROPERTY]


def design_report_of(obj):
    """The optimize figures stored on a cell object, or None."""
    text = obj.get(DESIGN_PROPERTY) if obj is not None else None
    return json.loads(text) if text else None


def structure_of(obj):
    """The ``structure`` / ``strut_radius`` job parameters stored on a unit-cell object ({} for a shell)."""
    text = obj.get(STRUCTURE_PROPERTY) if obj is not None else None
    return json.loads(text) if text else {}


PRINTABLE_PROPERTY = "starvoronoi_printable"
"""Custom property of a printable solid's object: its report (JSON), shown in the Mechanics panel."""


def printable_object(context, name, arrays, source, report, in_world=False):
    """A new object of a ``printable`` result beside ``source`` (same transform, moved along its x axis
    by 1.2 times its width; ``in_world``: the result is in world coordinates, moved along the world's x
    axis), keeping the report."""
    mesh = fill_mesh(bpy.data.meshes.new(name), arrays["vertices"], arrays["triangles"])
    obj = new_object(context, name, mesh)
    width = float(np.ptp(arrays["vertices"][:, 0]))
    shift = Matrix.Translation((1.2 * width, 0.0, 0.0))
    obj.matrix_world = shift if in_world else source.matrix_world @ shift
    obj[PRINTABLE_PROPERTY] = json.dumps(report)
    return obj


def printable_report_of(obj):
    """The report stored on a printable solid's object, or None."""
    text = obj.get(PRINTABLE_PROPERTY) if obj is not None else None
    return json.loads(text) if text else None


def cell_spec_of(obj):
    """The cell spec stored on a unit-cell object, or None."""
    text = obj.get(CELL_PROPERTY) if obj is not None else None
    return json.loads(text) if text else None


def add_strain_shape_keys(obj, strains, positions, frame_start, frame_step):
    """One shape key per strain step, keyframed so that the animation runs through the steps.

    Parameters
    ----------
    obj : bpy.types.Object
        Its mesh has the rest positions; ``positions (s, nv, 3)`` must have its vertex count.
    strains : (s,) array
    positions : (s, nv, 3) array
        Deformed vertex positions, mesh coordinates.
    frame_start, frame_step : int
        The rest shape at ``frame_start``, step ``i`` at ``frame_start + (i + 1) frame_step``.

    Returns
    -------
    list of bpy.types.ShapeKey
    """
    if obj.data.shape_keys is not None:
        obj.shape_key_clear()
    obj.shape_key_add(name="Basis", from_mix=False)
    keys = []
    for strain, co in zip(strains, positions):
        key = obj.shape_key_add(name=f"strain {strain:.4g}", from_mix=False)
        key.data.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).ravel())
        key.slider_min, key.slider_max = 0.0, 1.0
        keys.append(key)
    frames = [frame_start] + meshdata.strain_frames(len(keys), frame_start, frame_step)
    for key, weights in zip(keys, meshdata.shape_key_weights(len(keys))):
        for frame, value in zip(frames, weights):
            key.value = value
            key.keyframe_insert("value", frame=frame)
    for fcurve in action_fcurves(obj.data.shape_keys.animation_data.action):
        for point in fcurve.keyframe_points:
            point.interpolation = "LINEAR"
    return keys


def action_fcurves(action):
    """The F-curves of an action (slotted actions of Blender 4.4+, or the older flat list)."""
    layers = getattr(action, "layers", None)
    if layers:
        return [fc for layer in layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves)


def profile_object(context, name, arrays, radius, location):
    """The stiffness-profile mesh: unit directions scaled by ``radius U / max U``, coloured by deviation
    from the target (blue softer, red stiffer), with ``sv_energy`` (J) and ``sv_deviation`` point attributes."""
    vertices = meshdata.profile_vertices(arrays["directions"], arrays["energy"], radius)
    # smooth: the profile samples a smooth function of the direction
    mesh = fill_mesh(bpy.data.meshes.new(name), vertices, arrays["triangles"], flat=False)
    set_point_values(mesh, "sv_energy", arrays["energy"])
    set_point_values(mesh, "sv_deviation", arrays["deviation"])
    set_colors(mesh, meshdata.diverging_colors(arrays["deviation"]), "POINT")
    mesh.materials.append(color_material())
    obj = new_object(context, name, mesh)
    obj.location = location
    return obj


def infill_object(context, name, arrays, by_metric, domain_name=None, target=None, structure=None):
    """The object of an ``infill``/``grade`` result: faces labelled ``sv_cell`` and ``sv_metric`` (the
    distinct metric of the face's cell), coloured by cell or, for graded infills, by metric. New, or
    ``target``'s mesh replaced (a re-bake); it remembers ``domain_name``, the part it fills, and its
    ``structure`` (``"struts"``/``"hybrid"``; none for walls)."""
    cells = arrays["cells"]
    metric = np.where(cells >= 0, arrays["metric_index"][cells], -1)  # -1: a hybrid's struts
    mesh = colored_mesh(name, arrays["vertices"], arrays["triangles"], metric if by_metric else cells)
    set_face_labels(mesh, "sv_cell", cells)
    set_face_labels(mesh, "sv_metric", metric)
    obj = new_object(context, name, mesh) if target is None else replace_mesh(target, mesh)
    if domain_name:
        obj[DOMAIN_PROPERTY] = domain_name
    obj[STRUCTURE_PROPERTY] = json.dumps({"structure": structure} if structure else {})
    return obj


def infill_domain_of(obj):
    """The part an infill result fills (a mesh object of the file), or None."""
    name = obj.get(DOMAIN_PROPERTY) if obj is not None else None
    part = bpy.data.objects.get(name) if name else None
    return part if part is not None and part.type == "MESH" and part != obj else None


def domain_arrays(context, obj):
    """World-space ``(vertices, triangles)`` of a mesh object as evaluated (modifiers applied), triangulated."""
    evaluated = obj.evaluated_get(context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        vertices = np.empty(3 * len(mesh.vertices), dtype=np.float32)
        mesh.vertices.foreach_get("co", vertices)
        triangles = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
    finally:
        evaluated.to_mesh_clear()
    return meshdata.world_triangles(vertices.reshape(-1, 3), triangles.reshape(-1, 3), np.array(obj.matrix_world))


def load_arrays(path):
    """All arrays of an ``.npz`` file, read into memory."""
    with np.load(path) as archive:
        return {key: archive[key] for key in archive.files}
