"""Scene and object settings of the panels, and their translation into job parameters (``starvoronoi.jobs``).

The payloads follow the backend's JSON schema (:mod:`.payload_schema`, generated from ``starvoronoi.specs``):
the shapes and lattices offered are the schema's, and every metric, cell and layout payload is checked against
it before a job starts, so the panels cannot drift from what the backend reads."""

import math

import bpy
import numpy as np
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

from .payload_schema import SCHEMA


def schema_errors(value, schema, path):
    """Where ``value`` breaks the JSON ``schema`` (the subset :mod:`.payload_schema` uses), as messages."""
    if "$ref" in schema:
        schema = SCHEMA["$defs"][schema["$ref"].rsplit("/", 1)[1]]
    if "oneOf" in schema:
        forms = [schema_errors(value, form, path) for form in schema["oneOf"]]
        return [] if any(not errors for errors in forms) else min(forms, key=len)
    if "const" in schema and value != schema["const"]:
        return [f"{path} must be {schema['const']!r}, got {value!r}"]
    if "enum" in schema and value not in schema["enum"]:
        return [f"{path} must be one of {schema['enum']}, got {value!r}"]
    kind = schema.get("type")
    types = {"object": dict, "array": (list, tuple), "number": (int, float), "integer": int, "boolean": bool,
             "string": str, "null": type(None)}
    if kind and (not isinstance(value, types[kind]) or (kind in ("number", "integer") and isinstance(value, bool))):
        return [f"{path} must be of type {kind}, got {value!r}"]
    if kind == "object":
        errors = [f"{path}.{key} is required" for key in schema.get("required", ()) if key not in value]
        for key, item in value.items():
            if key not in schema["properties"]:
                errors.append(f"{path}.{key} is not a key the backend reads")
            else:
                errors += schema_errors(item, schema["properties"][key], f"{path}.{key}")
        return errors
    if kind == "array":
        if not schema.get("minItems", 0) <= len(value) <= schema.get("maxItems", len(value)):
            return [f"{path} has {len(value)} entries"]
        return [e for k, item in enumerate(value) for e in schema_errors(item, schema.get("items", {}), f"{path}[{k}]")]
    bounds = (("minimum", lambda v, b: v >= b), ("exclusiveMinimum", lambda v, b: v > b),
              ("maximum", lambda v, b: v <= b), ("exclusiveMaximum", lambda v, b: v < b))
    return [f"{path} = {value!r} breaks {name} {schema[name]}" for name, holds in bounds
            if name in schema and not holds(value, schema[name])]


def checked(payload, name):
    """``payload`` if it is a valid ``name`` spec (``"metric"``, ``"cell"``, ``"layout"``) of the schema.

    Raises
    ------
    ValueError
        Naming the first problem (a panel value the backend would refuse, or a panel out of date).
    """
    errors = schema_errors(payload, SCHEMA["$defs"][name], name)
    if errors:
        raise ValueError(f"the {name} settings do not fit the backend's spec: {errors[0]}")
    return payload


def schema_items(name, key, labels):
    """Enum items ``(value, label, description)`` of the schema's choices for ``name.key``, in the order of
    ``labels`` (value -> (label, description)); a choice without a label, or a label without a choice, is an
    error at registration, not a wrong menu."""
    choices = SCHEMA["$defs"][name]["properties"][key]["enum"]
    if set(choices) != set(labels):
        raise RuntimeError(f"the panels' {name}.{key} choices {sorted(labels)} differ from the backend's {choices}")
    return [(value, *labels[value]) for value in labels]


SHAPES = schema_items("metric", "shape", {
    "icosahedron": ("Icosahedron", "12 vertices"),
    "octahedron": ("Octahedron", "6 vertices (L1 metric)"),
    "tetrahedron": ("Tetrahedron", "4 vertices"),
    "cube": ("Cube", "8 vertices"),
    "subdivided_octahedron": ("Subdivided octahedron", "18 vertices"),
})
LATTICES = schema_items("cell", "lattice", {
    "bcc": ("BCC", "Body-centred cubic: 2 sites"),
    "fcc": ("FCC", "Face-centred cubic: 4 sites"),
    "sc": ("SC", "Simple cubic: 1 site"),
    "random": ("Random", "Random sites (seeded)"),
})
EXCLUSIONS = [
    ("none", "None", "Keep every face: closed cells"),
    ("same_metric", "Same metric", "Drop faces between lattice-equivalent sites with the same metric"),
    ("lattice", "Lattice", "Drop faces between lattice-equivalent sites"),
]


