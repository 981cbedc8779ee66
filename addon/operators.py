"""Operators ``bpy.ops.starvoronoi.*``.

Every compute operator is a :class:`JobOperator`: ``prepare`` turns the panel settings into a job request,
the job runs in the backend (:mod:`.client`), and ``apply`` turns its result files into Blender data. From
the UI (``invoke``) the operator is modal: a window-manager timer polls the job, progress shows in the
status bar and the panel, Esc or the Cancel button stops it. From scripts and in background mode
(``execute``) it waits for the job, printing progress. Whatever fails — bad settings, a backend error, a
vanished backend process — ends as an operator report in the panels' words, never as a traceback only.

Job operators are not registered for redo: "Adjust Last Operation" and "Repeat Last" would re-run them
through ``execute``, which waits for the job and blocks Blender without Esc. Each click (``invoke``) runs
its job modally; a finished job is one undo step.
"""

import shutil
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from . import client, meshdata, preferences, properties, scene_objects

ACTIVE_JOBS = []
"""The running jobs, for the panel and the Cancel operator."""

POLL_INTERVAL = 0.1
"""Seconds between polls of a running job."""


def cancel_jobs(job_id=""):
    """Ask the running jobs (or the one with ``job_id``) to stop; returns how many were asked."""
    chosen = [job for job in ACTIVE_JOBS if not job_id or job.id == job_id]
    for job in chosen:
        job.cancel()
    return len(chosen)


def interactive(context):
    """Whether the operator runs in a UI with a window (modal), not in background mode or a script without one."""
    return not bpy.app.background and context.window is not None


def _redraw(context):
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type in ("VIEW_3D", "STATUSBAR"):
                area.tag_redraw()


