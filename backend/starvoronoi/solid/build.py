"""Building solids from mid-surfaces: checks of the inputs, the cut to a cell or a part, blocks.

Plain arrays in (vertices in metres, triangles, the cell size), :class:`~.solid.Solid` out; the shell and
infill classes call these (``ShellMesh.solid``, ``ShellMesh.cell_solid``, ``GradedInfill.solid``).
"""

import numpy as np

from starvoronoi._checks import positive_integer, real_number
from starvoronoi.progress import as_progress

from . import periodic, pores
from .mesh import checked, from_manifold, to_manifold
from .periodic import compact
from .solid import Solid
from .thicken import pieces, thicken, union


def check_thickness(thickness, size, name="thickness"):
    """``thickness`` as a float in ``(0, size)``; ``ValueError`` naming it ``name`` otherwise (NaN, <= 0,
    >= size)."""
    h = real_number(thickness, f"{name} (m)")
    if not h > 0:
        raise ValueError(f"{name} must be positive, got {thickness!r}")
    if h >= size:
        raise ValueError(f"{name} {h * 1e3:.4g} mm is not below the cell size {size * 1e3:.4g} mm: "
                         "the walls would fill the cell")
    return h


def check_chamfer(chamfer, thickness):
    """``chamfer`` as a float in ``[0, thickness]``; ``ValueError`` otherwise."""
    c = real_number(chamfer, "chamfer (m)")
    if c < 0:
        raise ValueError(f"chamfer must not be negative, got {chamfer!r}")
    if c > thickness:
        raise ValueError(f"chamfer {c * 1e3:.4g} mm is larger than the wall thickness {thickness * 1e3:.4g} mm")
    return c


def cell_solid(vertices, triangles, size, thickness, chamfer=0.0, area=None, progress=None):
    """The solid of one periodic cell, cut to ``[-a/2, a/2]^3`` with matching cut faces.

    Parameters
    ----------
    vertices, triangles
        The cell's walls and its neighbours' (a conforming mesh in which every plate, edge and vertex
        of the cell has all its walls: the 3x3x3 tiling centred on the cell).
    size : float
        Cell size ``a`` (m).
    thickness, chamfer : float
        ``h`` and the chamfer leg (m).
    area : float, optional
        The cell's mid-surface area (m^2), for the thin-shell estimate ``area h / a^3`` of the report.
    progress : starvoronoi.progress.Progress, optional
        Told of each step; a stop request raises :class:`~starvoronoi.progress.Stopped` before the next one.
    """
    h = check_thickness(thickness, size)
    c = check_chamfer(chamfer, h)
    half = size / 2
    pores.check_pores(vertices, triangles, -half, half, h)
    _step(progress, 0, 2, "thickening the walls")
    # the owned pieces joined first, then cut: the cuts and the second union see a few big parts, not
    # ~2000 small ones (measured on the paper's cell: 1.7 s against 2.2 s CPU for both unions)
    owned_union = union(pieces(vertices, triangles, h, c, periodic.owned(size))[0])
    _step(progress, 1, 2, "joining the pieces")
    parts = periodic.parts_in_cell([owned_union], size)
    # as_original + simplify: the union keeps the outlines of every part's cut polygon inside the cut
    # faces (different on the two sides); one relation lets manifold3d merge the coplanar faces
    v, t = from_manifold(union(parts).as_original().simplify())
    v, t = compact(*periodic.match_cut_faces(v, t, size, periodic.MOVE_LIMIT * h))
    v, t = checked(v, t)
    estimate = None if area is None else area * h / size**3
    return Solid(v, t, size, h, c, size**3, estimate, bounds=(np.full(3, -half), np.full(3, half)))


def block_solid(cell, k):
    """``k x k x k`` copies of a cell solid glued into one block (the base cell at the low corner)."""
    k = positive_integer(k, "k")
    a = cell.cell_size
    v, t = checked(*periodic.glue_copies(cell.vertices, cell.triangles, a, k))
    low = np.full(3, -a / 2)
    return Solid(v, t, None, cell.thickness, cell.chamfer, (k * a) ** 3, cell.density_estimate,
                 bounds=(low, low + k * a))


