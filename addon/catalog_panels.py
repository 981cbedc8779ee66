"""The catalog panels: Catalog (browser: the property map, the design list, Build design) and Infill > Grade by
target."""

import bpy

from . import catalog_properties
from .operators import part_to_fill
from .panels import SubPanel, props


def draw_image(layout, name, scale=12):
    """The image ``name`` as a large preview icon, or a hint where there is none yet."""
    image = bpy.data.images.get(name)
    if image is None:
        layout.label(text="No map yet: Load catalog", icon="IMAGE_DATA")
        return
    preview = image.preview_ensure()
    if preview.icon_id:  # (0 until Blender has drawn the preview, and always without a UI)
        layout.template_icon(icon_value=preview.icon_id, scale=scale)
    layout.label(text=f"Image '{image.name}' (Image Editor for full size)")


class STARVORONOI_UL_catalog(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row()
        row.label(text=item.label, icon="MESH_ICOSPHERE" if item.buildable else "MESH_DATA")
        row.label(text=f"E {item.E_hill:.3g} Pa, rho {item.relative_density:.3f}, nu {item.nu:.2f}")


class STARVORONOI_PT_catalog(SubPanel, bpy.types.Panel):
    bl_label = "Catalog"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.starvoronoi_catalog
        layout.prop(settings, "path")
        layout.operator("starvoronoi.catalog_load", icon="FILE_REFRESH")
        layout.prop(settings, "map", expand=True)
        draw_image(layout.box(), catalog_properties.IMAGE_PREFIX + settings.map)
        layout.template_list("STARVORONOI_UL_catalog", "", settings, "entries", settings, "entry_index", rows=4)
        row = layout.row(align=True)
        row.prop(settings, "tiles")
        row.operator("starvoronoi.catalog_cell", icon="MESH_ICOSPHERE")


class STARVORONOI_PT_infill_target(SubPanel, bpy.types.Panel):
    bl_label = "Grade by target"
    bl_parent_id = "STARVORONOI_PT_infill"

    def draw(self, context):
        layout = self.layout
        settings, infill = context.scene.starvoronoi_catalog, context.scene.starvoronoi.infill
        layout.prop(settings, "path")
        props(layout, settings, "target_property", "axis")
        row = layout.row(align=True)
        row.prop(settings, "start")
        row.prop(settings, "end")
        props(layout, settings, "start_value", "end_value", "steps", "out_dir")
        layout.label(text=f"Sites: {infill.lattice.upper()} lattice, cell {infill.cell_size:g} (Infill settings)")
        part = part_to_fill(context)
        layout.label(text=f"Part: {part.name}" if part is not None else "Part: select a closed mesh")
        layout.operator("starvoronoi.grade_target", icon="MOD_REMESH")
        if bpy.data.images.get(catalog_properties.IMAGE_PREFIX + "target") is not None:
            draw_image(layout.box(), catalog_properties.IMAGE_PREFIX + "target", scale=8)


classes = (STARVORONOI_UL_catalog, STARVORONOI_PT_catalog, STARVORONOI_PT_infill_target)
