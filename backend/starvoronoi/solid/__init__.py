"""Printable solids: shells and infills thickened into one watertight triangle mesh (issue 21).

    import starvoronoi as sv

    shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), size=0.01).shell_mesh()
    block = shell.solid(3e-4, k=2, chamfer=1e-4)       # 2x2x2 block, walls 0.3 mm
    cell = shell.cell_solid(3e-4)                       # one cell cut to [-a/2, a/2]^3, tiles
    block.volume, block.report()["message"]
    block.save("block.3mf")                             # also .stl, .obj, .ply; millimetres by default

How: :mod:`.thicken` (walls as a union of convex pieces, manifold3d), :mod:`.periodic` (the cut to the
cell with identical opposite cut faces, blocks glued from copies), :mod:`.pores` (thickness that would
close a cell or channel), :mod:`.build` (checks, cuts), :mod:`.solid` (``Solid``, report), :mod:`.export`
(STL, 3MF). The report's thinnest wall is the shortest inward ray from the triangles' centroids (cut faces
left out: their rays run along the wall); the smallest channel the shortest outward ray that meets a face
turned towards it, so corners between walls do not count as channels.
"""

from .build import block_solid, cell_solid, infill_mesh_solid, part_solid
from .solid import Solid

__all__ = ["Solid", "block_solid", "cell_solid", "infill_mesh_solid", "part_solid"]