UI_WORDS = (
    ("exclude_self=False", "'Interface exclusion' off"),
    ("exclude_self=True", "'Interface exclusion' on"),
    ("exclude_self", "'Interface exclusion'"),
    ("target_edge_length", "'Edge length'"),
    ("merge_tolerance", "merge tolerance"),
    ("params.layout.count", "'Count'"),
    ("params.layout.cell_size", "'Cell size'"),
    ("cell.n_sites", "'Sites per cell'"),
    ("cell.size", "'Cell size'"),
)
"""Backend words (API arguments, job parameters) and the panel labels a user sees instead."""


def ui_message(message):
    """A backend message in the panels' words: API arguments replaced by the settings' labels."""
    for api, label in UI_WORDS:
        message = message.replace(api, label)
    return message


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

    shape: EnumProperty(name="Shape", items=SHAPES, default="icosahedron",
                        description="The polyhedron whose scaled copies are the metric's unit balls")
    rotation: FloatVectorProperty(name="Rotation", subtype="EULER", size=3, default=(0.0, 0.0, 0.0),
                                  description="Euler angles (XYZ) of the metric")
    random_rotation: BoolProperty(name="Random rotation per site", default=False,
                                  description="Turn each site's metric by its own random rotation (seeded)")
    scale: FloatVectorProperty(name="Stretch", subtype="XYZ", size=3, default=(1.0, 1.0, 1.0), min=0.05,
                               description="Vertex radii times |diag(stretch) u| along each vertex direction u")
    random_radii: BoolProperty(name="Random radii", default=False,
                               description="Multiply each vertex radius by a random factor (per site)")
    radius_min: FloatProperty(name="Min", default=0.6, min=0.05, soft_max=2.0,
                              description="Smallest random factor of a vertex radius")
    radius_max: FloatProperty(name="Max", default=1.4, min=0.05, soft_max=3.0,
                              description="Largest random factor of a vertex radius")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the random rotations and radii")

    def spec(self, shape=None):
        """The metric spec; ``shape`` overrides the stored one."""
        euler = "random" if self.random_rotation else list(self.rotation)
        return metric_spec(shape or self.shape, self.seed, euler, list(self.scale),
                           (self.radius_min, self.radius_max) if self.random_radii else None)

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
    # Blender has no pressure unit: the modulus keeps its unit in the label
    youngs_modulus: FloatProperty(name="Young's modulus (GPa)", default=1.0, min=1e-6,
                                  description="Young's modulus of the shell material, in GPa")
    poisson_ratio: FloatProperty(name="Poisson's ratio", default=0.45, min=-0.99, max=0.49,
                                 description="Poisson's ratio of the shell material")
    thickness: FloatProperty(name="Thickness", default=3e-4, min=1e-7, subtype="DISTANCE", unit="LENGTH",
                             precision=5, step=0.001, description="Wall thickness of the shell")

    def spec(self):
        return {"youngs_modulus": self.youngs_modulus * 1e9, "poisson_ratio": self.poisson_ratio,
                "thickness": self.thickness}


STRUCTURES = [("shell", "Shell", "The walls between the cells (interfaces)"),
              ("struts", "Struts", "The Voronoi edges as cylinders of a radius, joined at the nodes")]
CELL_STRUCTURES = STRUCTURES + [
    ("hybrid", "Hybrid", "The walls with struts on their Voronoi edges, simulated together (unrefined walls)")]
INFILL_STRUCTURES = STRUCTURES + [("hybrid", "Hybrid", "The walls with struts on their Voronoi edges")]


