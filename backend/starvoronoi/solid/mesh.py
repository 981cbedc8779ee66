"""Plain-array facts of closed triangle meshes: closedness, signed volume, shells; their manifold3d form."""

import numpy as np
from manifold3d import Manifold, Mesh64
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def signed_volume(vertices, triangles):
    """Volume enclosed by an outward-oriented closed mesh (divergence theorem; exact for the mesh)."""
    t = vertices[triangles]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def closedness_defects(triangles):
    """How far from a closed oriented 2-manifold: ``{"open_or_nonmanifold_edges", "misoriented_edges",
    "repeated_triangles"}`` (all 0 for a good mesh).

    Every directed edge must occur exactly once and its reverse exactly once."""
    half = np.stack([triangles, np.roll(triangles, -1, axis=1)], axis=2).reshape(-1, 2)
    directed, counts = np.unique(half, axis=0, return_counts=True)
    undirected, ucounts = np.unique(np.sort(half, axis=1), axis=0, return_counts=True)
    key = np.unique(np.sort(triangles, axis=1), axis=0)
    return {
        "open_or_nonmanifold_edges": int(np.sum(ucounts != 2)),
        "misoriented_edges": int(np.sum(counts > 1)),
        "repeated_triangles": int(len(triangles) - len(key)),
    }


def shells(vertices, triangles):
    """Connected pieces of the mesh (triangles joined through shared vertices): ``(labels (nt,), signed
    volumes (n,))``; an inward-facing shell (negative volume) is a cavity."""
    nv = len(vertices)
    a, b = triangles[:, [0, 1, 2]].ravel(), triangles[:, [1, 2, 0]].ravel()
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(nv, nv))
    n, vertex_labels = connected_components(graph, directed=False)
    labels = vertex_labels[triangles[:, 0]]
    used, labels = np.unique(labels, return_inverse=True)
    volumes = np.array([signed_volume(vertices, triangles[labels == i]) for i in range(len(used))])
    return labels, volumes


def to_manifold(vertices, triangles):
    """A ``Manifold`` of a closed oriented mesh."""
    return Manifold(Mesh64(np.ascontiguousarray(vertices, dtype=np.float64),
                           np.ascontiguousarray(triangles, dtype=np.uint64)))


def from_manifold(solid):
    """``(vertices float64, triangles int64)`` of a ``Manifold``."""
    mesh = solid.to_mesh64()
    return (np.array(mesh.vert_properties[:, :3], dtype=np.float64),
            np.array(mesh.tri_verts, dtype=np.int64))


def checked(vertices, triangles):
    """The mesh if it is closed, oriented outwards and has positive volume; ``RuntimeError`` naming the
    defect otherwise (a defective solid never reaches a file)."""
    defects = closedness_defects(triangles)
    if any(defects.values()):
        raise RuntimeError(f"the solid is not a closed 2-manifold: {defects}")
    if signed_volume(vertices, triangles) <= 0:
        raise RuntimeError("the solid has no volume (the walls vanished)")
    return vertices, triangles
