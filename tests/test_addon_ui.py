"""The interactive side of the add-on, which background mode never runs: panel drawing and the modal
job loop (timer polling, status bar, progress, Esc), driven with recording stand-ins for Blender's UI."""

import time
from types import SimpleNamespace

import addon_support  # noqa: F401  (before bpy)
import pytest

bpy = addon_support.import_bpy()
import addon_utils  # noqa: E402

ADDON = addon_support.ADDON


@pytest.fixture(scope="module")
def addon():
    module = addon_utils.enable(ADDON, default_set=True, handle_error=None)
    yield module
    addon_utils.disable(ADDON, default_set=True)


class OperatorProperties:
    """What ``layout.operator`` returns: only the operator's own properties may be set."""

    def __init__(self, idname):
        module, name = idname.split(".")
        self.__dict__["_names"] = set(getattr(getattr(bpy.ops, module), name).get_rna_type().properties.keys())

    def __setattr__(self, name, value):
        assert name in self._names, f"operator has no property {name!r}"
        self.__dict__[name] = value


class Layout:
    """A stand-in for ``bpy.types.UILayout`` that checks every property, operator and list it is given."""

    def __init__(self, log):
        self.log = log

    def _child(self, *args, **kwargs):
        return Layout(self.log)

    row = column = box = split = _child

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties.keys(), f"{data.bl_rna.identifier} has no property {name!r}"
        self.log.append(("prop", name))

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(bpy.types, f"{module.upper()}_OT_{name}"), idname
        self.log.append(("operator", idname))
        return OperatorProperties(idname)

    def progress(self, factor=0.0, type="BAR", text=""):
        assert 0.0 <= factor <= 1.0
        self.log.append(("progress", text))

    def template_list(self, list_type, list_id, data, name, active_data, active_name, rows=5):
        assert hasattr(bpy.types, list_type)
        assert name in data.bl_rna.properties.keys() and active_name in active_data.bl_rna.properties.keys()
        self.log.append(("list", name))


def draw(panel, context):
    log = []
    panel.draw(SimpleNamespace(layout=Layout(log), draw_field=getattr(panel, "draw_field", None)), context)
    return log


def all_panels():
    from addon import panels

    return [cls for cls in panels.classes if issubclass(cls, bpy.types.Panel)]


def test_every_panel_draws_in_every_mode(addon):
    from addon import operators

    context = bpy.context
    settings = context.scene.starvoronoi
    states = [
        lambda: None,
        lambda: setattr(settings.cell, "lattice", "random"),
        lambda: setattr(settings.cell, "refine", True),
        lambda: setattr(settings.infill, "source", "CONFIG"),
        lambda: (setattr(settings.infill, "source", "PANEL"), setattr(settings.infill, "mode", "GRADED"),
                 settings.infill.ranges.add(), setattr(settings.infill, "layout_kind", "lattice")),
        lambda: (setattr(settings.infill, "field", "EMPTIES"), bpy.ops.starvoronoi.add_control_point()),
        lambda: setattr(settings.mechanics, "target", "VALUE"),
        lambda: (setattr(settings.optimize, "objective", "auxetic_l2"), setattr(settings.optimize, "source", "CONFIG")),
        lambda: (setattr(settings.optimize, "source", "PANEL"), setattr(settings.optimize, "target", "axial")),
    ]
    seen = set()
    for change in states:
        change()
        for panel in all_panels():
            seen.update(draw(panel, context))
    running = SimpleNamespace(id="job9", kind="stretch", fraction=0.25, message="strain 0.01 (1/4)")
    operators.ACTIVE_JOBS.append(running)
    try:
        seen.update(draw(next(p for p in all_panels() if p.__name__ == "STARVORONOI_PT_main"), context))
    finally:
        operators.ACTIVE_JOBS.remove(running)
    assert ("progress", "stretch: 25% strain 0.01 (1/4)") in seen
    assert ("operator", "starvoronoi.cancel_job") in seen and ("list", "ranges") in seen
    for idname in ("unit_cell", "infill", "stretch_test", "stiffness_profile", "make_printable", "optimize",
                   "add_control_point"):
        assert ("operator", f"starvoronoi.{idname}") in seen
    for obj in [o for o in context.scene.objects if o.name.startswith("SV control")]:
        bpy.data.objects.remove(obj)


def test_preferences_draw(addon):
    from addon import preferences

    prefs = bpy.context.preferences.addons[ADDON].preferences
    log = []
    stand_in = SimpleNamespace(layout=Layout(log), bl_rna=prefs.bl_rna, python_path="", backend_path="",
                               in_process="AUTO")
    preferences.StarvoronoiPreferences.draw(stand_in, bpy.context)
    assert {("prop", "python_path"), ("prop", "backend_path"), ("prop", "in_process")} <= set(log)
    assert ("label", "starvoronoi imports in Blender's Python") in log