class CellSettings(bpy.types.PropertyGroup):
    lattice: EnumProperty(name="Lattice", items=LATTICES, default="bcc",
                          description="Where the sites of the periodic cell are")
    n_sites: IntProperty(name="Sites per cell", default=3, min=1, max=64,
                         description="How many random sites the cell has")
    seed: IntProperty(name="Site seed", default=0, min=0, description="Seed of the random sites")
    size: FloatProperty(name="Cell size", default=0.01, min=1e-6, subtype="DISTANCE", unit="LENGTH", precision=4,
                        step=0.1, description="Side of the cubic unit cell (the mesh is built at this real size)")
    metric: PointerProperty(type=MetricSettings, description="The metric of every site")
    exclude_self: BoolProperty(name="Interface exclusion", default=True,
                               description="Drop the faces between a site and its own periodic copies")
    refine: BoolProperty(name="Refine", default=False,
                         description="Split the shell's triangles down to the edge length (for the mechanics)")
    edge_length: FloatProperty(name="Edge length", default=10.0, min=0.5, max=100.0, subtype="PERCENTAGE",
                               description="Longest edge after refinement, in percent of the cell size "
                                           "(refinements of more than 300,000 triangles are refused)")
    tiles: IntProperty(name="Tiling k", default=2, min=1, max=6, description="Show a k x k x k block of cells")
    structure: EnumProperty(name="Structure", items=CELL_STRUCTURES, default="shell",
                            description="Show the cell's walls, its Voronoi edges as struts, or both (a hybrid)")
    strut_radius: FloatProperty(name="Strut radius", default=3.0, min=0.1, max=25.0, subtype="PERCENTAGE",
                                description="Radius of the struts (of a strut or hybrid cell), in percent of the "
                                            "cell size")

    def structure_params(self):
        """The ``structure`` / ``strut_radius`` (m) job parameters (none for shells).

        Raises
        ------
        ValueError
            A hybrid with Refine on (its walls are not refined: the struts join the Voronoi vertices).
        """
        if self.structure == "shell":
            return {}
        if self.structure == "hybrid" and self.refine:
            raise ValueError("a Hybrid cell's walls are not refined (its struts join the Voronoi vertices): "
                             "turn Refine off")
        return {"structure": self.structure, "strut_radius": self.strut_radius / 100.0 * self.size}

    def spec(self):
        """The cell spec of ``starvoronoi.jobs``."""
        spec = {"lattice": self.lattice, "size": self.size, "metric": self.metric.spec(),
                "exclude_self": self.exclude_self}
        if self.lattice == "random":
            spec.update(n_sites=self.n_sites, seed=self.seed)
        if self.refine:
            spec["target_edge_length"] = self.edge_length / 100.0 * self.size
        return checked(spec, "cell")


class RangeItem(bpy.types.PropertyGroup):
    """One range of the Eq. 20 grading: a metric on ``[lo, hi]`` along the axis."""

    open_lo: BoolProperty(name="Open below", default=False, description="The range has no lower end")
    lo: FloatProperty(name="From", default=0.0, subtype="DISTANCE", unit="LENGTH",
                      description="Where the range starts along the axis (world coordinates)")
    open_hi: BoolProperty(name="Open above", default=False, description="The range has no upper end")
    hi: FloatProperty(name="To", default=0.0, subtype="DISTANCE", unit="LENGTH",
                      description="Where the range ends along the axis (world coordinates)")
    metric: PointerProperty(type=MetricSettings, description="The metric on this range")


class ControlSettings(bpy.types.PropertyGroup):
    """On an empty: a control point of the graded infill's metric field. Its location is the point; its
    rotation and scale turn and stretch the metric."""

    enabled: BoolProperty(name="StarVoronoi control point", default=False,
                          description="This empty controls the graded infill's metric at its location")
    random_radii: BoolProperty(name="Random radii", default=False,
                               description="Multiply each vertex radius of this point's metric by a random factor")
    radius_min: FloatProperty(name="Min", default=0.6, min=0.05, description="Smallest random radius factor")
    radius_max: FloatProperty(name="Max", default=1.4, min=0.05, description="Largest random radius factor")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the random radii")


