"""Scene and object settings of the panels, and their translation into job parameters (``starvoronoi.jobs``)."""

import math

import bpy
import numpy as np
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

SHAPES = [
    ("icosahedron", "Icosahedron", "12 vertices"),
    ("octahedron", "Octahedron", "6 vertices (L1 metric)"),
    ("tetrahedron", "Tetrahedron", "4 vertices"),
    ("cube", "Cube", "8 vertices"),
    ("subdivided_octahedron", "Subdivided octahedron", "18 vertices"),
]
LATTICES = [
    ("bcc", "BCC", "Body-centred cubic: 2 sites"),
    ("fcc", "FCC", "Face-centred cubic: 4 sites"),
    ("sc", "SC", "Simple cubic: 1 site"),
    ("random", "Random", "Random sites (seeded)"),
]
EXCLUSIONS = [
    ("none", "None", "Keep every face: closed cells"),
    ("same_metric", "Same metric", "Drop faces between lattice-equivalent sites with the same metric"),
    ("lattice", "Lattice", "Drop faces between lattice-equivalent sites"),
]


def tidy(value):
    """A job parameter with every float given as the shortest decimal of its single-precision value
    (Blender stores float properties in single precision: 0.01 instead of 0.009999999776)."""
    if isinstance(value, dict):
        return {key: tidy(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [tidy(item) for item in value]
    if isinstance(value, float):
        return float(str(np.float32(value)))
    return value


class MetricSettings(bpy.types.PropertyGroup):
    """A metric polyhedron: library shape, rotation, per-axis stretch, random radii."""

    shape: EnumProperty(name="Shape", items=SHAPES, default="icosahedron")
    rotation: FloatVectorProperty(name="Rotation", subtype="EULER", size=3, default=(0.0, 0.0, 0.0),
                                  description="Euler angles (XYZ) of the metric")
    random_rotation: BoolProperty(name="Random rotation per site", default=False)
    scale: FloatVectorProperty(name="Stretch", subtype="XYZ", size=3, default=(1.0, 1.0, 1.0), min=0.05,
                               description="Vertex radii times |diag(stretch) u| along each vertex direction u")
    random_radii: BoolProperty(name="Random radii", default=False,
                               description="Multiply each vertex radius by a random factor (per site)")
    radius_min: FloatProperty(name="Min", default=0.6, min=0.05, soft_max=2.0)
    radius_max: FloatProperty(name="Max", default=1.4, min=0.05, soft_max=3.0)
    seed: IntProperty(name="Seed", default=0, min=0)

    def spec(self, shape=None, rotation=None, scale=None):
        """The metric spec; ``shape``/``rotation``/``scale`` override the stored values."""
        spec = {"shape": shape or self.shape, "seed": self.seed}
        spec["euler"] = "random" if self.random_rotation and rotation is None else list(rotation or self.rotation)
        stretch = list(scale or self.scale)
        if any(abs(s - 1.0) > 1e-12 for s in stretch):
            spec["scale"] = stretch
        if self.random_radii:
            spec["radii"] = {"random": sorted([self.radius_min, self.radius_max])}
        return spec

    def draw(self, layout, shape=True, random_rotation=True):
        if shape:
            layout.prop(self, "shape")
        layout.prop(self, "rotation")
        if random_rotation:
            layout.prop(self, "random_rotation")
        layout.prop(self, "scale")
        row = layout.row(align=True)
        row.prop(self, "random_radii", text="")
        sub = row.row(align=True)
        sub.active = self.random_radii
        sub.prop(self, "radius_min")
        sub.prop(self, "radius_max")
        layout.prop(self, "seed")


class MaterialSettings(bpy.types.PropertyGroup):
    youngs_modulus: FloatProperty(name="Young's modulus (GPa)", default=1.0, min=1e-6)
    poisson_ratio: FloatProperty(name="Poisson's ratio", default=0.45, min=-0.99, max=0.49)
    thickness: FloatProperty(name="Thickness (mm)", default=0.3, min=1e-4)

    def spec(self):
        return {"youngs_modulus": self.youngs_modulus * 1e9, "poisson_ratio": self.poisson_ratio,
                "thickness": self.thickness * 1e-3}


class CellSettings(bpy.types.PropertyGroup):
    lattice: EnumProperty(name="Lattice", items=LATTICES, default="bcc")
    n_sites: IntProperty(name="Sites per cell", default=3, min=1, max=64)
    seed: IntProperty(name="Site seed", default=0, min=0)
    size: FloatProperty(name="Cell size (m)", default=0.01, min=1e-6, precision=4)
    metric: PointerProperty(type=MetricSettings)
    exclude_self: BoolProperty(name="Interface exclusion", default=True,
                               description="Drop the faces between a site and its own periodic copies")
    refine: BoolProperty(name="Refine", default=False)
    edge_length: FloatProperty(name="Edge length (x size)", default=0.1, min=0.005, max=1.0,
                               description="Longest edge after refinement, relative to the cell size")
    tiles: IntProperty(name="Tiling k", default=2, min=1, max=6, description="Show a k x k x k block of cells")
    display_scale: FloatProperty(name="Display scale", default=100.0, min=1e-3,
                                 description="Object scale (the mesh itself is in metres)")

    def spec(self):
        """The cell spec of ``starvoronoi.jobs``."""
        spec = {"lattice": self.lattice, "size": self.size, "metric": self.metric.spec(),
                "exclude_self": self.exclude_self}
        if self.lattice == "random":
            spec.update(n_sites=self.n_sites, seed=self.seed)
        if self.refine:
            spec["target_edge_length"] = self.edge_length * self.size
        return spec


class RangeItem(bpy.types.PropertyGroup):
    """One range of the Eq. 20 grading: a metric on ``[lo, hi]`` along the axis."""

    open_lo: BoolProperty(name="Open below", default=False)
    lo: FloatProperty(name="From", default=0.0)
    open_hi: BoolProperty(name="Open above", default=False)
    hi: FloatProperty(name="To", default=0.0)
    metric: PointerProperty(type=MetricSettings)


class ControlSettings(bpy.types.PropertyGroup):
    """On an empty: a control point of the graded infill's metric field. Its location is the point; its
    rotation and scale turn and stretch the metric."""

    enabled: BoolProperty(name="starvoronoi control point", default=False)
    random_radii: BoolProperty(name="Random radii", default=False)
    radius_min: FloatProperty(name="Min", default=0.6, min=0.05)
    radius_max: FloatProperty(name="Max", default=1.4, min=0.05)
    seed: IntProperty(name="Seed", default=0, min=0)


class InfillSettings(bpy.types.PropertyGroup):
    source: EnumProperty(name="Source", items=[("PANEL", "Panel", "Settings below"),
                                               ("CONFIG", "Config file", "A grading TOML (starvoronoi grade)")],
                         default="PANEL")
    config_file: StringProperty(name="Config", subtype="FILE_PATH", default="")
    config_domain: EnumProperty(name="Part", items=[("ACTIVE", "Active object", "Fill the active mesh object"),
                                                    ("CONFIG", "From the config", "The config's own domain")],
                                default="ACTIVE")
    mode: EnumProperty(name="Mode", items=[("BOUNDED", "Bounded diagram", "One metric, closed cells"),
                                           ("GRADED", "Graded infill", "A metric field over the part")],
                       default="BOUNDED")
    layout_kind: EnumProperty(name="Sites", items=[("random", "Random", ""), ("lattice", "Lattice", "")],
                              default="random")
    count: IntProperty(name="Count", default=20, min=1, max=100000)
    lattice: EnumProperty(name="Lattice", items=LATTICES[:3], default="bcc")
    cell_size: FloatProperty(name="Cell size", default=0.5, min=1e-6)
    seed: IntProperty(name="Seed", default=0, min=0)
    metric: PointerProperty(type=MetricSettings)
    field: EnumProperty(name="Field", items=[("RANGES", "Position ranges", "Eq. 20: metrics on ranges of an axis"),
                                             ("EMPTIES", "Control empties", "Empties marked as control points")],
                        default="RANGES")
    axis: EnumProperty(name="Axis", items=[("x", "X", ""), ("y", "Y", ""), ("z", "Z", "")], default="x")
    ranges: CollectionProperty(type=RangeItem)
    range_index: IntProperty(default=0)
    power: FloatProperty(name="Power", default=2.0, min=0.1, description="Shepard weights 1/distance^power")
    exclusion: EnumProperty(name="Exclusion", items=EXCLUSIONS, default="same_metric")
    skin: BoolProperty(name="Skin", default=True, description="Keep the part's boundary")


class MechanicsSettings(bpy.types.PropertyGroup):
    direction: FloatVectorProperty(name="Direction", subtype="XYZ", size=3, default=(1.0, 0.0, 0.0))
    max_strain: FloatProperty(name="Max strain", default=0.1, min=-0.9, max=2.0)
    steps: IntProperty(name="Steps", default=10, min=1, max=200)
    frame_step: IntProperty(name="Frames per step", default=5, min=1)
    material: PointerProperty(type=MaterialSettings)
    profile_directions: IntProperty(name="Directions", default=64, min=4, max=2000)
    profile_strain: FloatProperty(name="Strain", default=0.01, min=1e-5, max=0.5)
    profile_linear: BoolProperty(name="Linear", default=False,
                                 description="Small-strain energies from the elasticity tensor (fast)")
    target: EnumProperty(name="Target", items=[("MEAN", "Isotropic (mean)", "The mean energy in every direction"),
                                               ("VALUE", "Energy", "A given energy in every direction")],
                         default="MEAN")
    target_energy: FloatProperty(name="Target energy (J)", default=1e-3, min=0.0, precision=6)
    profile_radius: FloatProperty(name="Radius", default=1.0, min=1e-4, description="Display radius of max U")


OBJECTIVES = [
    ("profile", "Stiffness profile", "Energies over directions vs a target shape (Eqs. 14-15)"),
    ("auxetic_l1", "Auxetic L1", "Expansion along y under a stretch along x (Eq. 18)"),
    ("auxetic_l2", "Auxetic L2", "Expansion along y and z under a stretch along x (Eq. 19)"),
]

SYMMETRIES = [
    ("none", "None", "Every site free"),
    ("mirror_yz", "Mirror y-z", "Sites in mirrored pairs (y <-> z); the sites must be even"),
    ("quarter_turns_x", "Quarter turns about x", "Sites in fours turned by 90 degrees about x; a multiple of 4"),
]


OPTIMIZERS = [
    ("mma", "MMA + Gauss-Newton", "Steps that must lower the objective (the paper's alternation)"),
    ("adam", "Adam", "Gradient steps that run on across the jumps of the rebuilt mesh (auxetic targets)"),
]


class OptimizeSettings(bpy.types.PropertyGroup):
    source: EnumProperty(name="Source", items=[("PANEL", "Panel", "Settings below"),
                                               ("CONFIG", "Config file", "A design TOML (starvoronoi optimize)")],
                         default="PANEL")
    config_file: StringProperty(name="Config", subtype="FILE_PATH", default="")
    name: StringProperty(name="Name", default="design")
    objective: EnumProperty(name="Objective", items=OBJECTIVES, default="profile")
    target: EnumProperty(name="Target", items=[("isotropic", "Isotropic", ""), ("axial", "Axial", ""),
                                               ("cubic", "Cubic", "")], default="isotropic")
    amplitude: FloatProperty(name="Amplitude", default=1.0)
    directions: IntProperty(name="Directions", default=30, min=2, max=500)
    model: EnumProperty(name="Model", items=[("linear", "Linear", "Elasticity tensor (fast)"),
                                             ("nonlinear", "Nonlinear", "Stretch tests")], default="linear")
    strain: FloatProperty(name="Strain", default=0.01, min=1e-4, max=0.5)
    poisson_ratio: FloatProperty(name="Target Poisson's ratio", default=-0.7, min=-1.0, max=0.5)
    sites: IntProperty(name="Sites", default=3, min=1, max=16)
    symmetry: EnumProperty(name="Symmetry", items=SYMMETRIES, default="none",
                           description="Only the first sites are free, the others their images (eps_y = eps_z)")
    shape: EnumProperty(name="Metric", items=SHAPES, default="icosahedron")
    seed: IntProperty(name="Seed", default=0, min=0)
    size: FloatProperty(name="Cell size (m)", default=0.01, min=1e-6, precision=4)
    max_iterations: IntProperty(name="Iterations", default=20, min=0, max=5000)
    algorithm: EnumProperty(name="Optimizer", items=OPTIMIZERS, default="mma")
    out_dir: StringProperty(name="Run folder", subtype="DIR_PATH", default="",
                            description="Where the run's checkpoint and results go (empty: a temporary folder)")
    resume: BoolProperty(name="Resume", default=False, description="Continue the run in the run folder")
    replace: BoolProperty(name="Replace active cell", default=False,
                          description="Put the result into the active cell object instead of a new object")

    def config(self):
        """The design configuration (``starvoronoi.design``) of the panel settings."""
        if self.objective == "profile":
            objective = {"type": "profile", "target": self.target, "amplitude": self.amplitude,
                         "directions": self.directions, "strain": self.strain, "model": self.model}
        else:
            objective = {"type": self.objective, "strain": self.strain, "target_poisson_ratio": self.poisson_ratio}
        return {"name": self.name or "design",
                "cell": {"sites": self.sites, "metric": self.shape, "size": self.size, "seed": self.seed,
                         "symmetry": self.symmetry},
                "objective": objective,
                "optimizer": {"algorithm": self.algorithm, "max_iterations": self.max_iterations},
                "output": {"plots": False}}


class SceneSettings(bpy.types.PropertyGroup):
    cell: PointerProperty(type=CellSettings)
    infill: PointerProperty(type=InfillSettings)
    mechanics: PointerProperty(type=MechanicsSettings)
    optimize: PointerProperty(type=OptimizeSettings)


def empty_euler(obj):
    """World rotation of an object as XYZ Euler angles (radians), the metric convention."""
    return list(obj.matrix_world.to_euler("XYZ"))


def empty_scale(obj):
    """World scale of an object (absolute per axis)."""
    return [abs(s) for s in obj.matrix_world.to_scale()]


def control_points(scene):
    """Empties of the scene marked as control points, sorted by name (a stable order)."""
    return sorted((o for o in scene.objects if o.type == "EMPTY" and o.starvoronoi_control.enabled),
                  key=lambda o: o.name)


def infill_params(scene):
    """The ``infill`` job parameters of the scene's Infill settings.

    Raises
    ------
    ValueError
        If a graded field has no ranges or control points.
    """
    s = scene.starvoronoi.infill
    if s.layout_kind == "random":
        layout = {"kind": "random", "count": s.count, "seed": s.seed}
    else:
        layout = {"kind": "lattice", "lattice": s.lattice, "cell_size": s.cell_size, "seed": s.seed,
                  "origin": [0.5 * s.cell_size] * 3}
    if s.mode == "BOUNDED":
        return {"layout": layout, "field": {"kind": "constant", "metric": s.metric.spec()},
                "exclusion": "none", "skin": True}
    if s.field == "RANGES":
        if not s.ranges:
            raise ValueError("add at least one range to the graded field")
        ranges = []
        for item in s.ranges:
            ranges.append({"lo": None if item.open_lo else item.lo, "hi": None if item.open_hi else item.hi,
                           "metric": item.metric.spec(shape=s.metric.shape)})
        field = {"kind": "ranges", "axis": s.axis, "ranges": ranges}
    else:
        empties = control_points(scene)
        if not empties:
            raise ValueError("no control points: add empties with 'starvoronoi control point' enabled "
                             "(Infill panel > Add control point)")
        points = []
        for empty in empties:
            control = empty.starvoronoi_control
            metric = {"shape": s.metric.shape, "euler": empty_euler(empty), "seed": control.seed}
            scale = empty_scale(empty)
            if any(abs(v - 1.0) > 1e-9 for v in scale):
                metric["scale"] = scale
            if control.random_radii:
                metric["radii"] = {"random": sorted([control.radius_min, control.radius_max])}
            points.append({"at": list(empty.matrix_world.translation), "metric": metric})
        field = {"kind": "points", "power": s.power, "points": points}
    return {"layout": layout, "field": field, "exclusion": s.exclusion, "skin": s.skin}


def profile_params(mechanics, cell_spec):
    target = "mean" if mechanics.target == "MEAN" else mechanics.target_energy
    return {"cell": cell_spec, "material": mechanics.material.spec(), "strain": mechanics.profile_strain,
            "directions": mechanics.profile_directions, "linear": mechanics.profile_linear, "target": target}


def stretch_params(mechanics, cell_spec, tiles):
    direction = list(mechanics.direction)
    if math.fsum(d * d for d in direction) == 0:
        raise ValueError("the stretch direction is zero")
    return {"cell": cell_spec, "material": mechanics.material.spec(), "direction": direction,
            "max_strain": mechanics.max_strain, "steps": mechanics.steps, "tiles": tiles}


classes = (MetricSettings, MaterialSettings, CellSettings, RangeItem, ControlSettings, InfillSettings,
           MechanicsSettings, OptimizeSettings, SceneSettings)


def register_properties():
    bpy.types.Scene.starvoronoi = PointerProperty(type=SceneSettings)
    bpy.types.Object.starvoronoi_control = PointerProperty(type=ControlSettings)


def unregister_properties():
    del bpy.types.Object.starvoronoi_control
    del bpy.types.Scene.starvoronoi
