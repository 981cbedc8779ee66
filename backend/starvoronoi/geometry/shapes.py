"""Ready-made domain shapes built from voxels: non-convex and non-simply-connected examples."""

import numpy as np

from starvoronoi.geometry.domain import Domain


def voxel_surface(occupied, voxel_size=1.0, origin=(0.0, 0.0, 0.0)):
    """Boundary surface of a union of cubic voxels, as outward triangles.

    Parameters
    ----------
    occupied : (nx, ny, nz) array_like of bool
        Which voxels are filled; voxel ``(i, j, k)`` spans
        ``origin + voxel_size * [i, i+1] x [j, j+1] x [k, k+1]``.
    voxel_size : float
        Edge length of a voxel, in length units.
    origin : (3,) array_like
        Lowest corner of voxel ``(0, 0, 0)``.

    Returns
    -------
    vertices : (V, 3) float64 array
    faces : (F, 3) int64 array
        Two triangles per exposed voxel face, counter-clockwise seen from outside.
        Voxels that touch only along an edge or at a corner give a non-manifold
        surface, which :class:`Domain` rejects.
    """
    occupied = np.asarray(occupied, dtype=bool)
    padded = np.pad(occupied, 1)
    lattice_shape = np.array(occupied.shape) + 1
    quads = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        step = np.zeros(3, dtype=np.int64)
        step[axis] = 1
        for sign in (1, -1):
            neighbour = np.roll(padded, -sign, axis=axis)[1:-1, 1:-1, 1:-1]
            exposed = np.argwhere(occupied & ~neighbour)
            base = exposed + (step if sign > 0 else 0)
            corner_offsets = np.zeros((4, 3), dtype=np.int64)
            corner_offsets[[1, 2], u] = 1
            corner_offsets[[2, 3], v] = 1
            if sign < 0:
                # Reversed order turns the quad's normal from +axis to -axis.
                corner_offsets = corner_offsets[::-1]
            quads.append(base[:, None, :] + corner_offsets[None, :, :])
    quads = np.concatenate(quads)
    lattice_index = np.ravel_multi_index(quads.reshape(-1, 3).T, lattice_shape).reshape(-1, 4)
    used, compact = np.unique(lattice_index, return_inverse=True)
    compact = compact.reshape(-1, 4)
    faces = np.concatenate([compact[:, [0, 1, 2]], compact[:, [0, 2, 3]]])
    lattice_points = np.stack(np.unravel_index(used, lattice_shape), axis=1)
    vertices = np.asarray(origin, dtype=np.float64) + voxel_size * lattice_points
    return vertices, faces.astype(np.int64)


def l_shape_domain(size=1.0):
    """L-shaped prism: the cube ``[0, size]^3`` minus the quarter ``x, y > size/2``.

    Parameters
    ----------
    size : float
        Edge length of the enclosing cube, in length units.

    Returns
    -------
    Domain
        Non-convex, volume ``3/4 size^3``.
    """
    occupied = np.ones((2, 2, 2), dtype=bool)
    occupied[1, 1, :] = False
    return Domain(*voxel_surface(occupied, voxel_size=size / 2.0))


def holed_box_domain(size=1.0):
    """The cube ``[0, size]^3`` with a square through hole along z (genus 1).

    Parameters
    ----------
    size : float
        Edge length of the cube, in length units; the hole is ``size/3`` wide.

    Returns
    -------
    Domain
        Non-convex, volume ``8/9 size^3``.
    """
    occupied = np.ones((3, 3, 3), dtype=bool)
    occupied[1, 1, :] = False
    return Domain(*voxel_surface(occupied, voxel_size=size / 3.0))