class InfillSettings(bpy.types.PropertyGroup):
    source: EnumProperty(name="Source", items=[("PANEL", "Panel", "Settings below"),
                                               ("CONFIG", "Config file", "A grading TOML (starvoronoi grade)")],
                         default="PANEL", description="Where the infill's settings come from")
    config_file: StringProperty(name="Config", subtype="FILE_PATH", default="",
                                description="A grading configuration (TOML), as for 'starvoronoi grade'")
    config_domain: EnumProperty(name="Part", items=[("ACTIVE", "Active object", "Fill the active mesh object"),
                                                    ("CONFIG", "From the config", "The config's own domain")],
                                default="ACTIVE", description="Which part the config file's infill fills")
    out_dir: StringProperty(name="Output folder", subtype="DIR_PATH", default="",
                            description="Where a config file's run keeps its files (result.json, shell, "
                                        "stiffness); empty: a temporary folder, removed after the bake")
    mode: EnumProperty(name="Mode", items=[("BOUNDED", "Bounded diagram", "One metric, closed cells"),
                                           ("GRADED", "Graded infill", "A metric field over the part")],
                       default="BOUNDED", description="One metric everywhere, or a metric that varies over the part")
    layout_kind: EnumProperty(name="Sites", items=[("random", "Random", "Random sites inside the part (seeded)"),
                                                   ("lattice", "Lattice", "A lattice of sites clipped to the part")],
                              default="random", description="How the sites are placed")
    count: IntProperty(name="Count", default=20, min=1, max=100000, description="How many random sites")
    lattice: EnumProperty(name="Lattice", items=LATTICES[:3], default="bcc", description="The lattice of the sites")
    cell_size: FloatProperty(name="Cell size", default=0.5, min=1e-6, subtype="DISTANCE", unit="LENGTH",
                             description="Side of the lattice's cubic cell")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the random sites")
    metric: PointerProperty(type=MetricSettings, description="The metric (bounded diagram) or its shape (graded)")
    field: EnumProperty(name="Field", items=[("RANGES", "Position ranges", "Eq. 20: metrics on ranges of an axis"),
                                             ("EMPTIES", "Control empties", "Empties marked as control points")],
                        default="RANGES", description="How the metric varies over the part")
    axis: EnumProperty(name="Axis", items=[("x", "X", "World X"), ("y", "Y", "World Y"), ("z", "Z", "World Z")],
                       default="x", description="The axis the ranges lie along")
    ranges: CollectionProperty(type=RangeItem, description="Metrics on ranges of the axis, blended in between")
    range_index: IntProperty(default=0, description="The selected range")
    power: FloatProperty(name="Power", default=2.0, min=0.1, description="Shepard weights 1/distance^power")
    exclusion: EnumProperty(name="Exclusion", items=EXCLUSIONS, default="same_metric",
                            description="Which faces between cells are dropped")
    skin: BoolProperty(name="Skin", default=True, description="Keep the part's boundary")
    structure: EnumProperty(name="Structure", items=INFILL_STRUCTURES, default="shell",
                            description="Bake the infill's walls, its Voronoi edges as struts, or both")
    strut_radius: FloatProperty(name="Strut radius", default=0.01, min=1e-6, subtype="DISTANCE", unit="LENGTH",
                                description="Radius of the struts (the skin is as thick as their diameter)")


