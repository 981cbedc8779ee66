"""The installable extension: ``python -m addon.build`` makes a valid .zip that installs and enables."""

import json
import os
import subprocess
import sys
import tomllib
import zipfile

import addon_support
import pytest

import starvoronoi as sv

pytest.importorskip("bpy")  # the build uses the extension tool of the bpy wheel

REPO = addon_support.REPO

INSTALL_SCRIPT = """
import json, sys
import bpy, addon_utils
bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo="user_default", enable_on_install=True)
module = "bl_ext.user_default.starvoronoi"
enabled = module in {a.module for a in bpy.context.preferences.addons}
in_process = bpy.context.preferences.addons[module].preferences.in_process
bpy.context.scene.starvoronoi.cell.tiles = 1
result = bpy.ops.starvoronoi.unit_cell()
obj = bpy.context.active_object
addon_utils.disable(module, default_set=True)
disabled = not hasattr(bpy.types.Scene, "starvoronoi")
print("RESULT", json.dumps({"enabled": enabled, "in_process": in_process, "result": sorted(result),
                            "vertices": len(obj.data.vertices), "faces": len(obj.data.polygons),
                            "disabled": disabled}))
"""


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    run = subprocess.run([sys.executable, "-m", "addon.build", "--out", str(out)], cwd=REPO, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    path = run.stdout.strip().splitlines()[-1]
    assert path.endswith(".zip") and os.path.isfile(path)
    return path


def test_the_zip_holds_the_manifest_and_the_addon_package(package):
    with zipfile.ZipFile(package) as archive:
        names = set(archive.namelist())
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    modules = {p.name for p in (REPO / "addon").glob("*.py")} - {"build.py"}
    assert names == modules | {"blender_manifest.toml"}
    assert manifest["schema_version"] == "1.0.0" and manifest["id"] == "starvoronoi"
    assert manifest["type"] == "add-on" and manifest["version"] == sv.__version__
    assert tuple(int(x) for x in manifest["blender_version_min"].split(".")) >= (4, 2, 0)


def test_the_zip_installs_enables_and_runs(package, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    run = subprocess.run([sys.executable, "-c", INSTALL_SCRIPT, package], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    lines = [line for line in run.stdout.splitlines() if line.startswith("RESULT ")]
    assert run.returncode == 0 and lines, run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads(lines[-1][len("RESULT "):])
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    assert result == {"enabled": True, "in_process": "AUTO", "result": ["FINISHED"], "vertices": len(shell.vertices),
                      "faces": len(shell.triangles), "disabled": True}
    assert (tmp_path / "user" / "extensions" / "user_default" / "starvoronoi" / "blender_manifest.toml").is_file()