# ------------------------------------------------------------------ the modal loop


class WindowManager:
    def __init__(self):
        self.timers, self.progress, self.handlers, self.windows = [], [], [], []

    def event_timer_add(self, interval, window=None):
        self.timers.append(object())
        return self.timers[-1]

    def event_timer_remove(self, timer):
        self.timers.remove(timer)

    def progress_begin(self, lo, hi):
        self.progress.append("begin")

    def progress_update(self, value):
        self.progress.append(value)

    def progress_end(self):
        self.progress.append("end")

    def modal_handler_add(self, operator):
        self.handlers.append(operator)


class Workspace:
    def __init__(self):
        self.status = []

    def status_text_set(self, text):
        self.status.append(text)


def stretch_operator(steps):
    from addon import operators

    class Stretch(operators.JobOperator):
        """The mixin's logic around a stretch job, with reports recorded instead of shown."""

        def __init__(self):
            self.reports = []

        def report(self, kinds, message):
            self.reports.append((set(kinds).pop(), message))

        def prepare(self, context):
            cell = {"lattice": "sc", "metric": {"shape": "octahedron"}, "exclude_self": False}
            return "stretch", {"cell": cell, "max_strain": 0.1, "steps": steps}, {}

        def apply(self, context, result):
            return f"{result['summary']['steps']} steps"

    return Stretch()


def modal_context():
    return SimpleNamespace(window=object(), window_manager=WindowManager(), workspace=Workspace(),
                           preferences=bpy.context.preferences)


def event(kind, value="NOTHING"):
    return SimpleNamespace(type=kind, value=value)


def run_modal(operator, context, until, timeout=300):
    """Feed timer events (and a mouse move now and then) until the operator leaves the modal state."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert operator.modal(context, event("MOUSEMOVE")) == {"PASS_THROUGH"}
        result = operator.modal(context, event("TIMER"))
        if result != {"PASS_THROUGH"}:
            return result
        until(operator)
        time.sleep(0.05)
    raise AssertionError("the modal operator never finished")


def test_modal_operator_polls_the_job_and_reports_progress(addon, monkeypatch):
    from addon import operators

    monkeypatch.setattr(operators, "interactive", lambda context: True)
    operator, context = stretch_operator(steps=3), modal_context()
    assert operator.invoke(context, event("LEFTMOUSE")) == {"RUNNING_MODAL"}
    wm = context.window_manager
    assert wm.handlers == [operator] and len(wm.timers) == 1 and operators.ACTIVE_JOBS == [operator._job]
    assert run_modal(operator, context, until=lambda op: None) == {"FINISHED"}
    assert operator.reports == [("INFO", "starvoronoi stretch: 3 steps")]
    assert wm.timers == [] and wm.progress[0] == "begin" and wm.progress[-1] == "end"
    assert all(0.0 <= p <= 1.0 for p in wm.progress[1:-1])
    texts = context.workspace.status
    assert texts[-1] is None and any(t and t.startswith("starvoronoi stretch:") and "Esc" in t for t in texts)
    assert operators.ACTIVE_JOBS == []


def test_escape_cancels_the_modal_job(addon, monkeypatch):
    from addon import operators

    monkeypatch.setattr(operators, "interactive", lambda context: True)
    operator, context = stretch_operator(steps=400), modal_context()
    assert operator.invoke(context, event("LEFTMOUSE")) == {"RUNNING_MODAL"}

    def escape_once_under_way(op):
        if op._job.extra.get("step", 0) >= 1 and op._job._cancel_time is None:
            assert op.modal(context, event("ESC", "PRESS")) == {"PASS_THROUGH"}

    assert run_modal(operator, context, until=escape_once_under_way) == {"CANCELLED"}
    assert operator.reports == [("WARNING", "starvoronoi stretch: cancelled")]
    assert context.window_manager.timers == [] and operators.ACTIVE_JOBS == []


# ------------------------------------------------------------------ what a user sees first


def every_property():
    """``(owner, identifier, property)`` of every setting the add-on defines: its property groups, its
    preferences and its operators' own properties."""
    from addon import operators, preferences, properties

    types = [cls.bl_rna for cls in properties.classes + preferences.classes]
    types += [getattr(bpy.ops.starvoronoi, cls.bl_idname.split(".")[1]).get_rna_type() for cls in operators.classes]
    inherited = {"rna_type", "name", "bl_idname"}  # Blender's own, documented there
    found = []
    for rna in types:
        for prop in rna.properties:
            if prop.identifier not in inherited or rna.identifier == "OptimizeSettings" and prop.identifier == "name":
                found.append((rna.identifier, prop.identifier, prop))
    return found


