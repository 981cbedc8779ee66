"""Operators of the catalog browser and of grading by target: each a backend job (:class:`operators.JobOperator`)
through the job protocol: ``catalog_map`` (the maps and the design list), ``catalog_cell`` (one design's cell into
the scene), ``grade`` (a [target] configuration on the active part)."""

from pathlib import Path

import bpy
import numpy as np

from . import catalog_properties, scene_objects
from .operators import JobOperator, part_to_fill


def _catalog_path(settings):
    if not settings.path:
        raise ValueError("choose a catalog file (catalog.sqlite of 'starvoronoi sweep')")
    return bpy.path.abspath(settings.path)


def load_image(name, path):
    """The image ``name`` holding the PNG at ``path``, packed into the .blend (the job's folder may be temporary);
    an image of that name is replaced."""
    old = bpy.data.images.get(name)
    if old is not None:
        bpy.data.images.remove(old)
    image = bpy.data.images.load(str(path), check_existing=False)
    image.name = name
    image.pack()
    return image


class STARVORONOI_OT_catalog_load(JobOperator, bpy.types.Operator):
    """Read a catalog: its property maps as images and its designs as a list"""

    bl_idname = "starvoronoi.catalog_load"
    bl_label = "Load catalog"

    def prepare(self, context):
        return "catalog_map", {"catalog": _catalog_path(context.scene.starvoronoi_catalog)}, {}

    def apply(self, context, result):
        settings = context.scene.starvoronoi_catalog
        for name, path in result["files"].items():
            load_image(catalog_properties.IMAGE_PREFIX + name, path)
        settings.entries.clear()
        for entry in result["summary"]["entries"]:
            item = settings.entries.add()
            item.design_id, item.label, item.buildable = entry["id"], entry["name"], entry["buildable"]
            item.relative_density, item.E_hill, item.nu = entry["relative_density"], entry["E_hill"], entry["nu"]
        settings.entry_index = 0
        return f"{result['summary']['designs']} designs"


class STARVORONOI_OT_catalog_cell(JobOperator, bpy.types.Operator):
    """Put the selected catalog design's unit cell into the scene (as it was evaluated), ready for Mechanics"""

    bl_idname = "starvoronoi.catalog_cell"
    bl_label = "Build design"

    @classmethod
    def poll(cls, context):
        settings = context.scene.starvoronoi_catalog
        if not 0 <= settings.entry_index < len(settings.entries):
            cls.poll_message_set("Load a catalog and pick a design")
            return False
        return True

    def prepare(self, context):
        settings = context.scene.starvoronoi_catalog
        if not 0 <= settings.entry_index < len(settings.entries):
            raise ValueError("load a catalog and pick a design")
        entry = settings.entries[settings.entry_index]
        return "catalog_cell", {"catalog": _catalog_path(settings), "id": entry.design_id,
                                "tiles": settings.tiles}, {}

    def apply(self, context, result):
        s = result["summary"]
        arrays = scene_objects.load_arrays(result["files"]["mesh"])
        scene_objects.cell_object(context, f"SV {s['name']}", arrays, s["cell"], s["tiles"])
        usable = "" if s["cell"] is not None else " (no design parameters: Mechanics cannot rebuild it)"
        return (f"{s['name']}: E Hill {s['E_hill']:.4g} Pa, relative density {s['relative_density']:.4f}, "
                f"{s['triangles']} triangles{usable}")


class STARVORONOI_OT_grade_target(JobOperator, bpy.types.Operator):
    """Fill the active mesh object with a lattice infill graded by a target property: each site gets the catalog
    design nearest to the target there"""

    bl_idname = "starvoronoi.grade_target"
    bl_label = "Grade by target"

    @classmethod
    def poll(cls, context):
        if part_to_fill(context) is None:
            cls.poll_message_set("Make the closed mesh object to fill the active object")
            return False
        return True

    def prepare(self, context):
        domain = part_to_fill(context)
        if domain is None:
            raise ValueError("make the (closed) mesh object to fill the active object")
        params = catalog_properties.grade_params(context.scene)
        vertices, triangles = scene_objects.domain_arrays(context, domain)
        inputs = {"domain": str(self._work / "domain.npz")}
        np.savez(inputs["domain"], vertices=vertices, faces=triangles)
        self._domain_name = domain.name
        active = context.active_object
        self._previous = active.name if scene_objects.infill_domain_of(active) is not None else None
        return "grade", params, inputs

    def out_dir(self, context):
        folder = context.scene.starvoronoi_catalog.out_dir
        return Path(bpy.path.abspath(folder)) if folder else None

    def apply(self, context, result):
        arrays = scene_objects.load_arrays(result["files"]["infill"])
        previous = bpy.data.objects.get(self._previous) if self._previous else None
        scene_objects.infill_object(context, f"{self._domain_name} target infill", arrays, True, self._domain_name,
                                    target=previous)
        domain = bpy.data.objects.get(self._domain_name)
        if domain is not None:
            domain.display_type = "WIRE"
        load_image(catalog_properties.IMAGE_PREFIX + "target", result["files"]["target_plot"])
        s = result["summary"]
        return (f"{s['sites']} cells; {s['target_property']} RMS deviation from the target {s['rms_deviation']:.4g} "
                f"({s['rms_relative']:.2%}); plot: image '{catalog_properties.IMAGE_PREFIX}target'")


classes = (STARVORONOI_OT_catalog_load, STARVORONOI_OT_catalog_cell, STARVORONOI_OT_grade_target)