def part_solid(vertices, triangles, part_vertices, part_faces, thickness, skin_triangles=None,
               skin_thickness=None, progress=None):
    """Walls thickened and cut to a part, with the part's skin (inside the part) as one body.

    Parameters
    ----------
    vertices, triangles
        The walls (mid-surface) inside the part.
    part_vertices, part_faces
        The part: a closed outward-oriented mesh.
    skin_triangles : (ns, 3) int, optional
        Triangles of ``vertices`` on the part's boundary; thickened by ``2 skin_thickness`` and cut to
        the part, they give a skin ``skin_thickness`` thick inside it, joined to every wall reaching it.
    progress : starvoronoi.progress.Progress, optional
        As for :func:`cell_solid`.
    """
    lo, hi = part_vertices.min(axis=0), part_vertices.max(axis=0)
    h = check_thickness(thickness, float(np.min(hi - lo)))
    skin = skin_triangles is not None and len(skin_triangles) > 0
    if skin:
        s = check_thickness(skin_thickness if skin_thickness is not None else h, float(np.min(hi - lo)) / 2,
                            "skin thickness")
    pores.check_pores(vertices, triangles, lo, hi, h)
    steps = 3 if skin else 2
    _step(progress, 0, steps, "thickening the walls")
    walls = thicken(vertices, triangles, h)
    shell_volume = _area(vertices, triangles) * h
    if skin:
        _step(progress, 1, steps, "thickening the skin")
        walls = walls + thicken(vertices, skin_triangles, 2 * s)
        shell_volume += _area(vertices, skin_triangles) * s
    _step(progress, steps - 1, steps, "cutting to the part")
    part = to_manifold(part_vertices, part_faces)
    v, t = checked(*from_manifold(walls ^ part))
    volume = float(part.volume())
    return Solid(v, t, None, h, 0.0, volume, shell_volume / volume, bounds=(lo, hi))


ON_PART_TOLERANCE = 1e-6
"""A triangle of an infill mesh whose centroid is closer than this (x the part's size) to the part's
boundary is part of its skin (float32 coordinates, as Blender keeps them, are good to about 1e-7)."""


def infill_mesh_solid(vertices, triangles, part_vertices, part_faces, thickness, skin=True, skin_thickness=None,
                      progress=None):
    """The solid of an infill given as one mesh and its part (an add-on's infill object: its walls, and
    the part's skin triangles if it was baked with them): the triangles on the part's boundary are left
    out of the walls and, with ``skin``, the part's own faces are thickened into the skin
    (:func:`part_solid`). ``ValueError`` if the part is not a closed mesh or no wall is left."""
    from starvoronoi.geometry.domain import Domain

    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    part = Domain(part_vertices, part_faces)
    size = float(np.linalg.norm(np.ptp(part.vertices, axis=0)))
    on_part = part.distance_to_boundary(vertices[triangles].mean(axis=1)) <= ON_PART_TOLERANCE * size
    walls = triangles[~on_part]
    if len(walls) == 0:
        raise ValueError("the infill has no walls inside its part (every triangle lies on the part's boundary)")
    walls_vertices, walls = compact(vertices, walls)
    part_v, part_f = np.asarray(part.vertices, dtype=np.float64), np.asarray(part.faces, dtype=np.int64)
    all_vertices = np.vstack([walls_vertices, part_v])
    return part_solid(all_vertices, walls, part_v, part_f, thickness,
                      part_f + len(walls_vertices) if skin else None, skin_thickness, progress)


def _area(vertices, triangles):
    t = vertices[triangles]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def _step(progress, step, total, message):
    """Stop here if asked to (:class:`~starvoronoi.progress.Stopped`), else report step ``step`` of ``total``."""
    progress = as_progress(progress)
    progress.check()
    progress.report(step / total, message, step=step, total=total)
