"""The installable extension: ``python -m addon.build`` makes a valid .zip that installs and enables."""

import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile

import addon_support
import pytest

import starvoronoi as sv

addon_support.import_bpy()

REPO = addon_support.REPO

INSTALL_SCRIPT = """
import json, os, subprocess, sys
import bpy, addon_utils
zip_path, samples = sys.argv[-2], sys.argv[-1]
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
module = "bl_ext.user_default.starvoronoi"
enabled = module in {a.module for a in bpy.context.preferences.addons}
prefs = bpy.context.preferences.addons[module].preferences
in_process = prefs.in_process
# the bundled backend: Blender's own Python on the extension's wheels, in a backend process
import importlib
preferences, client = (importlib.import_module(module + name) for name in (".preferences", ".client"))
python, paths = preferences.backend_command(prefs)
imported = subprocess.run([python, "-c", "import starvoronoi; print(starvoronoi.__file__)"], capture_output=True,
                          text=True, env=client.backend_environment(paths)).stdout.strip()
# the bundled backend process starts and speaks the protocol (a job in it would first compile the kernels
# of this fresh copy for minutes: the unit cell below runs in Blender's process, on the warm checkout)
import time
backend = client.backend_for(python, paths)
deadline = time.monotonic() + 120
while not backend.ready and backend.process.poll() is None and time.monotonic() < deadline:
    time.sleep(0.05)
ready = backend.ready and not backend.error
client.shutdown_backends()
bpy.context.scene.starvoronoi.cell.tiles = 1
result = bpy.ops.starvoronoi.unit_cell()
obj = bpy.context.active_object
counts = [len(obj.data.vertices), len(obj.data.polygons)]
addon_utils.disable(module, default_set=True)
disabled = not hasattr(bpy.types.Scene, "starvoronoi")
# the sample scripts' helper enables the installed extension, not the repository's add-on
sys.path.insert(0, samples)
import common
common.empty_scene_with_addon()
print("RESULT", json.dumps({"enabled": enabled, "in_process": in_process, "result": sorted(result),
                            "counts": counts, "disabled": disabled, "python": python, "paths": paths,
                            "imported": imported, "bundled": preferences.bundled_site_packages(),
                            "sample_addon": common.ADDON_MODULE, "ready": ready}))
"""


def build(out, *options):
    run = subprocess.run([sys.executable, "-m", "addon.build", "--out", str(out), *map(str, options)], cwd=REPO,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    paths = [line for line in run.stdout.strip().splitlines() if line.endswith(".zip")]
    assert paths and all(os.path.isfile(path) for path in paths)
    return paths


def zip_manifest(path):
    with zipfile.ZipFile(path) as archive:
        return set(archive.namelist()), tomllib.loads(archive.read("blender_manifest.toml").decode())


@pytest.fixture(scope="module")
def wheelhouse(tmp_path_factory):
    """starvoronoi's own wheel, built from this checkout (no download: the dependencies' wheels are the
    slow test's)."""
    folder = tmp_path_factory.mktemp("wheelhouse")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--wheel-dir", str(folder),
                    str(REPO)], check=True, timeout=300)
    return folder


@pytest.fixture(scope="module")
def packages(tmp_path_factory, wheelhouse):
    """The per-platform extension zips (linux-x64, windows-x64) with the wheelhouse's wheels."""
    return build(tmp_path_factory.mktemp("dist"), "--wheelhouse", wheelhouse, "--platforms", "linux-x64,windows-x64")


MODULES = {p.name for p in (REPO / "addon").glob("*.py")} - {"build.py"}


def test_the_plain_zip_holds_the_manifest_and_the_addon_package(tmp_path):
    (package,) = build(tmp_path, "--no-wheels")
    names, manifest = zip_manifest(package)
    assert names == MODULES | {"blender_manifest.toml"}
    assert manifest["schema_version"] == "1.0.0" and manifest["id"] == "starvoronoi"
    assert manifest["type"] == "add-on" and manifest["version"] == sv.__version__
    assert tuple(int(x) for x in manifest["blender_version_min"].split(".")) >= (4, 2, 0)
    assert "wheels" not in manifest


def test_the_split_platform_zips_list_the_bundled_wheels(packages):
    wheel = f"./wheels/starvoronoi-{sv.__version__}-py3-none-any.whl"
    assert sorted(os.path.basename(p) for p in packages) == [
        f"starvoronoi-{sv.__version__}-linux_x64.zip", f"starvoronoi-{sv.__version__}-windows_x64.zip"]
    for package, platform in zip(sorted(packages), ("linux-x64", "windows-x64")):
        names, manifest = zip_manifest(package)
        assert manifest["wheels"] == [wheel] and manifest["platforms"] == ["linux-x64", "windows-x64"]
        generated = manifest["build"]["generated"]  # what Blender reads of a split build: this platform's
        assert generated["wheels"] == [wheel] and generated["platforms"] == [platform]
        assert names == MODULES | {"blender_manifest.toml", wheel[2:]}


def test_the_runtime_requirements_leave_numpy_to_blender():
    from addon import build as addon_build

    names = {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower() for r in addon_build.runtime_requirements()}
    assert {"scipy", "numba", "nlopt", "manifold3d", "meshio", "matplotlib"} <= names
    assert "numpy" not in names and "tomli" not in names  # Blender's own; stdlib tomllib on 3.11


def test_the_zip_installs_enables_and_runs_on_its_bundled_backend(packages, tmp_path):
    package = next(p for p in packages if p.endswith("linux_x64.zip"))
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    run = subprocess.run([sys.executable, "-c", INSTALL_SCRIPT, package, str(REPO / "sample_files" / "blender")],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    lines = [line for line in run.stdout.splitlines() if line.startswith("RESULT ")]
    assert run.returncode == 0 and lines, run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads(lines[-1][len("RESULT "):])
    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
    assert result["enabled"] and result["in_process"] == "AUTO" and result["disabled"]
    assert result["result"] == ["FINISHED"] and result["counts"] == [len(shell.vertices), len(shell.triangles)]
    site_packages = tmp_path / "user" / "extensions" / ".local" / "lib" / "python3.11" / "site-packages"
    assert result["bundled"] == str(site_packages) and (site_packages / "starvoronoi" / "__init__.py").is_file()
    assert result["python"] == sys.executable and result["paths"] == [str(site_packages)]
    assert result["imported"] == str(site_packages / "starvoronoi" / "__init__.py")  # not the checkout's
    assert result["ready"]
    assert result["sample_addon"] == "bl_ext.user_default.starvoronoi"
    assert (tmp_path / "user" / "extensions" / "user_default" / "starvoronoi" / "blender_manifest.toml").is_file()


@pytest.mark.slow  # downloads about 130 MB of wheels from PyPI
def test_a_full_build_bundles_every_dependency_for_the_platform(tmp_path):
    (package,) = build(tmp_path, "--platforms", "linux-x64")
    names, manifest = zip_manifest(package)
    bundled = {os.path.basename(w).split("-")[0].lower() for w in manifest["wheels"]}
    assert {"starvoronoi", "scipy", "numba", "llvmlite", "nlopt", "manifold3d", "meshio", "matplotlib"} <= bundled
    assert "numpy" not in bundled and manifest["build"]["generated"]["platforms"] == ["linux-x64"]
    assert all(w[2:] in names for w in manifest["wheels"])
