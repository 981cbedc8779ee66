"""The sidebar panels: 3D View > N panel > StarVoronoi."""

import bpy

from . import operators, properties, scene_objects


class SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "StarVoronoi"


class SubPanel(SidebarPanel):
    """A sub-panel of the main one, closed at first."""

    bl_parent_id = "STARVORONOI_PT_main"
    bl_options = {"DEFAULT_CLOSED"}


def props(layout, data, *names):
    """One row per property."""
    for name in names:
        layout.prop(data, name)


def draw_jobs(layout):
    """A progress bar and a cancel button per running job."""
    for job in operators.ACTIVE_JOBS:
        row = layout.row(align=True)
        percent = f"{job.fraction:.0%} " if job.fraction is not None else ""
        row.progress(factor=job.fraction or 0.0, type="BAR", text=f"{job.kind}: {percent}{job.message}")
        row.operator("starvoronoi.cancel_job", text="", icon="CANCEL").job_id = job.id


class STARVORONOI_PT_main(SidebarPanel, bpy.types.Panel):
    bl_label = "StarVoronoi"

    def draw(self, context):
        layout = self.layout
        if operators.ACTIVE_JOBS:
            draw_jobs(layout)
        else:
            layout.label(text="No job running", icon="CHECKMARK")


class STARVORONOI_PT_unit_cell(SubPanel, bpy.types.Panel):
    bl_label = "Unit cell"
    bl_options = set()

    def draw(self, context):
        layout = self.layout
        cell = context.scene.starvoronoi.cell
        layout.prop(cell, "lattice")
        if cell.lattice == "random":
            props(layout, cell, "n_sites", "seed")
        layout.prop(cell, "size")
        box = layout.box()
        box.label(text="Metric")
        cell.metric.draw(box)
        layout.prop(cell, "exclude_self")
        row = layout.row(align=True)
        row.active = cell.structure != "hybrid"  # a hybrid's walls are not refined
        row.prop(cell, "refine")
        sub = row.row(align=True)
        sub.active = cell.refine
        sub.prop(cell, "edge_length")
        layout.prop(cell, "tiles")
        layout.prop(cell, "structure", expand=True)
        if cell.structure in ("struts", "hybrid"):
            layout.prop(cell, "strut_radius")
        row = layout.row(align=True)
        row.operator("starvoronoi.unit_cell", icon="MESH_ICOSPHERE")
        if scene_objects.cell_spec_of(context.active_object) is not None:
            row.operator("starvoronoi.unit_cell", text="Replace", icon="FILE_REFRESH").replace = True


