"""Periodic homogenization of a cell solid by volumetric finite elements (linear elasticity).

The input is any object with ``vertices (n, 3)``, ``triangles (m, 3)`` (a closed, outward-oriented
2-manifold surface) and ``cell_size`` ``a``: the solid lies in the cube ``[-a/2, a/2]^3`` and its cut
faces on opposite cube faces have the same vertices after a shift by ``a``.

Pipeline, one function each below:

1. check the surface; make each ``+`` cut face an exact copy of its ``-`` twin (same triangles, so
   the mesh that keeps them matches node for node);
2. split surface edges longer than ``element_size`` (longest-edge bisection, decided per periodic class
   of edges, so twin faces are split alike);
3. tetrahedra by TetGen with ``-Y``: the surface is kept as given, no Steiner point on it;
4. quadratic tetrahedra (P2, scikit-fem), displacement ``u = E x + w`` with the fluctuation ``w``
   periodic: the degrees of freedom on ``+`` faces are eliminated onto their ``-`` twins, one node is
   held against translation; six unit strains ``E`` give ``C_ij = u_i^T K u_j / a^3``.

Choices (measured with ``benchmarks/solid_fe.py`` on this 2-core machine):

- Mesher: TetGen (``tetgen`` on PyPI, the reference constrained-Delaunay mesher, 1 MB): its ``-Y``
  switch keeps the surface we give it, which is what makes opposite faces match node for node.
  Gmsh (``gmsh`` wheel, 89 MB library) keeps a discrete surface too and took the same time on the SC
  foam at ``h/a = 0.02`` (7,452 surface triangles: 11k tetrahedra in 4.3 s each, shared machine);
  fTetWild (``pytetwild``) rebuilds the surface within an envelope, so faces would no longer match.
- Elements: P2 tetrahedra hold every quadratic displacement exactly, which includes the plate's pure
  stretching and pure bending states, so one element through a wall already carries uniform
  membrane and bending strain (no shear locking for these). The default ``element_size`` is four
  mean wall thicknesses ``2 V / A`` (flat elements, one through the wall; the error that costs is
  in ``DEFAULT_SIZE_FACTOR``), and :meth:`SolidHomogenization.convergence` reports how much finer
  meshes change the tensor.
- Solver: SciPy's SuperLU in symmetric mode with the minimum-degree ordering of ``A^T + A``
  (:func:`solve_spd`). On the SC foam's system at ``h/a = 0.05`` (9,096 unknowns, six right-hand
  sides) it took 0.7 s CPU, SuperLU's default COLAMD ordering 3.6 s, and CG preconditioned by pyamg's
  smoothed aggregation (nodal blocks, rigid-body near-null space) 28 s: 333-410 iterations per
  strain, as thin P2 walls defeat the aggregation. CHOLMOD (cholespy) was 1.6x slower than it at 35k
  unknowns. The direct solver's fill limits the mesh to a few 10^5 unknowns on this machine (the
  SC foam at ``h/a = 0.02``, 63k unknowns, solves in under a minute).
"""

import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

from starvoronoi._checks import positive_integer, positive_number, real_array, real_number
from starvoronoi.mechanics.material import Material
from starvoronoi.mechanics.tensors import VOIGT, TensorMeasures

FACE_TOLERANCE = 1e-8
"""Distance, relative to ``a``, within which a point is on a cube face or matches its twin."""

DEFAULT_SIZE_FACTOR = 4.0
"""Default ``element_size`` in mean wall thicknesses ``2 V / A`` (``A`` without the cut faces): the SC foam
at ``h/a = 0.02`` within a minute
(at ``h/a = 0.1`` its C11, C12, C44 are within 2 %, 4 %, 2 % of the mesh at one thickness; README)."""

FLAT_TETRAHEDRON = 1e-10
"""Volume over the cube of the longest edge below which a tetrahedron is flat (a regular one: 0.118)."""

TENSOR_TOLERANCE = 1e-6
"""Relative slack of the tensor's checks (positive semidefinite, below the Voigt bound)."""

