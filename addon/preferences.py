"""Add-on preferences: where the backend runs."""

import sys

import bpy

from . import client

# Jobs small enough to run in Blender's own process when starvoronoi imports there.
IN_PROCESS_KINDS = ("unit_cell",)


class StarvoronoiPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    python_path: bpy.props.StringProperty(
        name="Backend interpreter",
        description="Python interpreter that has the starvoronoi package (empty: Blender's own Python)",
        subtype="FILE_PATH",
        default="",
    )
    backend_path: bpy.props.StringProperty(
        name="Backend source path",
        description="Folder added to the backend's Python path, e.g. a checkout's 'backend' folder (optional)",
        subtype="DIR_PATH",
        default="",
    )
    in_process: bpy.props.EnumProperty(
        name="Small jobs",
        description="Where small interactive jobs (unit cells) run",
        items=[
            ("AUTO", "In Blender if possible", "In Blender's Python when starvoronoi imports there, else in the backend"),
            ("NEVER", "Always in the backend", "Every job runs in a separate backend process"),
        ],
        default="AUTO",
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "python_path")
        layout.label(text=f"In use: {interpreter(self)}")
        layout.prop(self, "backend_path")
        layout.prop(self, "in_process")
        jobs = client.in_process_backend(bpy.path.abspath(self.backend_path))
        layout.label(text="starvoronoi imports in Blender's Python" if jobs else
                     "starvoronoi does not import in Blender's Python: jobs run in the backend interpreter")


class _Defaults:
    """The preference values when the add-on was registered without Blender's add-on machinery (scripts, tests)."""

    python_path = ""
    backend_path = ""
    in_process = "AUTO"


DEFAULTS = _Defaults()


def get(context=None):
    """The add-on preferences (or :data:`DEFAULTS` when they are not available)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else DEFAULTS


def interpreter(prefs):
    """The backend interpreter to use: the configured one, else the current one."""
    return bpy.path.abspath(prefs.python_path) if prefs.python_path else sys.executable


def start_job(kind, params, inputs=None, out_dir=None, context=None):
    """A running :class:`client.Job` in the process the preferences choose for this kind."""
    prefs = get(context)
    backend_path = bpy.path.abspath(prefs.backend_path) if prefs.backend_path else ""
    if kind in IN_PROCESS_KINDS and prefs.in_process == "AUTO":
        jobs = client.in_process_backend(backend_path)
        if jobs is not None:
            return client.ThreadJob(kind, params, inputs, out_dir, jobs_module=jobs)
    return client.ProcessJob(kind, params, inputs, out_dir, python=interpreter(prefs), backend_path=backend_path)


classes = (StarvoronoiPreferences,)
