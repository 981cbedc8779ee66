"""Build the installable Blender extension: ``python -m addon.build [--out DIR]`` (from the repository root).

The package is the root ``blender_manifest.toml`` plus the ``addon/`` package's modules (without this
build script): they are staged in a temporary folder and packed and validated by Blender's own extension
tool — ``blender_ext.py`` from the ``bpy`` wheel, or ``blender --command extension build`` when a
``blender`` binary is on the PATH. Prints the path of the ``.zip``.
"""

import argparse
import glob
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ADDON_DIR = Path(__file__).resolve().parent
REPO_DIR = ADDON_DIR.parent
MANIFEST = REPO_DIR / "blender_manifest.toml"
EXCLUDED = {"build.py"}


def extension_tool():
    """The command prefix of Blender's extension tool, or raise ``FileNotFoundError``."""
    spec = importlib.util.find_spec("bpy")
    if spec is not None and spec.origin:
        found = sorted(glob.glob(os.path.join(os.path.dirname(spec.origin), "*", "scripts", "addons_core", "bl_pkg",
                                              "cli", "blender_ext.py")))
        if found:
            return [sys.executable, found[-1]]
    blender = shutil.which("blender")
    if blender:
        return [blender, "--command", "extension"]
    raise FileNotFoundError("Blender's extension tool was not found: install the bpy wheel (pip install bpy) "
                            "or put the blender binary on the PATH")


def stage(target):
    """Copy the manifest and the add-on's modules into ``target`` (the extension's root)."""
    shutil.copy2(MANIFEST, target / MANIFEST.name)
    for path in sorted(ADDON_DIR.glob("*.py")):
        if path.name not in EXCLUDED:
            shutil.copy2(path, target / path.name)


def build(out_dir):
    """Build and validate the extension in ``out_dir``; return the path of the ``.zip``."""
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    tool = extension_tool()
    with tempfile.TemporaryDirectory(prefix="starvoronoi-extension-") as folder:
        source = Path(folder) / "starvoronoi"
        source.mkdir()
        stage(source)
        before = set(out_dir.glob("*.zip"))
        subprocess.run(tool + ["build", "--source-dir", str(source), "--output-dir", str(out_dir)], check=True)
    built = sorted(set(out_dir.glob("*.zip")) - before) or sorted(out_dir.glob("starvoronoi-*.zip"))
    if not built:
        raise RuntimeError(f"the extension tool wrote no .zip into {out_dir}")
    subprocess.run(tool + ["validate", str(built[-1])], check=True)
    return built[-1]


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m addon.build", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO_DIR / "dist"), help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    try:
        print(build(args.out))
    except (FileNotFoundError, RuntimeError, subprocess.CalledProcessError) as error:
        print(f"addon.build: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