MAX_TETRAHEDRA = 2_000_000
"""Refused above this estimated mesh size (a too small ``element_size`` would otherwise run out of memory)."""

ASSEMBLY_CHUNK = 4000
"""Elements assembled at a time (scikit-fem holds ``30 x 30`` entries per element in memory)."""


@dataclass(frozen=True)
class PeriodicSurface:
    """A cell's surface with twin faces made identical; ``twins[v, k]`` is the vertex at ``v - a e_k`` or ``-1``."""

    vertices: np.ndarray
    triangles: np.ndarray
    twins: np.ndarray
    cell_size: float


@dataclass(frozen=True)
class ConvergenceStudy:
    """Tensors of one cell at decreasing element sizes.

    ``changes[i] = |C_i - C_(i-1)| / |C_i|`` (Frobenius norms), ``changes[0] = nan``.
    """

    element_sizes: np.ndarray
    unknowns: np.ndarray
    tensors: np.ndarray
    changes: np.ndarray


def _surface_arrays(cell_solid):
    """``(vertices, triangles, a)`` of ``cell_solid`` after the shape, range and containment checks."""
    a = positive_number(getattr(cell_solid, "cell_size", None), "cell_solid.cell_size")
    vertices = real_array(getattr(cell_solid, "vertices", None), "cell_solid.vertices", "an (n, 3) array")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.isfinite(vertices).all():
        raise ValueError(f"cell_solid.vertices must be an (n, 3) array of finite numbers, got shape {vertices.shape}")
    triangles = np.asarray(getattr(cell_solid, "triangles", None))
    if triangles.dtype.kind not in "iu" or triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) < 4:
        raise ValueError("cell_solid.triangles must be an (m, 3) integer array of at least 4 triangles")
    triangles = triangles.astype(np.int64)
    if triangles.min() < 0 or triangles.max() >= len(vertices):
        raise ValueError(f"cell_solid.triangles refer to vertices outside 0..{len(vertices) - 1}")
    if np.abs(vertices).max() > a / 2 * (1 + FACE_TOLERANCE):
        raise ValueError(f"cell_solid reaches outside its cell [-a/2, a/2]^3 (a = {a:g})")
    return vertices, triangles, a


def _wall_area(surface):
    """Area of the surface without its cut faces (so ``2 V / area`` is the mean wall thickness)."""
    v, t, a = surface.vertices, surface.triangles, surface.cell_size
    on_face = np.zeros(len(t), dtype=bool)
    for k in range(3):
        for side in (-0.5, 0.5):
            on_face |= (np.abs(v[t, k] - side * a) <= FACE_TOLERANCE * a).all(axis=1)
    return _area(v, t[~on_face])


def _check_closed(triangles, nv, name="cell_solid"):
    """``ValueError`` unless every edge is in exactly two triangles, once in each direction."""
    if (triangles[:, 0] == triangles[:, 1]).any() or (triangles[:, 1] == triangles[:, 2]).any() \
            or (triangles[:, 2] == triangles[:, 0]).any():
        raise ValueError(f"{name} has degenerate triangles (a vertex repeated)")
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    keys, counts = np.unique(directed[:, 0] * nv + directed[:, 1], return_counts=True)
    if (counts > 1).any():
        raise ValueError(f"{name} is not a consistently oriented 2-manifold: an edge has two triangles on one side")
    unpaired = int((~np.isin(directed[:, 1] * nv + directed[:, 0], keys)).sum())
    if unpaired:
        raise ValueError(f"{name} is not closed: {unpaired} edges have a triangle on one side only")


