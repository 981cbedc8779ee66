"""Settings of the catalog browser and of grading by target (Infill > Grade by target), and their job parameters.

A scene property of its own (``scene.starvoronoi_catalog``), apart from ``scene.starvoronoi``: the catalog panels
add to the add-on without changing the other panels' settings. The target's names, limits and defaults are the
backend schema's (:mod:`.payload_schema`, definition ``target``).
"""

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from .payload_schema import SCHEMA
from .properties import checked

_TARGET = SCHEMA["$defs"]["target"]["properties"]
PROPERTY_LABELS = {"E_hill": "Hill-average Young's modulus (Pa)", "E_x": "Young's modulus along x (Pa)",
                   "E_y": "Young's modulus along y (Pa)", "E_z": "Young's modulus along z (Pa)"}


def _describe(name):
    """The tooltip of a target property (``E_...`` or ``nu_ij``)."""
    if name in PROPERTY_LABELS:
        return PROPERTY_LABELS[name]
    load, transverse = name[3], name[4]
    return f"Poisson's ratio {load}{transverse}: - strain along {transverse} / strain along {load}, loaded along {load}"


TARGET_PROPERTIES = [(name, name, _describe(name)) for name in _TARGET["property"]["enum"]]
MAPS = [("stiffness_poisson", "Stiffness / Poisson", "Specific stiffness E/(rho E_s) against Poisson's ratio, "
         "with the Hashin-Shtrikman bound"),
        ("anisotropy_density", "Anisotropy / density", "E_min/E_max against relative density")]
IMAGE_PREFIX = "SV catalog "
"""Names of the images the browser loads (``SV catalog stiffness_poisson``, ..., ``SV catalog target``)."""


class CatalogEntry(bpy.types.PropertyGroup):
    design_id: StringProperty(name="Id", description="The design's id in the catalog")
    label: StringProperty(name="Name", description="The design's name")
    relative_density: FloatProperty(name="Density", description="Relative density (area x thickness / a^3)")
    E_hill: FloatProperty(name="E Hill", description="Hill-average Young's modulus (Pa)")
    nu: FloatProperty(name="nu", description="Mean of the axis Poisson's ratios")
    buildable: BoolProperty(name="Mechanics", description="Whether the built cell can be used by the Mechanics panel")


class CatalogSettings(bpy.types.PropertyGroup):
    path: StringProperty(name="Catalog", subtype="FILE_PATH", default="",
                         description="A catalog file (catalog.sqlite of 'starvoronoi sweep')")
    map: EnumProperty(name="Map", items=MAPS, default="stiffness_poisson", description="Which property map to show")
    entries: CollectionProperty(type=CatalogEntry, description="The catalog's designs (Load catalog)")
    entry_index: IntProperty(name="Design", default=0, min=0, description="The selected design")
    tiles: IntProperty(name="Tiling", default=1, min=1, max=8, description="k of the k x k x k tiling shown")
    # grading by target
    target_property: EnumProperty(name="Property", items=TARGET_PROPERTIES, default="E_x",
                                  description="The homogenized property the infill is graded by")
    axis: EnumProperty(name="Axis", items=[("x", "X", "World X"), ("y", "Y", "World Y"), ("z", "Z", "World Z")],
                       default="x", description="The axis the target ramps along")
    start: FloatProperty(name="From", default=-1.0, subtype="DISTANCE", unit="LENGTH",
                         description="Where the ramp starts along the axis (the target holds its start value before)")
    end: FloatProperty(name="To", default=1.0, subtype="DISTANCE", unit="LENGTH",
                       description="Where the ramp ends along the axis (the target holds its end value after)")
    start_value: FloatProperty(name="Target at start", default=1.0e7, precision=4,
                               description="The target at the ramp's start (Pa for a modulus)")
    end_value: FloatProperty(name="Target at end", default=2.0e7, precision=4,
                             description="The target at the ramp's end (Pa for a modulus)")
    steps: IntProperty(name="Blend steps", default=_TARGET["interpolation_steps"]["default"], min=0,
                       max=_TARGET["interpolation_steps"]["maximum"],
                       description="Blend neighbouring designs of one topology in steps of 1/steps (each blend is "
                                   "homogenized); 0: the nearest design only")
    out_dir: StringProperty(name="Output folder", subtype="DIR_PATH", default="",
                            description="Where the grading keeps its files (result.json, target.png); empty: a "
                                        "temporary folder, removed after the bake")


def target_config(catalog, prop, axis, start, end, start_value, end_value, steps, lattice, cell_size):
    """The grading configuration (a dict; its ``domain`` comes from the part) of a linear ramp of ``prop`` from
    ``start_value`` at ``start`` to ``end_value`` at ``end`` along ``axis``, over a lattice of ``cell_size``.

    Raises
    ------
    ValueError
        No catalog, or a ramp that ends before it starts.
    """
    if not catalog:
        raise ValueError("choose a catalog file (Catalog panel, or 'Catalog' here)")
    if not start < end:
        raise ValueError(f"the ramp's 'From' ({start:g}) must lie before its 'To' ({end:g})")
    target = checked({"catalog": catalog, "property": prop, "kind": "ranges", "axis": axis,
                      "ranges": [{"value": start_value, "hi": start}, {"value": end_value, "lo": end}],
                      "interpolation_steps": steps}, "target")
    layout = checked({"kind": "lattice", "lattice": lattice, "cell_size": cell_size,
                      "origin": [0.5 * cell_size] * 3}, "layout")
    return {"name": "target", "layout": layout, "target": target, "infill": {"exclusion": "lattice"}}


def grade_params(scene):
    """The ``grade`` job parameters of the scene's target settings (lattice and cell size: the Infill panel's)."""
    s, infill = scene.starvoronoi_catalog, scene.starvoronoi.infill
    return {"config": target_config(bpy.path.abspath(s.path) if s.path else "", s.target_property, s.axis, s.start,
                                    s.end, s.start_value, s.end_value, s.steps, infill.lattice, infill.cell_size)}


classes = (CatalogEntry, CatalogSettings)


def register_properties():
    bpy.types.Scene.starvoronoi_catalog = bpy.props.PointerProperty(type=CatalogSettings,
                                                                    description="StarVoronoi catalog settings")


def unregister_properties():
    del bpy.types.Scene.starvoronoi_catalog