def test_every_setting_has_a_tooltip(addon):
    props = every_property()
    assert len(props) >= 90  # the issue counted 69 without one
    missing = [f"{owner}.{name}" for owner, name, prop in props if not prop.description.strip()]
    assert missing == []


def test_lengths_carry_blender_units_not_labels(addon):
    lengths = {(owner, name) for owner, name, prop in every_property()
               if prop.type == "FLOAT" and prop.unit == "LENGTH"}
    assert {("CellSettings", "size"), ("MaterialSettings", "thickness"), ("InfillSettings", "cell_size"),
            ("OptimizeSettings", "size"), ("MechanicsSettings", "profile_radius"), ("RangeItem", "lo")} <= lengths
    labelled = [f"{owner}.{name}: {prop.name}" for owner, name, prop in every_property()
                if any(unit in prop.name for unit in ("(m)", "(mm)", "(x size)", "(cm)"))]
    assert labelled == []
    settings = bpy.context.scene.starvoronoi
    assert settings.mechanics.material.spec()["thickness"] == pytest.approx(3e-4)  # stored in metres
    settings.cell.refine, settings.cell.edge_length = True, 10.0  # percent of the cell size
    assert settings.cell.spec()["target_edge_length"] == pytest.approx(0.1 * settings.cell.size)
    settings.cell.refine = False


def test_the_sidebar_tab_is_capitalised(addon):
    from addon import panels

    assert {cls.bl_category for cls in panels.classes if hasattr(cls, "bl_category")} == {"StarVoronoi"}


def test_mechanics_operators_need_a_cell(addon):
    scene = bpy.context.scene
    for obj in list(scene.objects):
        obj.select_set(False)
    bpy.context.view_layer.objects.active = None
    assert not bpy.ops.starvoronoi.stretch_test.poll() and not bpy.ops.starvoronoi.stiffness_profile.poll()
    assert not bpy.ops.starvoronoi.make_printable.poll()
    assert not bpy.ops.starvoronoi.infill.poll()
    assert bpy.ops.starvoronoi.unit_cell.poll() and bpy.ops.starvoronoi.optimize.poll()
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    try:
        assert bpy.ops.starvoronoi.infill.poll() and not bpy.ops.starvoronoi.stretch_test.poll()
        cube["starvoronoi_cell"] = '{"lattice": "bcc"}'
        assert bpy.ops.starvoronoi.stretch_test.poll() and bpy.ops.starvoronoi.stiffness_profile.poll()
        assert bpy.ops.starvoronoi.make_printable.poll()
    finally:
        bpy.data.objects.remove(cube)


def test_job_operators_are_not_redone_through_execute(addon):
    # "Adjust Last Operation" and "Repeat Last" re-run REGISTER operators through execute, which waits for
    # the job and blocks Blender: job operators are undoable steps, not registered for redo
    from addon import operators

    jobs = [cls for cls in operators.classes if issubclass(cls, operators.JobOperator)]
    assert len(jobs) == 6
    for cls in jobs:
        options = getattr(bpy.types, cls.__name__).bl_options
        assert "REGISTER" not in options and "UNDO" in options, cls.__name__


def test_optimize_panel_shows_the_design_figures(addon):
    from addon import scene_objects

    context = bpy.context
    mesh = bpy.data.meshes.new("SV figures")
    obj = bpy.data.objects.new("SV figures", mesh)
    context.scene.collection.objects.link(obj)
    context.view_layer.objects.active = obj
    try:
        scene_objects.set_design_report(obj, {"stiffness_per_weight": {
            "relative_density": 0.1, "specific_modulus": 0.26, "hs_specific_modulus": 0.52, "ratio_to_hs": 0.5,
            "e_min_over_e_max": 0.93}, "thickness": 2.4e-4})
        panel = next(p for p in all_panels() if p.__name__ == "STARVORONOI_PT_optimize")
        labels = [text for kind, text in draw(panel, context) if kind == "label"]
        assert labels == ["Final design: density 0.1000, E/(rho Es) 0.260", "HS bound 0.520: ratio 0.500",
                          "E_min/E_max 0.930", "Thickness 0.24 mm"]
        scene_objects.set_design_report(obj, {})
        assert scene_objects.design_report_of(obj) is None
    finally:
        bpy.data.objects.remove(obj)
