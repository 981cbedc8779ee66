"""The headless sample scripts of sample_files/blender run and save .blend files with the expected content."""

import json
import os
import subprocess
import sys

import addon_support
import pytest

addon_support.import_bpy()

SAMPLES = addon_support.REPO / "sample_files" / "blender"

INSPECT = """
import json, sys
import bpy
import bmesh
bpy.ops.wm.open_mainfile(filepath=sys.argv[-1])
out = {}
for obj in bpy.data.objects:
    if obj.type != "MESH":
        continue
    keys = obj.data.shape_keys
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    flipped = sum(1 for edge in bm.edges if edge.is_manifold and not edge.is_contiguous)
    bm.free()
    out[obj.name] = {"faces": len(obj.data.polygons), "keys": len(keys.key_blocks) if keys else 0,
                     "cell": "starvoronoi_cell" in obj, "colors": "sv_color" in obj.data.color_attributes,
                     "flipped": flipped, "smooth": sum(p.use_smooth for p in obj.data.polygons)}
print("OBJECTS", json.dumps(out), bpy.context.scene.frame_end)
"""


def run(args, cwd):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(cwd / "user"))
    done = subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


def inspect(path, cwd):
    line = [x for x in run(["-c", INSPECT, path], cwd).splitlines() if x.startswith("OBJECTS ")][-1]
    text, frame_end = line[len("OBJECTS "):].rsplit(" ", 1)
    return json.loads(text), int(frame_end)


def test_bake_graded_infill_saves_a_blend(tmp_path):
    run([SAMPLES / "bake_graded_infill.py", "--out", tmp_path / "beam.blend", "--cell-size", "0.6"], tmp_path)
    objects, _ = inspect(tmp_path / "beam.blend", tmp_path)
    assert set(objects) == {"Beam", "Beam infill"}
    assert objects["Beam infill"]["faces"] > 1000 and objects["Beam infill"]["colors"]
    # one winding per wall piece and flat faces (591 flipped edges at cell 0.4 and all smooth before)
    assert objects["Beam infill"]["flipped"] == 0 and objects["Beam infill"]["smooth"] == 0


@pytest.mark.slow  # ~20 s; the operators it drives are tested in test_addon_operators
def test_stretch_animation_saves_a_blend(tmp_path):
    run([SAMPLES / "stretch_animation.py", "--out", tmp_path / "cell.blend", "--steps", "2", "--directions", "8"],
        tmp_path)
    objects, frame_end = inspect(tmp_path / "cell.blend", tmp_path)
    cell = objects["SV cell random icosahedron"]
    assert cell["cell"] and cell["keys"] == 3 and frame_end == 11
    assert objects["SV cell random icosahedron profile"]["faces"] == 2 * 8 - 4  # hull of 8 points
