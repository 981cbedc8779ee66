"""Shared set-up of the add-on tests: a scratch Blender user folder, the repository on sys.path, helpers.

Imported before ``bpy``: Blender reads ``BLENDER_USER_RESOURCES`` when it starts, so preferences and
installed extensions of the tests never touch the real user folder.
"""

import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="starvoronoi-blender-user-"))
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

ADDON = "addon"
"""The add-on's module name when enabled from the repository (installed, it is bl_ext.<repo>.starvoronoi)."""


def import_bpy():
    """``bpy``; skips the calling test module only on a Python the bpy 4.5 wheel is not built for.

    On Python 3.11 the wheel is a dev dependency, so a missing ``bpy`` fails the tests instead of skipping them.
    """
    if sys.version_info[:2] != (3, 11):
        import pytest

        pytest.skip("the bpy 4.5 wheel exists for Python 3.11 only", allow_module_level=True)
    import bpy

    return bpy
