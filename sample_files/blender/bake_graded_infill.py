"""Bake a graded infill of a beam (like the paper's Fig. 1) into a .blend, headless.

    python sample_files/blender/bake_graded_infill.py --out graded_beam.blend [--render beam.png] [--cell-size 0.4]
    blender -b -P sample_files/blender/bake_graded_infill.py -- --out graded_beam.blend

A 6 x 1.2 x 1.2 beam filled with BCC sites; the metric is a regular icosahedron at the left end, an
icosahedron stretched 1.6x along x in the middle and one with random radii at the right end, blended
linearly in between (Eq. 20); faces between lattice-equivalent sites with the same metric are dropped.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bpy  # noqa: E402

import common  # noqa: E402


def main():
    args = common.parse_args(__doc__.splitlines()[0], "graded_beam.blend",
                             [("--cell-size", {"type": float, "default": 0.4, "help": "BCC cell size (default 0.4)"})])
    scene = common.empty_scene_with_addon()
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    beam = bpy.context.active_object
    beam.name = "Beam"
    beam.scale = (3.0, 0.6, 0.6)
    bpy.context.view_layer.update()

    infill = scene.starvoronoi.infill
    infill.mode, infill.layout_kind, infill.lattice, infill.cell_size = "GRADED", "lattice", "bcc", args.cell_size
    infill.field, infill.axis, infill.exclusion, infill.skin = "RANGES", "x", "same_metric", False
    ranges = [(None, -2.0, (1.0, 1.0, 1.0), False), (-0.4, 0.4, (1.6, 1.0, 1.0), False), (2.0, None, (1.0, 1.0, 1.0), True)]
    for lo, hi, stretch, random_radii in ranges:
        item = infill.ranges.add()
        item.open_lo, item.open_hi = lo is None, hi is None
        item.lo, item.hi = lo or 0.0, hi or 0.0
        item.metric.scale = stretch
        item.metric.random_radii, item.metric.radius_min, item.metric.radius_max, item.metric.seed = \
            random_radii, 0.6, 1.4, 1
    if bpy.ops.starvoronoi.infill() != {"FINISHED"}:
        raise SystemExit("the infill failed")
    result = bpy.context.active_object
    beam.hide_render = True
    print(f"{result.name}: {len(result.data.vertices)} vertices, {len(result.data.polygons)} triangles")
    common.frame_camera([result])
    if args.render:
        common.render(args.render)
    common.save(args.out)


main()