def _signed_volume(vertices, triangles):
    v0, v1, v2 = (vertices[triangles[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0)


def _area(vertices, triangles):
    v0, v1, v2 = (vertices[triangles[:, i]] for i in range(3))
    return float(0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1).sum())


def periodic_surface(cell_solid):
    """The checked surface of ``cell_solid`` with each ``+`` cut face replaced by its ``-`` twin's triangles.

    Raises
    ------
    ValueError
        If the surface is not closed and outward, leaves the cell, or its opposite cut faces differ.
    """
    vertices, triangles, a = _surface_arrays(cell_solid)
    _check_closed(triangles, len(vertices))
    if _signed_volume(vertices, triangles) <= 0:
        raise ValueError("cell_solid encloses no volume: its triangles must face outward")
    tol = FACE_TOLERANCE * a
    twins = np.full((len(vertices), 3), -1, dtype=np.int64)
    for k in range(3):
        triangles = _copy_low_face(vertices, triangles, twins, k, a, tol)
    return PeriodicSurface(vertices, triangles, twins, a)


def _copy_low_face(vertices, triangles, twins, k, a, tol):
    """Triangles with the cut face at ``x_k = +a/2`` replaced by the flipped copy of the one at ``-a/2``.

    Fills ``twins[:, k]``.
    """
    axis = "xyz"[k]
    mismatch = ValueError(f"cell_solid does not tile: its cut faces at {axis} = -a/2 and {axis} = +a/2 differ")
    hi = np.flatnonzero(np.abs(vertices[:, k] - a / 2) <= tol)
    lo = np.flatnonzero(np.abs(vertices[:, k] + a / 2) <= tol)
    if len(hi) != len(lo):
        raise mismatch
    on_hi = np.isin(triangles, hi).all(axis=1)
    on_lo = np.isin(triangles, lo).all(axis=1)
    if len(hi) == 0:
        return triangles
    shifted = vertices[lo].copy()
    shifted[:, k] += a
    distance, match = cKDTree(vertices[hi]).query(shifted)
    if (distance > tol).any() or len(np.unique(match)) != len(hi):
        raise mismatch
    area_hi, area_lo = _area(vertices, triangles[on_hi]), _area(vertices, triangles[on_lo])
    if abs(area_hi - area_lo) > tol * max(a, 1e-300) + 1e-9 * max(area_hi, area_lo):
        raise mismatch
    twins[hi[match], k] = lo
    to_hi = np.arange(len(vertices))
    to_hi[lo] = hi[match]
    result = np.concatenate([triangles[~on_hi], to_hi[triangles[on_lo]][:, ::-1]])
    try:
        _check_closed(result, len(vertices))
    except ValueError:
        raise mismatch from None
    return result


class _EdgeIndex:
    """Undirected edges of a triangle mesh: ``edges (ne, 2)`` sorted pairs, ``of_triangle (nt, 3)``.

    Edge ``j`` of triangle ``t`` is ``(t[j], t[j+1])``.
    """

    def __init__(self, triangles, nv):
        pairs = np.stack([triangles, np.roll(triangles, -1, axis=1)], axis=-1).reshape(-1, 2)
        pairs.sort(axis=1)
        keys = pairs[:, 0] * nv + pairs[:, 1]
        self.keys, inverse = np.unique(keys, return_inverse=True)
        self.nv = nv
        self.edges = np.column_stack([self.keys // nv, self.keys % nv])
        self.of_triangle = inverse.reshape(-1, 3)

    def find(self, pairs):
        """Edge ids of vertex ``pairs (p, 2)``; ``-1`` where there is no such edge."""
        pairs = np.sort(pairs, axis=1)
        keys = pairs[:, 0] * self.nv + pairs[:, 1]
        at = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        return np.where((self.keys[at] == keys) & (pairs >= 0).all(axis=1), at, -1)

    def lowered(self, pairs, twins, k):
        """``pairs`` with those on the ``+`` face of axis ``k`` (both ends) moved to their twins; and that mask."""
        t = twins[pairs, k]
        both = (t >= 0).all(axis=1)
        return np.where(both[:, None], t, pairs), both


def _canonical_edges(index, twins):
    """For each edge, the id of its periodic twin on the ``-`` faces (itself when it is on no ``+`` face)."""
    pairs = index.edges
    for k in range(3):
        pairs, _ = index.lowered(pairs, twins, k)
    canonical = index.find(pairs)
    if (canonical < 0).any():
        raise ValueError("cell_solid does not tile: an edge on a cut face has no twin on the opposite face")
    return canonical


def refine_surface(surface, length):
    """``surface`` with every edge longer than ``length`` bisected, twin edges alike (Rivara's longest-edge bisection).

    Each round splits the marked edges (longer than ``length``, judged on the ``-`` twin so copies
    agree); a triangle is split from the midpoint of its longest edge (ties broken by the twin's id),
    which keeps its angles bounded from below.
    """
    vertices, triangles, twins = surface.vertices, surface.triangles, surface.twins
    while True:
        index = _EdgeIndex(triangles, len(vertices))
        canonical = _canonical_edges(index, twins)
        ends = index.edges[canonical]
        lengths = np.linalg.norm(vertices[ends[:, 0]] - vertices[ends[:, 1]], axis=1)
        split = lengths > length
        if not split.any():
            return PeriodicSurface(vertices, triangles, twins, surface.cell_size)
        vertices, twins, midpoint = _add_midpoints(index, vertices, twins, split)
        rank = np.empty(len(canonical), dtype=np.int64)
        rank[np.lexsort((canonical, lengths))] = np.arange(len(canonical))
        triangles = _bisect(triangles, index.of_triangle, rank[canonical], split, midpoint)


def _add_midpoints(index, vertices, twins, split):
    """Vertices and twins with the midpoints of the ``split`` edges appended, and each edge's midpoint id (or -1)."""
    nv = len(vertices)
    midpoint = np.full(len(index.edges), -1, dtype=np.int64)
    midpoint[split] = nv + np.arange(int(split.sum()))
    ends = index.edges[split]
    vertices = np.concatenate([vertices, 0.5 * (vertices[ends[:, 0]] + vertices[ends[:, 1]])])
    new_twins = np.full((len(ends), 3), -1, dtype=np.int64)
    for k in range(3):
        low, both = index.lowered(ends, twins, k)
        new_twins[both, k] = midpoint[index.find(low[both])]
    return vertices, np.concatenate([twins, new_twins]), midpoint


def _bisect(triangles, of_triangle, rank, split, midpoint):
    """Triangles split from the midpoint of their longest edge, then at the other split edges (1, 2, 3 or 4 children)."""
    first = np.argmax(rank[of_triangle], axis=1)
    turn = (first[:, None] + np.arange(3)) % 3
    t = np.take_along_axis(triangles, turn, axis=1)
    e = np.take_along_axis(of_triangle, turn, axis=1)
    cut, s1, s2 = split[e[:, 0]], split[e[:, 1]], split[e[:, 2]]
    a, b, c = t.T
    m0, m1, m2 = midpoint[e[:, 0]], midpoint[e[:, 1]], midpoint[e[:, 2]]
    left, right = cut & ~s2, cut & ~s1  # halves (a, m0, c) and (m0, b, c) kept whole
    children = [
        t[~cut],
        np.column_stack([a, m0, c])[left],
        np.column_stack([a, m0, m2])[cut & s2], np.column_stack([m0, c, m2])[cut & s2],
        np.column_stack([m0, b, c])[right],
        np.column_stack([m0, b, m1])[cut & s1], np.column_stack([m0, m1, c])[cut & s1],
    ]
    return np.concatenate(children)


def winding_numbers(vertices, triangles, points):
    """Generalized winding numbers ``(p,)`` of a closed surface at ``points`` (1 inside, 0 outside).

    Solid angles by Van Oosterom and Strackee's formula.
    """
    a, b, c = (vertices[triangles[:, i]][None] - points[:, None] for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
    numerator = np.einsum("pti,pti->pt", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("pti,pti->pt", a, b) * lc + np.einsum("pti,pti->pt", a, c) * lb
                   + np.einsum("pti,pti->pt", b, c) * la)
    return np.arctan2(numerator, denominator).sum(axis=1) / (2.0 * np.pi)


def tetrahedralize(surface, length):
    """``(nodes, tets)`` of TetGen's mesh inside ``surface``, keeping its triangles (``-Y``), edges about ``length``.

    TetGen fills every region the surface bounds (``-A`` numbers them): cavities (a closed-cell foam's
    cells) are regions too, and are dropped here by the winding number of one tetrahedron of each.

    Raises
    ------
    ValueError
        If TetGen cannot mesh the surface (it intersects itself) or the tetrahedra miss volume.
    """
    import tetgen  # here, not at the top: ``import starvoronoi`` stays as fast as before for the shell users

    max_volume = length**3 / (6.0 * np.sqrt(2.0))  # the regular tetrahedron of edge ``length``
    mesher = tetgen.TetGen(surface.vertices, surface.triangles)
    try:
        with _quiet_stdout():
            nodes, tets, regions, *_ = mesher.tetrahedralize(switches=f"pq1.5YAQa{max_volume:.17g}")
    except RuntimeError as error:
        raise ValueError(f"cell_solid cannot be meshed (does its surface intersect itself?): {error}") from None
    nodes = np.asarray(nodes, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    labels, first = np.unique(np.asarray(regions).ravel(), return_index=True)
    inside = winding_numbers(surface.vertices, surface.triangles, nodes[tets[first]].mean(axis=1)) > 0.5
    tets = tets[np.isin(np.asarray(regions).ravel(), labels[inside])]
    d1, d2, d3 = (nodes[tets[:, i]] - nodes[tets[:, 0]] for i in (1, 2, 3))
    volumes = np.abs(np.einsum("ij,ij->i", d1, np.cross(d2, d3))) / 6.0
    expected = _signed_volume(surface.vertices, surface.triangles)
    if len(tets) == 0 or abs(volumes.sum() - expected) > 1e-9 * expected:
        raise ValueError("cell_solid cannot be meshed: its tetrahedra do not fill it (does its surface intersect itself?)")
    tets = _without_flat_caps(nodes, tets, surface)
    used = np.unique(tets)  # nodes of dropped cavities go too
    renumber = np.full(len(nodes), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return nodes[used], renumber[tets]


def _without_flat_caps(nodes, tets, surface):
    """``tets`` without the flat ones whose four nodes lie on the surface.

    Keeping the surface (``-Y``), TetGen may close coplanar surface triangles by a tetrahedron of no volume (a
    cap), of surface vertices or of Steiner points it put in a surface plane; its stiffness, of order
    ``area^2 / volume``, ruins the solve (a BCC cell's solid at h/a = 0.02 gave C11 = 500 E). A cap holds no
    material: without it the boundary is the same plane, triangulated by the cap's other faces. Any other flat
    tetrahedron is refused.
    """
    corners = nodes[tets]
    d1, d2, d3 = (corners[:, i] - corners[:, 0] for i in (1, 2, 3))
    volumes = np.abs(np.einsum("ij,ij->i", d1, np.cross(d2, d3))) / 6.0
    longest = np.max([np.linalg.norm(corners[:, i] - corners[:, j], axis=1) for i in range(4) for j in range(i)],
                     axis=0)
    flat = np.flatnonzero(volumes < FLAT_TETRAHEDRON * longest**3)
    candidates = np.unique(tets[flat])
    on_surface = np.zeros(len(nodes), dtype=bool)
    on_surface[candidates] = _on_surface(nodes[candidates], surface)
    caps = flat[np.all(on_surface[tets[flat]], axis=1)]
    if len(caps) < len(flat):
        raise ValueError(f"cell_solid cannot be meshed: TetGen left {len(flat) - len(caps)} flat tetrahedra inside it")
    return np.delete(tets, caps, axis=0)


def _on_surface(points, surface):
    """Whether each point lies on a triangle of ``surface`` (within ``FACE_TOLERANCE * a``)."""
    tol = FACE_TOLERANCE * surface.cell_size
    a, b, c = (surface.vertices[surface.triangles[:, i]] for i in range(3))
    normal = np.cross(b - a, c - a)
    twice_area = np.linalg.norm(normal, axis=1)
    keep = twice_area > 0
    a, b, c, normal, twice_area = a[keep], b[keep], c[keep], normal[keep], twice_area[keep]
    unit = normal / twice_area[:, None]
    out = np.empty(len(points), dtype=bool)
    for k, p in enumerate(points):
        height = np.einsum("ij,ij->i", p - a, unit)
        q = p - height[:, None] * unit  # the point's projection on each triangle's plane
        inside = np.ones(len(a), dtype=bool)
        for u, v in ((a, b), (b, c), (c, a)):  # on the inner side of each edge, within tol
            inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), unit) >= -tol * np.linalg.norm(v - u, axis=1)
        out[k] = np.any(inside & (np.abs(height) <= tol))
    return out


def check_tensor(C, material, solid_fraction):
    """``RuntimeError`` unless ``C`` is symmetric positive semidefinite (separate plates carry nothing across
    them) and below the Voigt bound ``solid_fraction * C_material`` (the uniform strain is one of the FE fields, so no FE tensor exceeds it):
    a solve that lost its precision is refused rather than reported."""
    voigt = solid_fraction * isotropic_tensor(material.youngs_modulus, material.poisson_ratio)
    scale = np.abs(voigt).max()
    symmetric = 0.5 * (C + C.T)
    if not np.all(np.isfinite(C)) or np.abs(C - C.T).max() > TENSOR_TOLERANCE * scale:
        raise RuntimeError("the solid FE tensor is not symmetric: the solve lost its precision (mesh slivers?)")
    if min(np.linalg.eigvalsh(symmetric).min(), np.linalg.eigvalsh(voigt - symmetric).min()) < -TENSOR_TOLERANCE * scale:
        raise RuntimeError("the solid FE tensor is not positive semidefinite or exceeds the Voigt bound: the solve "
                           "lost its precision (mesh slivers?)")


def isotropic_tensor(E, nu):
    """The isotropic material's Voigt tensor ``(6, 6)`` (engineering shears), Pa."""
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[np.arange(3), np.arange(3)] = lam + 2 * mu
    C[np.arange(3, 6), np.arange(3, 6)] = mu
    return C


def _check_mesh_size(volume, area, length):
    """``ValueError`` if tetrahedra of edge ``length`` filling ``volume`` (at least one layer under ``area``)
    would be more than ``MAX_TETRAHEDRA``."""
    estimate = volume / (length**3 / (6.0 * np.sqrt(2.0))) + 3.0 * area / (np.sqrt(3.0) / 4.0 * length**2)
    if estimate > MAX_TETRAHEDRA:
        raise ValueError(f"element_size {length:g} is too small for this solid: about {estimate:.2g} tetrahedra "
                         f"(at most {MAX_TETRAHEDRA:.0e})")


def periodic_masters(points, a):
    """For each point, the index of its image on the ``-`` faces (itself when on none): ``(n,)``.

    Raises
    ------
    RuntimeError
        If a point on a ``+`` face has no twin (the mesher moved the surface).
    """
    tol = FACE_TOLERANCE * a
    master = np.arange(len(points))
    for k in range(3):
        hi = np.flatnonzero(np.abs(points[:, k] - a / 2) <= tol)
        lo = np.flatnonzero(np.abs(points[:, k] + a / 2) <= tol)
        shifted = points[hi].copy()
        shifted[:, k] -= a
        distance, match = cKDTree(points[lo]).query(shifted) if len(lo) else (np.full(len(hi), np.inf), None)
        if len(hi) != len(lo) or (distance > tol).any():
            raise RuntimeError(f"the tetrahedral mesh is not periodic along {'xyz'[k]}")
        master[hi] = lo[match]
    for _ in range(3):  # an edge or corner node goes down one axis at a time
        master = master[master]
    return master


def _unit_strain(j):
    """The symmetric strain tensor of Voigt unit vector ``j`` (engineering shear: 1/2 off the diagonal)."""
    p, q = VOIGT[j]
    strain = np.zeros((3, 3))
    strain[p, q] = strain[q, p] = 1.0 if p == q else 0.5
    return strain


def solve_spd(A, B):
    """``A^-1 B`` for a symmetric positive definite sparse ``A`` and ``B (n, r)``: SuperLU in symmetric mode.

    The minimum-degree ordering of ``A + A^T`` and no pivoting (``A`` is SPD) fill about four times
    less than SuperLU's default column ordering and factor several times faster on these systems.
    """
    lu = splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu.solve(B)


@contextmanager
def _quiet_stdout():
    """TetGen's C++ code prints to the process's standard output (a job's protocol channel); send it to /dev/null."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


class SolidHomogenization(TensorMeasures):
    """Linear periodic homogenization of a cell solid by P2 tetrahedra (see the module docstring).

    Parameters
    ----------
    cell_solid
        Any object with ``vertices (n, 3)``, ``triangles (m, 3)`` (closed, outward, 2-manifold) and
        ``cell_size`` ``a``; the solid lies in ``[-a/2, a/2]^3`` and its opposite cut faces match.
    material : Material
        Young's modulus and Poisson's ratio of the solid (``thickness`` is not used).
    element_size : float, optional
        Target tetrahedron edge (m); by default ``DEFAULT_SIZE_FACTOR`` mean wall thicknesses ``2 V / A``
        (``A`` the surface area without the cut faces; at most ``a / 4``). Walls thinner than it get one
        (flat) P2 element through their thickness.

    Raises
    ------
    ValueError
        If the surface is not closed and outward, leaves the cell, does not tile (opposite cut faces
        differ), falls apart into pieces that do not hold together periodically, or ``element_size``
        is not a positive number.
    """

    def __init__(self, cell_solid, material=Material(), element_size=None):
        if not isinstance(material, Material):
            raise ValueError(f"material must be a starvoronoi Material, got {type(material).__name__}")
        surface = periodic_surface(cell_solid)
        a = surface.cell_size
        volume = _signed_volume(surface.vertices, surface.triangles)
        if element_size is None:
            element_size = min(DEFAULT_SIZE_FACTOR * 2.0 * volume / _wall_area(surface), a / 4)
        self.element_size = positive_number(element_size, "element_size")
        _check_mesh_size(volume, _area(surface.vertices, surface.triangles), self.element_size)
        self.cell_solid, self.material, self.cell_size, self.volume = cell_solid, material, a, volume
        nodes, tets = tetrahedralize(refine_surface(surface, self.element_size), self.element_size)
        from skfem import Basis, ElementTetP2, ElementVector, MeshTet  # (scikit-fem imports in seconds; see tetgen)

        self.tetrahedra = len(tets)
        self._basis = Basis(MeshTet(nodes.T.copy(), tets.T.copy()), ElementVector(ElementTetP2()), intorder=2)
        self._components = np.column_stack(self._basis.split_indices())  # (n, 3) dof of each node and component
        self.nodes = self._basis.doflocs[:, self._components[:, 0]].T.copy()
        self._reduction = self._periodic_reduction(periodic_masters(self.nodes, a))
        self._tensor = self._stiffness = None

    @property
    def unknowns(self):
        """Number of unknowns of the periodic system solved (fluctuation degrees of freedom)."""
        return self._reduction.shape[1]

    def _periodic_reduction(self, master):
        """``P (3 n, 3 m)``: all dofs from the free ones (``-`` face twins stand for ``+`` face dofs; one node held)."""
        free, local = np.unique(master, return_inverse=True)
        self._check_one_piece(len(free), local)
        held = local == 0  # node free[0] is held against translation
        self._free_nodes = free[1:]  # the node of each reduced unknown triple
        rows = self._components[~held].ravel()
        columns = (3 * (local[~held] - 1)[:, None] + np.arange(3)).ravel()
        return sp.csr_matrix((np.ones(len(rows)), (rows, columns)), shape=(3 * len(master), 3 * (len(free) - 1)))

    def _check_one_piece(self, n_free, local):
        """``ValueError`` if the periodic solid falls apart: a loose piece would make the system singular."""
        tets = self._basis.mesh.t[:4]  # vertex nodes come first in the P2 numbering
        edges = np.concatenate([tets[[i, j]] for i in range(4) for j in range(i + 1, 4)], axis=1)
        graph = sp.coo_matrix((np.ones(edges.shape[1]), (local[edges[0]], local[edges[1]])), shape=(n_free,) * 2)
        used = np.unique(local[tets.ravel()])
        pieces = connected_components(graph.tocsr()[used][:, used], directed=False)[0]
        if pieces > 1:
            raise ValueError(f"cell_solid falls apart into {pieces} pieces that do not hold each other periodically")

    def stiffness(self):
        """The assembled stiffness ``K (3 n, 3 n)`` (scikit-fem dof order; :meth:`energy` takes node arrays), N/m."""
        if self._stiffness is None:
            from skfem import Basis, asm
            from skfem.models.elasticity import lame_parameters, linear_elasticity

            lam, mu = lame_parameters(self.material.youngs_modulus, self.material.poisson_ratio)
            form, mesh, elem = linear_elasticity(lam, mu), self._basis.mesh, self._basis.elem
            chunks = np.array_split(np.arange(mesh.nelements), max(1, mesh.nelements // ASSEMBLY_CHUNK))
            self._stiffness = sum(asm(form, Basis(mesh, elem, intorder=2, elements=c, disable_doflocs=True))
                                  for c in chunks).tocsr()
        return self._stiffness

    def _to_dofs(self, displacement):
        """Node displacements ``(n, 3)`` as a scikit-fem dof vector."""
        u = np.zeros(3 * len(self.nodes))
        u[self._components] = displacement
        return u

    def energy(self, displacement):
        """Elastic energy (J) of node displacements ``(n, 3)`` at :attr:`nodes` (P2 nodes: vertices and edge midpoints)."""
        u = self._to_dofs(np.asarray(displacement, dtype=np.float64))
        return 0.5 * float(u @ (self.stiffness() @ u))

    def elasticity_tensor(self):
        """Homogenized elasticity tensor ``C (6, 6)``, Pa: Voigt order xx, yy, zz, yz, xz, xy, engineering shears.

        ``C_ij = u_i^T K u_j / a^3`` for the equilibrium displacements ``u_j = E_j x + w_j`` of the unit
        strains, ``w_j`` periodic (the cell's volume ``a^3``, voids included, as ``Homogenization``'s).
        """
        if self._tensor is None:
            K = self.stiffness()
            macro = np.column_stack([self._to_dofs(self.nodes @ _unit_strain(j)) for j in range(6)])
            P = self._reduction
            A = (P.T @ K @ P).tocsr()
            W = solve_spd(A, -(P.T @ (K @ macro)))
            U = macro + P @ W
            self._tensor = (U.T @ (K @ U)) / self.cell_size**3
            check_tensor(self._tensor, self.material, self.volume / self.cell_size**3)
        return self._tensor.copy()

    def convergence(self, steps=2, ratio=np.sqrt(2.0)):
        """Tensors at ``element_size * ratio^k`` for ``k = steps, ..., 1, 0`` (coarse to this one) and their changes.

        The last change estimates this mesh's error once the meshes resolve the walls' junctions (sizes
        near the wall thickness); coarser meshes can agree among themselves and still differ from a
        resolved one by a few % (the SC foam in README). ``steps`` a positive integer, ``ratio > 1``.
        """
        steps = positive_integer(steps, "steps")
        ratio = real_number(ratio, "ratio", "a finite number > 1", lambda r: np.isfinite(r) and r > 1)
        sizes = self.element_size * ratio ** np.arange(steps, 0, -1)
        runs = [SolidHomogenization(self.cell_solid, self.material, s) for s in sizes] + [self]
        tensors = np.array([r.elasticity_tensor() for r in runs])
        changes = np.full(len(runs), np.nan)
        changes[1:] = np.linalg.norm(np.diff(tensors, axis=0), axis=(1, 2)) / np.linalg.norm(tensors[1:], axis=(1, 2))
        return ConvergenceStudy(np.append(sizes, self.element_size), np.array([r.unknowns for r in runs]), tensors, changes)