class STARVORONOI_UL_ranges(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        lo = "-inf" if item.open_lo else f"{item.lo:g}"
        hi = "+inf" if item.open_hi else f"{item.hi:g}"
        layout.label(text=f"M{index + 1}: [{lo}, {hi}]")


class STARVORONOI_PT_infill(SubPanel, bpy.types.Panel):
    bl_label = "Infill"

    def draw(self, context):
        layout = self.layout
        infill = context.scene.starvoronoi.infill
        active = context.active_object
        layout.prop(infill, "source", expand=True)
        if infill.source == "CONFIG":
            props(layout, infill, "config_file", "config_domain", "out_dir")
        else:
            layout.prop(infill, "mode")
            layout.prop(infill, "layout_kind")
            if infill.layout_kind == "random":
                layout.prop(infill, "count")
            else:
                props(layout, infill, "lattice", "cell_size")
            layout.prop(infill, "seed")
            box = layout.box()
            if infill.mode == "BOUNDED":
                box.label(text="Metric")
                infill.metric.draw(box)
            else:
                self.draw_field(context, box, infill)
                props(layout, infill, "exclusion", "skin")
        if active is not None and active.type == "EMPTY":
            box = layout.box()
            control = active.starvoronoi_control
            box.prop(control, "enabled", text=f"{active.name}: control point")
            if control.enabled:
                row = box.row(align=True)
                row.prop(control, "random_radii", text="")
                row.prop(control, "radius_min")
                row.prop(control, "radius_max")
                box.prop(control, "seed")
        if infill.source == "PANEL":
            layout.prop(infill, "structure", expand=True)
            if infill.structure in ("struts", "hybrid"):
                layout.prop(infill, "strut_radius")
        part = operators.part_to_fill(context)
        layout.label(text=f"Part: {part.name}" if part is not None else "Part: select a closed mesh")
        layout.operator("starvoronoi.infill", icon="MOD_REMESH")

    @staticmethod
    def draw_field(context, box, infill):
        box.prop(infill.metric, "shape", text="Metric shape")
        box.prop(infill, "field")
        if infill.field == "RANGES":
            box.prop(infill, "axis", expand=True)
            row = box.row()
            row.template_list("STARVORONOI_UL_ranges", "", infill, "ranges", infill, "range_index", rows=3)
            column = row.column(align=True)
            column.operator("starvoronoi.range_edit", text="", icon="ADD").action = "ADD"
            column.operator("starvoronoi.range_edit", text="", icon="REMOVE").action = "REMOVE"
            if 0 <= infill.range_index < len(infill.ranges):
                item = infill.ranges[infill.range_index]
                for bound, flag in (("lo", "open_lo"), ("hi", "open_hi")):
                    row = box.row(align=True)
                    row.prop(item, flag, text="", icon="UNLINKED")
                    sub = row.row(align=True)
                    sub.active = not getattr(item, flag)
                    sub.prop(item, bound)
                item.metric.draw(box, shape=False, random_rotation=False)
        else:
            box.prop(infill, "power")
            box.label(text=f"{len(properties.control_points(context.scene))} control empties")
            box.operator("starvoronoi.add_control_point", icon="EMPTY_AXIS")


class STARVORONOI_PT_mechanics(SubPanel, bpy.types.Panel):
    bl_label = "Mechanics"

    def draw(self, context):
        layout = self.layout
        mechanics = context.scene.starvoronoi.mechanics
        cell = context.active_object if scene_objects.cell_spec_of(context.active_object) is not None else None
        layout.label(text=f"Cell: {cell.name}" if cell else "Make a unit cell the active object",
                     icon="MESH_ICOSPHERE" if cell else "INFO")
        box = layout.box()
        box.label(text="Material")
        props(box, mechanics.material, "youngs_modulus", "poisson_ratio", "thickness")
        box = layout.box()
        box.label(text="Stretch test")
        props(box, mechanics, "direction", "max_strain", "steps", "frame_step")
        box.operator("starvoronoi.stretch_test", icon="SHAPEKEY_DATA")
        box = layout.box()
        box.label(text="Stiffness profile")
        props(box, mechanics, "profile_directions", "profile_strain", "profile_linear", "target")
        if mechanics.target == "VALUE":
            box.prop(mechanics, "target_energy")
        box.prop(mechanics, "profile_radius")
        box.operator("starvoronoi.stiffness_profile", icon="SPHERE")
        draw_printable(context, layout.box())


def draw_printable(context, box):
    """The Make printable button (walls of the material's thickness) and the active solid's report."""
    box.label(text="Printable solid (walls of the material thickness)")
    box.operator("starvoronoi.make_printable", icon="MOD_SOLIDIFY")
    report = scene_objects.printable_report_of(context.active_object)
    if report is not None:
        for line in report["message"].splitlines():
            box.label(text=line)


def design_lines(report):
    """Panel lines of an optimize job's final design (:func:`scene_objects.design_report_of`): stiffness per
    weight ``E / (rho E_s)`` against the Hashin-Shtrikman bound at that density, and the isotropy."""
    lines = []
    s = report.get("stiffness_per_weight")
    if s is not None:
        lines.append(f"Final design: density {s['relative_density']:.4f}, E/(rho Es) {s['specific_modulus']:.3f}")
        if s["ratio_to_hs"] is not None:
            lines.append(f"HS bound {s['hs_specific_modulus']:.3f}: ratio {s['ratio_to_hs']:.3f}")
        lines.append(f"E_min/E_max {s['e_min_over_e_max']:.3f}")
    if "thickness" in report:
        lines.append(f"Thickness {report['thickness'] * 1e3:.4g} mm")
    return lines


class STARVORONOI_PT_optimize(SubPanel, bpy.types.Panel):
    bl_label = "Optimize"

    def draw(self, context):
        layout = self.layout
        optimize = context.scene.starvoronoi.optimize
        layout.prop(optimize, "source", expand=True)
        if optimize.source == "CONFIG":
            layout.prop(optimize, "config_file")
        else:
            props(layout, optimize, "name", "objective")
            if optimize.objective == "profile":
                layout.prop(optimize, "target")
                if optimize.target != "isotropic":
                    layout.prop(optimize, "amplitude")
                props(layout, optimize, "directions", "model")
            else:
                layout.prop(optimize, "poisson_ratio")
            props(layout, optimize, "strain", "sites", "symmetry", "shape", "seed", "size", "algorithm",
                  "max_iterations")
        props(layout, optimize, "out_dir", "resume", "replace")
        layout.operator("starvoronoi.optimize", icon="PLAY")
        report = scene_objects.design_report_of(context.active_object)
        if report is not None:
            box = layout.box()
            for line in design_lines(report):
                box.label(text=line)
        if operators.ACTIVE_JOBS:
            draw_jobs(layout)


classes = (STARVORONOI_PT_main, STARVORONOI_PT_unit_cell, STARVORONOI_UL_ranges, STARVORONOI_PT_infill,
           STARVORONOI_PT_mechanics, STARVORONOI_PT_optimize)