class JobOperator:
    """Mixin of the compute operators (module notes). Subclasses define ``prepare`` and ``apply``."""

    bl_options = {"UNDO"}  # no REGISTER: redo would block (module notes)

    def prepare(self, context):
        """``(kind, params, inputs)`` of the job, or raise ``ValueError`` saying what is missing."""
        raise NotImplementedError

    def apply(self, context, result):
        """Build Blender data from ``result`` (``files``, ``summary``); return a one-line report."""
        raise NotImplementedError

    def apply_partial(self, context, result):
        """What to do with the partial result of a cancelled job (default: nothing); a report or None."""
        return None

    def out_dir(self, context):
        """Where the job writes its files; None: a temporary folder removed afterwards."""
        return None

    # ------------------------------------------------------------------ running

    def _start(self, context):
        self._work = Path(tempfile.mkdtemp(prefix="starvoronoi-blender-"))
        try:
            kind, params, inputs = self.prepare(context)
        except ValueError as error:
            self.report({"ERROR"}, str(error))
            shutil.rmtree(self._work, ignore_errors=True)
            return False
        chosen = self.out_dir(context)
        params = properties.tidy(params)
        self._job = preferences.start_job(kind, params, inputs, str(chosen or self._work / "out"), context)
        ACTIVE_JOBS.append(self._job)
        return True

    def _finish(self, context):
        job = self._job
        if job in ACTIVE_JOBS:
            ACTIVE_JOBS.remove(job)
        job.close()
        try:
            if job.state == client.DONE:
                try:
                    message = self.apply(context, job.result)
                except (ValueError, KeyError, OSError) as error:
                    self.report({"ERROR"}, f"starvoronoi {job.kind}: could not use the result: {error}")
                    return {"CANCELLED"}
                if job.warnings:
                    warnings = properties.ui_message("; ".join(job.warnings))
                    self.report({"WARNING"}, f"starvoronoi {job.kind}: {message}; {warnings}")
                else:
                    self.report({"INFO"}, f"starvoronoi {job.kind}: {message}")
                return {"FINISHED"}
            if job.state == client.CANCELLED:
                message = self.apply_partial(context, job.result) if job.result.get("files") else None
                self.report({"WARNING"}, f"starvoronoi {job.kind}: cancelled" + (f"; {message}" if message else ""))
                return {"FINISHED"} if message else {"CANCELLED"}
            self.report({"ERROR"}, f"starvoronoi {job.kind}: {properties.ui_message(job.error)}")
            return {"CANCELLED"}
        finally:
            shutil.rmtree(self._work, ignore_errors=True)

    def execute(self, context):
        if not self._start(context):
            return {"CANCELLED"}
        shown = None
        while self._job.poll() == client.RUNNING:
            if self._job.message != shown:
                shown = self._job.message
                fraction = self._job.fraction
                print(f"starvoronoi {self._job.kind}: " + (f"{fraction:4.0%} " if fraction is not None else "") + shown)
            time.sleep(POLL_INTERVAL / 2)
        return self._finish(context)

    def invoke(self, context, event):
        if not interactive(context):
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(POLL_INTERVAL, window=context.window)
        wm.progress_begin(0.0, 1.0)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._job.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = self._job.poll()
        job = self._job
        if state == client.RUNNING:
            context.window_manager.progress_update(job.fraction or 0.0)
            percent = f"{job.fraction:.0%} " if job.fraction is not None else ""
            context.workspace.status_text_set(f"starvoronoi {job.kind}: {percent}{job.message}  (Esc: cancel)")
            _redraw(context)
            return {"PASS_THROUGH"}
        self._stop_modal(context)
        return self._finish(context)

    def cancel(self, context):
        """Blender cancels the modal operator (e.g. a file is loaded): stop the job."""
        self._job.cancel()
        self._stop_modal(context)
        self._job.close()
        if self._job in ACTIVE_JOBS:
            ACTIVE_JOBS.remove(self._job)
        shutil.rmtree(self._work, ignore_errors=True)

    def _stop_modal(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        _redraw(context)


def _active_cell(context):
    """The active object and its cell spec; ``ValueError`` if it is not a starvoronoi unit cell."""
    obj = context.active_object
    spec = scene_objects.cell_spec_of(obj)
    if spec is None:
        raise ValueError("the active object is not a starvoronoi unit cell: build one in the Unit cell panel")
    return obj, spec


def _shell_only(obj, what):
    """``ValueError`` for a strut or hybrid cell: ``what`` runs on shells only."""
    structure = scene_objects.structure_of(obj).get("structure")
    if structure == "hybrid":
        raise ValueError(f"{what} runs on shell cells; {obj.name} is a hybrid (walls and struts; its Stretch "
                         "test runs both). Build the cell with Structure 'Shell'")
    if structure:
        raise ValueError(f"{what} runs on shell cells; {obj.name} shows struts (the strut solid is printable "
                         "as it is: File > Export). Build the cell with Structure 'Shell'")


class CellOperator(JobOperator):
    """A job on the active unit cell: clickable only when there is one."""

    @classmethod
    def poll(cls, context):
        if scene_objects.cell_spec_of(context.active_object) is None:
            cls.poll_message_set("Make a StarVoronoi unit cell the active object (Unit cell panel > Build unit cell)")
            return False
        return True


class STARVORONOI_OT_unit_cell(JobOperator, bpy.types.Operator):
    """Build a periodic unit cell's shell and show a k x k x k tiling of it"""

    bl_idname = "starvoronoi.unit_cell"
    bl_label = "Build unit cell"

    replace: BoolProperty(name="Replace active cell", default=False,
                          description="Put the new mesh into the active cell object")

    def prepare(self, context):
        settings = context.scene.starvoronoi.cell
        self._spec, self._tiles = properties.tidy(settings.spec()), settings.tiles
        self._structure = settings.structure_params()
        return "unit_cell", {"cell": self._spec, "tiles": self._tiles, **self._structure}, {}

    def apply(self, context, result):
        settings = context.scene.starvoronoi.cell
        arrays = scene_objects.load_arrays(result["files"]["mesh"])
        target = None
        if self.replace and scene_objects.cell_spec_of(context.active_object) is not None:
            target = context.active_object
        kind = self._structure.get("structure", "cell")
        name = f"SV {kind} {settings.lattice} {settings.metric.shape}"
        scene_objects.cell_object(context, name, arrays, self._spec, self._tiles, target, self._structure)
        s = result["summary"]
        struts = ""
        if kind == "struts":
            struts = f", {s['struts']} struts, relative density {s['relative_density']:.4f}"
        elif kind == "hybrid":
            struts = f", {s['struts']} struts on the walls, strut density {s['strut_density']:.4f}"
        return (f"{s['vertices']} vertices, {s['triangles']} triangles ({s['sites']} sites{struts}); "
                f"{s['connectivity']}")


class STARVORONOI_OT_infill(JobOperator, bpy.types.Operator):
    """Fill the active mesh object with a bounded Voronoi diagram or a graded infill, baked as a new object"""

    bl_idname = "starvoronoi.infill"
    bl_label = "Bake infill"

    @classmethod
    def poll(cls, context):
        settings = context.scene.starvoronoi.infill
        if settings.source == "CONFIG" and settings.config_domain == "CONFIG":
            return True
        if part_to_fill(context) is None:
            cls.poll_message_set("Make the closed mesh object to fill the active object")
            return False
        return True

    def prepare(self, context):
        settings = context.scene.starvoronoi.infill
        use_domain = settings.source == "PANEL" or settings.config_domain == "ACTIVE"
        inputs = {}
        domain = part_to_fill(context) if use_domain else None
        if use_domain:
            if domain is None:
                raise ValueError("make the (closed) mesh object to fill the active object")
            vertices, triangles = scene_objects.domain_arrays(context, domain)
            inputs["domain"] = str(self._work / "domain.npz")
            np.savez(inputs["domain"], vertices=vertices, faces=triangles)
        self._domain_name = domain.name if use_domain else None
        active = context.active_object
        self._previous = active.name if scene_objects.infill_domain_of(active) is not None else None
        if settings.source == "CONFIG":
            if not settings.config_file:
                raise ValueError("choose a grading config file (TOML)")
            self._graded = True
            return "grade", {"config_file": bpy.path.abspath(settings.config_file)}, inputs
        self._graded = settings.mode == "GRADED"
        return "infill", properties.infill_params(context.scene), inputs

    def out_dir(self, context):
        settings = context.scene.starvoronoi.infill
        if settings.source == "CONFIG" and settings.out_dir:
            return Path(bpy.path.abspath(settings.out_dir))
        return None

    def apply(self, context, result):
        arrays = scene_objects.load_arrays(result["files"]["infill"])
        name = f"{self._domain_name or result['summary'].get('name', 'part')} infill"
        previous = bpy.data.objects.get(self._previous) if self._previous else None
        scene_objects.infill_object(context, name, arrays, self._graded, self._domain_name, target=previous,
                                    structure=result["summary"].get("structure"))
        domain = bpy.data.objects.get(self._domain_name) if self._domain_name else None
        if domain is not None:
            domain.display_type = "WIRE"
        s = result["summary"]
        kept = f"; files in {s['out_dir']}" if self.out_dir(context) is not None and "out_dir" in s else ""
        return f"{s.get('sites')} cells, {len(arrays['vertices'])} vertices, {len(arrays['triangles'])} triangles{kept}"


def part_to_fill(context):
    """The mesh object an infill fills: the active one, or the part of the active infill result (baking
    again with the result selected re-bakes its part)."""
    active = context.active_object
    if active is None or active.type != "MESH":
        return None
    source = scene_objects.infill_domain_of(active)
    if source is not None:
        return source
    return active


class STARVORONOI_OT_stretch_test(CellOperator, bpy.types.Operator):
    """Stretch test of the active unit cell: one shape key per strain step, keyframed as an animation"""

    bl_idname = "starvoronoi.stretch_test"
    bl_label = "Stretch test"

    def prepare(self, context):
        obj, spec = _active_cell(context)
        self._object_name = obj.name
        tiles = int(obj.get(scene_objects.TILES_PROPERTY, 1))
        params = properties.stretch_params(context.scene.starvoronoi.mechanics, spec, tiles)
        return "stretch", {**params, **scene_objects.structure_of(obj)}, {}

    def apply(self, context, result):
        obj = bpy.data.objects.get(self._object_name)
        if obj is None:
            raise ValueError(f"the object {self._object_name!r} is gone")
        arrays = scene_objects.load_arrays(result["files"]["deformation"])
        positions = arrays["positions"]
        count = len(obj.data.vertices)
        if positions.shape[1] != count:
            raise ValueError(f"{obj.name} has {count} vertices, the backend's cell {positions.shape[1]}: "
                             "rebuild the cell")
        rest = np.empty(3 * count, dtype=np.float32)
        obj.data.vertices.foreach_get("co", rest)
        scale = meshdata.applied_scale(rest.reshape(-1, 3), arrays["rest"])
        if scale is None:
            raise ValueError(f"{obj.name}'s vertices moved since the cell was built (other than by a uniform "
                             "scale): rebuild it")
        scene = context.scene
        mechanics = scene.starvoronoi.mechanics
        keys = scene_objects.add_strain_shape_keys(obj, arrays["strains"], scale * positions, scene.frame_start,
                                                   mechanics.frame_step)
        scene.frame_end = scene.frame_start + mechanics.frame_step * len(keys)
        s = result["summary"]
        return f"{len(keys)} strain steps up to {arrays['strains'][-1]:.4g}, frames {scene.frame_start}-{scene.frame_end}; {s['message']}"


class STARVORONOI_OT_stiffness_profile(CellOperator, bpy.types.Operator):
    """Stiffness profile of the active unit cell as a sphere mesh scaled by the energy U(d), coloured by
    the deviation from the target"""

    bl_idname = "starvoronoi.stiffness_profile"
    bl_label = "Stiffness profile"

    def prepare(self, context):
        obj, spec = _active_cell(context)
        _shell_only(obj, "the stiffness profile")
        self._object_name = obj.name
        self._location = tuple(obj.matrix_world.translation)
        self._offset = max(obj.dimensions) if obj.dimensions.length > 0 else 0.0
        return "profile", properties.profile_params(context.scene.starvoronoi.mechanics, spec), {}

    def apply(self, context, result):
        mechanics = context.scene.starvoronoi.mechanics
        arrays = scene_objects.load_arrays(result["files"]["profile"])
        x, y, z = self._location
        location = (x + self._offset + 1.5 * mechanics.profile_radius, y, z)
        scene_objects.profile_object(context, f"{self._object_name} profile", arrays, mechanics.profile_radius,
                                     location)
        s = result["summary"]
        warn = f", {s['not_converged']} directions did not converge" if s["not_converged"] else ""
        return (f"{s['directions']} directions, U {s['min_energy']:.4g}-{s['max_energy']:.4g} J, deviation from "
                f"the target rms {s['rms_deviation']:.3g}, max {s['max_deviation']:.3g}{warn}")


class STARVORONOI_OT_make_printable(CellOperator, bpy.types.Operator):
    """Thicken the active unit cell, tiling or infill (with its part's skin) into one watertight printable
    solid, a new object beside it"""

    bl_idname = "starvoronoi.make_printable"
    bl_label = "Make printable"

    thickness: FloatProperty(name="Wall thickness", default=0.0, min=0.0, subtype="DISTANCE", unit="LENGTH",
                             description="Wall thickness (m); 0: the Mechanics material's thickness")
    chamfer: FloatProperty(name="Chamfer", default=0.0, min=0.0, subtype="DISTANCE", unit="LENGTH",
                           description="Chamfer leg at the junctions (m); 0: sharp")

    @classmethod
    def poll(cls, context):
        if scene_objects.infill_domain_of(context.active_object) is not None:
            return True
        if scene_objects.cell_spec_of(context.active_object) is None:
            cls.poll_message_set("Make a StarVoronoi unit cell, or an infill baked from a part in the scene, the "
                                 "active object")
            return False
        return True

    def prepare(self, context):
        thickness = self.thickness or context.scene.starvoronoi.mechanics.material.thickness
        part = scene_objects.infill_domain_of(context.active_object)
        if part is not None:
            return self._prepare_infill(context, context.active_object, part, thickness)
        obj, spec = _active_cell(context)
        _shell_only(obj, "Make printable")
        self._object_name, self._in_world = obj.name, False
        self._tiles = int(obj.get(scene_objects.TILES_PROPERTY, 1))
        return "printable", {"cell": spec, "tiles": self._tiles, "thickness": thickness,
                             "chamfer": self.chamfer}, {}

    def _prepare_infill(self, context, obj, part, thickness):
        """The job of an infill object: its world-space mesh and its part's (the skin is the part's)."""
        if self.chamfer:
            raise ValueError("the chamfer is for unit cells; an infill's junctions stay sharp")
        structure = scene_objects.structure_of(obj).get("structure")
        if structure:
            raise ValueError(f"Make printable thickens an infill's walls; {obj.name} is a {structure} infill "
                             "(its struts are a solid already: bake a Shell infill to thicken its walls)")
        self._object_name, self._in_world = obj.name, True
        inputs = {"infill": str(self._work / "infill.npz"), "domain": str(self._work / "domain.npz")}
        vertices, triangles = scene_objects.domain_arrays(context, obj)
        np.savez(inputs["infill"], vertices=vertices, triangles=triangles)
        vertices, triangles = scene_objects.domain_arrays(context, part)
        np.savez(inputs["domain"], vertices=vertices, faces=triangles)
        return "printable", {"thickness": thickness}, inputs

    def apply(self, context, result):
        source = bpy.data.objects.get(self._object_name)
        if source is None:
            raise ValueError(f"the object {self._object_name!r} is gone")
        arrays = scene_objects.load_arrays(result["files"]["solid"])
        obj = scene_objects.printable_object(context, f"{source.name} printable", arrays, source,
                                             result["summary"], in_world=self._in_world)
        s = result["summary"]
        return (f"{obj.name}: {s['triangles']} triangles, relative density {s['relative_density']:.4f}, "
                f"{s['bodies']} bod{'y' if s['bodies'] == 1 else 'ies'}, {s['trapped_voids']} trapped voids")


class STARVORONOI_OT_optimize(JobOperator, bpy.types.Operator):
    """Run an inverse-design job; the best design becomes a cell object"""

    bl_idname = "starvoronoi.optimize"
    bl_label = "Optimize"

    def prepare(self, context):
        settings = context.scene.starvoronoi.optimize
        if settings.source == "CONFIG":
            if not settings.config_file:
                raise ValueError("choose a design config file (TOML)")
            params = {"config_file": bpy.path.abspath(settings.config_file)}
        else:
            params = {"config": settings.config()}
        params.update(resume=settings.resume, tiles=context.scene.starvoronoi.cell.tiles)
        return "optimize", params, {}

    def out_dir(self, context):
        folder = context.scene.starvoronoi.optimize.out_dir
        return Path(bpy.path.abspath(folder)) if folder else None

    def _cell(self, context, result, what):
        settings = context.scene.starvoronoi
        arrays = scene_objects.load_arrays(result["files"]["mesh"])
        s = result["summary"]
        target = None
        if settings.optimize.replace and scene_objects.cell_spec_of(context.active_object) is not None:
            target = context.active_object
        obj = scene_objects.cell_object(context, f"SV {settings.optimize.name or 'design'}", arrays, s["cell"],
                                        s["tiles"], target)
        scene_objects.set_design_report(obj, {key: s[key] for key in ("stiffness_per_weight", "thickness") if key in s})
        return (f"{what}: objective {s['objective_initial']:.4g} -> {s['objective_final']:.4g} after "
                f"{s['iterations']} iterations ({s['stop_reason']})")

    def apply(self, context, result):
        return self._cell(context, result, "done")

    def apply_partial(self, context, result):
        return self._cell(context, result, "best design so far")


class STARVORONOI_OT_cancel_job(bpy.types.Operator):
    """Stop the running starvoronoi job(s)"""

    bl_idname = "starvoronoi.cancel_job"
    bl_label = "Cancel job"

    job_id: StringProperty(name="Job", default="", description="Empty: every running job")

    def execute(self, context):
        count = cancel_jobs(self.job_id)
        self.report({"INFO"}, f"asked {count} job(s) to stop" if count else "no job is running")
        return {"FINISHED"}


class STARVORONOI_OT_add_control_point(bpy.types.Operator):
    """Add an empty at the 3D cursor that controls the graded infill's metric (its rotation and scale
    turn and stretch the metric there)"""

    bl_idname = "starvoronoi.add_control_point"
    bl_label = "Add control point"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        empty = scene_objects.new_object(context, "SV control", None)
        empty.empty_display_type = "SPHERE"
        empty.empty_display_size = 0.2
        empty.location = context.scene.cursor.location
        empty.starvoronoi_control.enabled = True
        settings = context.scene.starvoronoi.infill
        settings.mode, settings.field = "GRADED", "EMPTIES"
        return {"FINISHED"}


class STARVORONOI_OT_range_edit(bpy.types.Operator):
    """Add a range to the graded field, or remove the selected one"""

    bl_idname = "starvoronoi.range_edit"
    bl_label = "Edit ranges"
    bl_options = {"REGISTER", "UNDO"}

    action: EnumProperty(name="Action", items=[("ADD", "Add", "Add a range after the last one"),
                                               ("REMOVE", "Remove", "Remove the selected range")],
                         default="ADD", description="Add a range or remove the selected one")

    def execute(self, context):
        settings = context.scene.starvoronoi.infill
        if self.action == "ADD":
            item = settings.ranges.add()
            if len(settings.ranges) > 1:  # start after the previous range
                previous = settings.ranges[-2]
                item.lo = item.hi = (previous.lo if previous.open_hi else previous.hi) + 1.0
            settings.range_index = len(settings.ranges) - 1
        elif 0 <= settings.range_index < len(settings.ranges):
            settings.ranges.remove(settings.range_index)
            settings.range_index = max(0, settings.range_index - 1)
        return {"FINISHED"}


classes = (STARVORONOI_OT_unit_cell, STARVORONOI_OT_infill, STARVORONOI_OT_stretch_test,
           STARVORONOI_OT_stiffness_profile, STARVORONOI_OT_make_printable, STARVORONOI_OT_optimize,
           STARVORONOI_OT_cancel_job,
           STARVORONOI_OT_add_control_point, STARVORONOI_OT_range_edit)


def stop_all():
    """Cancel and release every running job and stop the backend processes (on unregister)."""
    for job in list(ACTIVE_JOBS):
        job.cancel()
        job.close()
    ACTIVE_JOBS.clear()
    client.shutdown_backends()