class MechanicsSettings(bpy.types.PropertyGroup):
    direction: FloatVectorProperty(name="Direction", subtype="XYZ", size=3, default=(1.0, 0.0, 0.0),
                                   description="The stretch direction (any length)")
    max_strain: FloatProperty(name="Max strain", default=0.1, min=-0.9, max=2.0,
                              description="The last step's strain (negative: compression)")
    steps: IntProperty(name="Steps", default=10, min=1, max=200, description="Strain steps up to the max strain")
    frame_step: IntProperty(name="Frames per step", default=5, min=1,
                            description="Frames between the shape keys of consecutive steps")
    material: PointerProperty(type=MaterialSettings, description="The shell material")
    profile_directions: IntProperty(name="Directions", default=64, min=4, max=2000,
                                    description="Stretch directions, spread evenly over the sphere")
    profile_strain: FloatProperty(name="Strain", default=0.01, min=1e-5, max=0.5,
                                  description="The strain of each direction's stretch test")
    profile_linear: BoolProperty(name="Linear", default=False,
                                 description="Small-strain energies from the elasticity tensor (fast)")
    target: EnumProperty(name="Target", items=[("MEAN", "Isotropic (mean)", "The mean energy in every direction"),
                                               ("VALUE", "Energy", "A given energy in every direction")],
                         default="MEAN", description="The profile the deviation colours compare with")
    # Blender has no energy unit: the label keeps it
    target_energy: FloatProperty(name="Target energy (J)", default=1e-3, min=0.0, precision=6,
                                 description="The energy every direction should have, in J")
    profile_radius: FloatProperty(name="Radius", default=0.01, min=1e-6, subtype="DISTANCE", unit="LENGTH",
                                  precision=4, description="Display radius of the largest energy")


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
                         default="PANEL", description="Where the design run's settings come from")
    config_file: StringProperty(name="Config", subtype="FILE_PATH", default="",
                                description="A design configuration (TOML), as for 'starvoronoi optimize'")
    name: StringProperty(name="Name", default="design", description="The run's name (and the result object's)")
    objective: EnumProperty(name="Objective", items=OBJECTIVES, default="profile", description="What the run minimizes")
    target: EnumProperty(name="Target", items=[("isotropic", "Isotropic", "The same energy in every direction"),
                                               ("axial", "Axial", "Stiffer along one axis"),
                                               ("cubic", "Cubic", "Cubic symmetry")], default="isotropic",
                         description="The stiffness profile to reach")
    amplitude: FloatProperty(name="Amplitude", default=1.0,
                             description="How strongly the target varies over directions")
    directions: IntProperty(name="Directions", default=30, min=2, max=500,
                            description="Directions the profile objective samples")
    model: EnumProperty(name="Model", items=[("linear", "Linear", "Elasticity tensor (fast)"),
                                             ("nonlinear", "Nonlinear", "Stretch tests")], default="linear",
                        description="How the energies are computed")
    strain: FloatProperty(name="Strain", default=0.01, min=1e-4, max=0.5, description="The stretch tests' strain")
    poisson_ratio: FloatProperty(name="Target Poisson's ratio", default=-0.7, min=-1.0, max=0.5,
                                 description="The Poisson's ratio the auxetic objectives aim at")
    sites: IntProperty(name="Sites", default=3, min=1, max=16, description="Sites of the designed cell")
    symmetry: EnumProperty(name="Symmetry", items=SYMMETRIES, default="none",
                           description="Only the first sites are free, the others their images (eps_y = eps_z)")
    shape: EnumProperty(name="Metric", items=SHAPES, default="icosahedron",
                        description="The metric shape of every site")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the initial design")
    size: FloatProperty(name="Cell size", default=0.01, min=1e-6, subtype="DISTANCE", unit="LENGTH", precision=4,
                        step=0.1, description="Side of the designed cubic cell")
    max_iterations: IntProperty(name="Iterations", default=20, min=0, max=5000,
                                description="The most optimizer iterations (0: evaluate the initial design only)")
    algorithm: EnumProperty(name="Optimizer", items=OPTIMIZERS, default="mma", description="The optimizer")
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
    cell: PointerProperty(type=CellSettings, description="Unit cell settings")
    infill: PointerProperty(type=InfillSettings, description="Infill settings")
    mechanics: PointerProperty(type=MechanicsSettings, description="Mechanics settings")
    optimize: PointerProperty(type=OptimizeSettings, description="Inverse-design settings")


def metric_spec(shape, seed, euler, scale, radius_range=None):
    """The metric spec (``starvoronoi.specs.MetricSpec``, checked against the schema) of a shape, its seed,
    Euler angles (or ``"random"``), per-axis stretch (left out when 1) and random radius factors (or None)."""
    spec = {"shape": shape, "seed": seed, "euler": euler}
    if any(abs(s - 1.0) > 1e-9 for s in scale):
        spec["scale"] = scale
    if radius_range is not None:
        spec["radii"] = {"random": sorted(radius_range)}
    return checked(spec, "metric")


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
    checked(layout, "layout")
    structure = {} if s.structure == "shell" else {"structure": s.structure, "strut_radius": s.strut_radius}
    if s.mode == "BOUNDED":
        return {"layout": layout, "field": {"kind": "constant", "metric": s.metric.spec()},
                "exclusion": "none", "skin": True, **structure}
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
            metric = metric_spec(s.metric.shape, control.seed, empty_euler(empty), empty_scale(empty),
                                 (control.radius_min, control.radius_max) if control.random_radii else None)
            points.append({"at": list(empty.matrix_world.translation), "metric": metric})
        field = {"kind": "points", "power": s.power, "points": points}
    return {"layout": layout, "field": field, "exclusion": s.exclusion, "skin": s.skin, **structure}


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
    bpy.types.Scene.starvoronoi = PointerProperty(type=SceneSettings, description="StarVoronoi settings")
    bpy.types.Object.starvoronoi_control = PointerProperty(type=ControlSettings,
                                                           description="StarVoronoi control point settings")


def unregister_properties():
    del bpy.types.Object.starvoronoi_control
    del bpy.types.Scene.starvoronoi
