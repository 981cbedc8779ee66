"""Exact derivatives of the diagram's vertices (math.md §2).

Every vertex ``x`` solves three closed-form planes ``n_k(u) . x + b_k(u) = 0`` (``Diagram.vertex_planes``),
so with ``phi_k(x, u) = n_k . x + b_k`` and ``A`` the matrix of the three normals,

    dx/du = -A^-1 dphi/du        (the same as dx = A^-1 (dr - dA x) with r = -b).

Each plane is a function of a few *input points*: sites, metric vertices (in the site's frame) and domain
vertices, all stacked into one ``(n + sum V_i + D, 3)`` array (:func:`stack_inputs`). A plane names up to
eight of them:

=========== ==================================================== ===========================================
kind        points                                                residual ``phi(x)``
=========== ==================================================== ===========================================
boundary    the domain triangle ``p0, p1, p2`` holding the vertex ``((p1 - p0) x (p2 - p0)) . (x - p0)``
separator   site ``c``, metric edge ``a, b``                     ``(a x b) . (x - c)``
bisector    site ``c_i``, cone ``A = [a b c]`` of ``i``;          ``g_A . (x - c_i) - g_B . (x - c_j)``,
            site ``c_j``, cone ``B`` of ``j``                     ``g = M^-T 1`` (math.md §1)
=========== ==================================================== ===========================================

The plane functions and their gradients are written once per kind (``*_plane`` / ``*_gradient``); the
Jacobians are assembled from them by one small Numba kernel. Plane scales differ from
``PlaneTable.coefficients`` (separators are not normalised, boundary planes come from one triangle), which
does not change the vertex or its derivative.

Choices
-------
* Boundary planes are differentiated as the plane of the domain *triangle* that holds the vertex (largest
  smallest barycentric coordinate among the triangles of that plane). Moving domain vertices generically
  breaks coplanar triangles apart, and a vertex then follows the plane of the triangle it lies in, so this
  is the derivative of the real diagram; for perturbations that keep the face planar all choices agree.
  A vertex on an edge between two coplanar triangles is a kink: either one-sided derivative may be returned.
* Degenerate vertices (more than three planes through one point, coincident vertices merged): the triple
  ``Diagram.vertex_planes`` defines the derivative. It equals one-sided finite differences in every
  direction in which the perturbed diagram keeps a vertex on those three planes (the combinatorics are
  stable on that side); in other directions the degenerate vertex splits and no single derivative exists.
* For a non-box ``Domain`` the construction's box planes (ids 0..5, a bounding box outside the domain) are
  treated as constants; they do not hold any vertex of a valid diagram.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

from starvoronoi.geometry.metric import euler_matrix
from starvoronoi.geometry.metric_parameters import design_arguments, metric_parameter_jacobian

from ._definitions import _solve3
from .planes import PLANE_BISECTOR, PLANE_BOUNDARY, PLANE_SEPARATOR, box_face_planes
from .bsp import opposite_planes

KIND_FIXED = 3
"""A plane independent of every input (a non-box domain's construction box)."""

MAX_POINTS = 8
"""Input points of one plane, at most (a bisector: two sites and two cones of three metric vertices)."""

_BARYCENTRIC_PAIRS = 1_000_000
"""(vertex, triangle) pairs tested at once when locating boundary vertices in their triangles."""


# --------------------------------------------------------------------------- plane kinds


def boundary_plane(p0, p1, p2):
    """Plane through the domain triangle ``p0, p1, p2`` (each ``(m, 3)``): ``(normals, offsets)``."""
    n = np.cross(p1 - p0, p2 - p0)
    return n, -np.einsum("ij,ij->i", n, p0)


def boundary_gradient(p0, p1, p2, x):
    """``(m, 3, 3)``: gradient of ``phi = ((p1 - p0) x (p2 - p0)) . (x - p0)`` w.r.t. ``p0, p1, p2``."""
    e1, e2, w = p1 - p0, p2 - p0, x - p0
    g1 = np.cross(e2, w)
    g2 = np.cross(w, e1)
    g0 = -g1 - g2 - np.cross(e1, e2)
    return np.stack([g0, g1, g2], axis=1)


def separator_plane(c, a, b):
    """Cone separator through site ``c`` spanned by metric vertices ``a, b``: ``(normals, offsets)``."""
    n = np.cross(a, b)
    return n, -np.einsum("ij,ij->i", n, c)


def separator_gradient(c, a, b, x):
    """``(m, 3, 3)``: gradient of ``phi = (a x b) . (x - c)`` w.r.t. ``c, a, b``."""
    w = x - c
    return np.stack([-np.cross(a, b), np.cross(b, w), np.cross(w, a)], axis=1)


def _cone_gradient(corners):
    """``g = M^-T 1`` of each cone, ``corners (m, 3, 3)`` rows ``a, b, c`` (= ``M^T``)."""
    return np.linalg.solve(corners, np.ones(corners.shape[:2] + (1,)))[..., 0]


def bisector_plane(ci, corners_a, cj, corners_b):
    """Bisector ``d_i^A(x) = d_j^B(x)`` of cone ``A`` of site ``ci`` and cone ``B`` of site ``cj``.

    ``corners_* (m, 3, 3)``: the cone's metric vertices (rows), relative to its site.
    """
    ga, gb = _cone_gradient(corners_a), _cone_gradient(corners_b)
    return ga - gb, -np.einsum("ij,ij->i", ga, ci) + np.einsum("ij,ij->i", gb, cj)


def bisector_gradient(ci, corners_a, cj, corners_b, x):
    """``(m, 8, 3)``: gradient of ``phi = g_A . (x - c_i) - g_B . (x - c_j)`` w.r.t.
    ``c_i, a_A, b_A, c_A, c_j, a_B, b_B, c_B``.

    With ``beta = M^-1 (x - c)`` the cone coordinates of ``x``, ``d g / d v_k = -M^-T e_k g^T``, so
    ``d phi / d v_k^A = -beta_k^A g_A`` and ``d phi / d v_k^B = +beta_k^B g_B``.
    """
    out = np.empty((len(x), 8, 3))
    for sign, c, corners, first in ((1.0, ci, corners_a, 0), (-1.0, cj, corners_b, 4)):
        g = _cone_gradient(corners)
        beta = np.linalg.solve(corners.transpose(0, 2, 1), (x - c)[..., None])[..., 0]
        out[:, first] = -sign * g
        out[:, first + 1:first + 4] = -sign * beta[:, :, None] * g[:, None, :]
    return out


# --------------------------------------------------------------------------- vertex definitions


@dataclass
class VertexPlaneInputs:
    """Which input points define each of the three planes of each vertex.

    ``kind (nv, 3)``: ``PLANE_BOUNDARY`` / ``PLANE_SEPARATOR`` / ``PLANE_BISECTOR`` / ``KIND_FIXED``;
    ``points (nv, 3, 8)``: indices into the stacked inputs (:func:`stack_inputs`), ``-1`` unused, in the
    order of the kind's ``*_gradient``; ``fixed_normal (nv, 3, 3)``, ``fixed_offset (nv, 3)``: the constant
    planes. Stacked inputs: sites ``[0, n)``, metric vertex ``k`` of site ``i`` at
    ``n + metric_offset[i] + k``, domain vertex ``q`` at ``n + metric_offset[-1] + q``.
    """

    kind: np.ndarray
    points: np.ndarray
    fixed_normal: np.ndarray
    fixed_offset: np.ndarray
    n_sites: int
    metric_offset: np.ndarray
    n_domain_vertices: int

    @property
    def n_points(self):
        return self.n_sites + int(self.metric_offset[-1]) + self.n_domain_vertices


def stack_inputs(sites, metric_vertices, domain_vertices):
    """``(n + sum V_i + D, 3)``: sites, every site's metric vertices (site order), domain vertices."""
    return np.vstack([np.asarray(sites, dtype=float).reshape(-1, 3)]
                     + [np.asarray(v, dtype=float).reshape(-1, 3) for v in metric_vertices]
                     + [np.asarray(domain_vertices, dtype=float).reshape(-1, 3)])


def diagram_inputs(d):
    """The stacked input points of diagram ``d``."""
    return stack_inputs(d.sites, [m.vertices for m in d.metrics], d.domain.vertices)


def vertex_plane_inputs(d):
    """:class:`VertexPlaneInputs` of diagram ``d`` (its ``vertex_planes`` resolved to input points).

    Raises
    ------
    ValueError
        If some vertex has no recorded plane triple (``vertex_planes == -1``).
    """
    vp = np.asarray(d.vertex_planes, dtype=np.int64)
    if np.any(vp < 0):
        bad = np.flatnonzero((vp < 0).any(axis=1))
        raise ValueError(f"{len(bad)} vertices have no defining plane triple (first: {bad[0]}); "
                         "their derivative is undefined")
    ids, cones = d.planes.ids, d.planes.cones
    n = len(d.sites)
    metric_offset = np.concatenate([[0], np.cumsum([len(m.vertices) for m in d.metrics])]).astype(np.int64)
    domain_start = n + int(metric_offset[-1])
    nv = len(vp)
    flat = vp.ravel()
    kind = ids.kind(flat).astype(np.int64)
    points = np.full((len(flat), MAX_POINTS), -1, dtype=np.int64)
    fixed_normal = np.zeros((len(flat), 3))
    fixed_offset = np.zeros(len(flat))

    x = np.repeat(np.asarray(d.vertices, dtype=float), 3, axis=0)
    s = kind == PLANE_SEPARATOR
    sep = _genuine_separators(ids.separator(flat), s, x, d, metric_offset)[s]
    site = cones.sep_site[sep]
    points[s, 0] = site
    points[s, 1:3] = n + metric_offset[site][:, None] + cones.sep_edge[sep]

    v = kind == PLANE_BISECTOR
    cone_vertex = n + np.concatenate([m.faces + metric_offset[i] for i, m in enumerate(d.metrics)])
    for cone, first in zip(ids.bisector_cones(flat[v]), (0, 4)):
        points[v, first] = cones.cone_site[cone]
        points[v, first + 1:first + 4] = cone_vertex[cone]

    b = kind == PLANE_BOUNDARY
    boundary_plane = flat.copy()
    if d.domain.is_box:
        tri_plane = box_face_planes(d.domain)
    else:
        # a plane facing both ways (faces of a non-convex domain) has two ids; the vertex follows the
        # triangle holding it, whichever way that faces
        opposite = opposite_planes(d.domain)
        merged = 6 + np.minimum(np.arange(len(opposite)), opposite)
        tri_plane = merged[d.domain.face_plane]
        fixed = b & (flat < 6)
        kind[fixed] = KIND_FIXED
        fixed_normal[fixed] = d.planes.box_normal[flat[fixed]]
        fixed_offset[fixed] = d.planes.box_offset[flat[fixed]]
        b &= ~fixed
        boundary_plane[b] = merged[flat[b] - 6]
    tri = _holding_triangles(boundary_plane[b], x[b], tri_plane, d.domain.vertices, d.domain.faces)
    points[b, :3] = domain_start + d.domain.faces[tri]
    return VertexPlaneInputs(kind.reshape(nv, 3), points.reshape(nv, 3, MAX_POINTS),
                             fixed_normal.reshape(nv, 3, 3), fixed_offset.reshape(nv, 3), n, metric_offset,
                             len(d.domain.vertices))


def _wedge_coordinates(w, a, b):
    """``(alpha, beta, residual)`` of ``w ~ alpha a + beta b`` (least squares), all ``(m,)``."""
    g11, g12, g22 = (a * a).sum(-1), (a * b).sum(-1), (b * b).sum(-1)
    r1, r2 = (w * a).sum(-1), (w * b).sum(-1)
    det = g11 * g22 - g12 * g12
    alpha = (g22 * r1 - g12 * r2) / det
    beta = (g11 * r2 - g12 * r1) / det
    return alpha, beta, np.linalg.norm(w - alpha[..., None] * a - beta[..., None] * b, axis=-1)


def _genuine_separators(sep, is_sep, x, d, metric_offset, tol=1e-9):
    """Separators that bound the vertex's cones: ``sep`` with every non-genuine one replaced.

    A separator plane (site ``c``, metric edge ``a, b``) is genuine at ``x`` when ``x - c`` lies in the
    edge's wedge ``{alpha a + beta b : alpha, beta >= 0}``. Symmetric metrics (great circles of an
    icosahedron, the coordinate planes of a subdivided octahedron) make other separators of the same site
    contain ``x`` too; they hold the vertex only while that symmetry lasts (radii and rotations keep it,
    general moves of metric vertices do not), so each is swapped for the genuine separator of the same site
    through ``x`` that leaves the triple best conditioned.
    """
    cones = d.planes.cones
    sep = sep.copy()
    slots = np.flatnonzero(is_sep)
    site = cones.sep_site[sep[slots]]
    vertices = np.concatenate([m.vertices for m in d.metrics])
    edge = metric_offset[site][:, None] + cones.sep_edge[sep[slots]]
    w = x[slots] - d.sites[site]
    alpha, beta, _ = _wedge_coordinates(w, vertices[edge[:, 0]], vertices[edge[:, 1]])
    size = np.linalg.norm(w, axis=1)
    bad = slots[(alpha * np.linalg.norm(vertices[edge[:, 0]], axis=1) < -tol * size)
                | (beta * np.linalg.norm(vertices[edge[:, 1]], axis=1) < -tol * size)]
    if len(bad) == 0:
        return sep
    first = np.searchsorted(cones.sep_site, np.arange(len(d.sites) + 1))
    normal_of = {}
    for f in bad:
        i = int(cones.sep_site[sep[f]])
        cand = np.arange(first[i], first[i + 1])
        e = metric_offset[i] + cones.sep_edge[cand]
        a, b = vertices[e[:, 0]], vertices[e[:, 1]]
        wi = x[f] - d.sites[i]
        al, be, res = _wedge_coordinates(wi[None], a, b)
        size = np.linalg.norm(wi)
        ok = ((al * np.linalg.norm(a, axis=1) >= -tol * size) & (be * np.linalg.norm(b, axis=1) >= -tol * size)
              & (res <= tol * size))
        if not ok.any():
            continue
        # conditioning with the triple's two other planes (as already repaired)
        v, k = divmod(int(f), 3)
        if v not in normal_of:
            n_v, _ = d.planes.coefficients(d.vertex_planes[v])
            normal_of[v] = n_v / np.linalg.norm(n_v, axis=1, keepdims=True)
        rest = normal_of[v][[q for q in range(3) if q != k]]
        n_c = np.cross(a[ok], b[ok])
        n_c /= np.linalg.norm(n_c, axis=1, keepdims=True)
        det = np.abs(n_c @ np.cross(rest[0], rest[1]))
        best = int(np.argmax(det))
        sep[f] = cand[ok][best]
        normal_of[v][k] = n_c[best]
    return sep


def _holding_triangles(plane, x, tri_plane, vertices, faces):
    """For points ``x`` on boundary planes ``plane``: the triangle of that plane holding each point (the
    largest smallest barycentric coordinate)."""
    out = np.full(len(plane), -1, dtype=np.int64)
    order = np.argsort(tri_plane, kind="stable")
    starts = np.searchsorted(tri_plane[order], np.arange(tri_plane.max() + 2))
    for p in np.unique(plane):
        cand = order[starts[p]:starts[p + 1]] if 0 <= p <= tri_plane.max() else order[:0]
        if len(cand) == 0:
            raise ValueError(f"boundary plane {p} has no domain triangle")
        who = np.flatnonzero(plane == p)
        p0 = vertices[faces[cand, 0]]
        e1 = vertices[faces[cand, 1]] - p0
        e2 = vertices[faces[cand, 2]] - p0
        g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        det = g11 * g22 - g12 * g12
        step = max(1, _BARYCENTRIC_PAIRS // len(cand))
        for lo in range(0, len(who), step):
            w = x[who[lo:lo + step], None, :] - p0[None]
            r1, r2 = (w * e1).sum(2), (w * e2).sum(2)
            l1 = (g22 * r1 - g12 * r2) / det
            l2 = (g11 * r2 - g12 * r1) / det
            score = np.minimum(np.minimum(l1, l2), 1.0 - l1 - l2)
            out[who[lo:lo + step]] = cand[np.argmax(score, axis=1)]
    return out


def plane_coefficients(inputs, points):
    """``(normals (nv, 3, 3), offsets (nv, 3))`` of every vertex's planes, from the stacked input points.

    A pure function of ``points``: finite differences of it (and of :func:`solve_vertices`) are the
    closed-form maps the Jacobians differentiate.
    """
    kind = inputs.kind.ravel()
    idx = inputs.points.reshape(-1, MAX_POINTS)
    normal = inputs.fixed_normal.reshape(-1, 3).copy()
    offset = inputs.fixed_offset.ravel().copy()
    for k, fn in ((PLANE_BOUNDARY, boundary_plane), (PLANE_SEPARATOR, separator_plane)):
        m = kind == k
        normal[m], offset[m] = fn(*(points[idx[m, q]] for q in range(3)))
    m = kind == PLANE_BISECTOR
    i = idx[m]
    normal[m], offset[m] = bisector_plane(points[i[:, 0]], points[i[:, 1:4]], points[i[:, 4]], points[i[:, 5:8]])
    return normal.reshape(-1, 3, 3), offset.reshape(-1, 3)


def solve_vertices(inputs, points):
    """``(nv, 3)``: every vertex re-solved from its three planes evaluated at ``points``."""
    normal, offset = plane_coefficients(inputs, points)
    # unit normals: boundary planes from triangle corners scale as length^2, bisectors as 1 / length, so
    # unscaled rows would make the solve ill-conditioned at small or large scales
    length = np.linalg.norm(normal, axis=2)
    return np.linalg.solve(normal / length[..., None], -(offset / length)[..., None])[..., 0]


def plane_gradients(inputs, points, x):
    """``(nv, 3, 8, 3)``: gradient of each plane's residual ``phi(x)`` w.r.t. its input points
    (``inputs.points`` order; zero for unused slots and constant planes)."""
    kind = inputs.kind.ravel()
    idx = inputs.points.reshape(-1, MAX_POINTS)
    xr = np.repeat(np.asarray(x, dtype=float), 3, axis=0)
    grad = np.zeros((len(kind), MAX_POINTS, 3))
    for k, fn in ((PLANE_BOUNDARY, boundary_gradient), (PLANE_SEPARATOR, separator_gradient)):
        m = kind == k
        grad[m, :3] = fn(*(points[idx[m, q]] for q in range(3)), xr[m])
    m = kind == PLANE_BISECTOR
    i = idx[m]
    grad[m] = bisector_gradient(points[i[:, 0]], points[i[:, 1:4]], points[i[:, 4]], points[i[:, 5:8]], xr[m])
    return grad.reshape(-1, 3, MAX_POINTS, 3)


# --------------------------------------------------------------------------- assembly


@njit(cache=True)
def _collect_blocks(points_v, block, buf):
    """Sorted distinct column blocks of one vertex's input points; returns their count."""
    u = 0
    for k in range(3):
        for e in range(points_v.shape[1]):
            p = points_v[k, e]
            if p < 0 or block[p] < 0:
                continue
            b = block[p]
            q = 0
            while q < u and buf[q] < b:
                q += 1
            if q < u and buf[q] == b:
                continue
            for r in range(u, q, -1):
                buf[r] = buf[r - 1]
            buf[q] = b
            u += 1
    return u


@njit(cache=True)
def _inverses(a):
    """``(m, 3, 3)`` inverses of ``(m, 3, 3)`` matrices, column by column with ``_solve3`` (pivoted
    elimination). Instead of ``np.linalg.inv``: LAPACK inverts each 3 x 3 as a solve with three right-hand
    sides, which threaded OpenBLAS parallelises, and on a busy machine its threads' hand-offs made it 5 to 70
    times slower."""
    out = np.empty_like(a)
    system = np.empty((3, 3))
    unit = np.empty(3)
    column = np.empty(3)
    for v in range(a.shape[0]):
        for c in range(3):
            for r in range(3):  # (element by element: a row assignment compiles a shape-mismatch message)
                for k in range(3):
                    system[r, k] = a[v, r, k]
            unit[:] = 0.0
            unit[c] = 1.0
            _solve3(system, unit, column)
            for r in range(3):
                out[v, r, c] = column[r]
    return out


@njit(cache=True)
def _assemble_csr(ainv, grads, points, block):
    """CSR arrays of ``dx/du = -A^-1 dphi/du`` (rows ``3 v + m``, columns ``3 block[p] + l``), duplicate
    points of one vertex summed."""
    nv = points.shape[0]
    slots = 3 * points.shape[2]
    buf = np.empty(slots, np.int64)
    indptr = np.zeros(3 * nv + 1, np.int64)
    for v in range(nv):
        u = _collect_blocks(points[v], block, buf)
        for m in range(3):
            indptr[3 * v + m + 1] = indptr[3 * v + m] + 3 * u
    indices = np.empty(indptr[-1], np.int64)
    data = np.empty(indptr[-1])
    h = np.zeros((slots, 3, 3))
    for v in range(nv):
        u = _collect_blocks(points[v], block, buf)
        h[:u] = 0.0
        for k in range(3):
            for e in range(points.shape[2]):
                p = points[v, k, e]
                if p < 0 or block[p] < 0:
                    continue
                q = 0
                while buf[q] != block[p]:
                    q += 1
                for l in range(3):
                    h[q, k, l] += grads[v, k, e, l]
        for m in range(3):
            start = indptr[3 * v + m]
            for q in range(u):
                for l in range(3):
                    indices[start + 3 * q + l] = 3 * buf[q] + l
                    data[start + 3 * q + l] = -(ainv[v, m, 0] * h[q, 0, l] + ainv[v, m, 1] * h[q, 1, l]
                                                + ainv[v, m, 2] * h[q, 2, l])
    return indptr, indices, data


def points_jacobian(inputs, points, x, block, n_blocks):
    """Sparse ``(3 nv, 3 n_blocks)`` derivative of the vertices ``x`` w.r.t. the input points mapped to
    column blocks by ``block`` (``(n_points,)``, ``-1``: left out)."""
    normal, _ = plane_coefficients(inputs, points)
    ainv = _inverses(np.ascontiguousarray(normal, dtype=np.float64))
    grads = np.ascontiguousarray(plane_gradients(inputs, points, x))
    indptr, indices, data = _assemble_csr(ainv, grads, np.ascontiguousarray(inputs.points),
                                          np.ascontiguousarray(block, dtype=np.int64))
    out = sp.csr_matrix((data, indices, indptr), shape=(3 * len(x), 3 * n_blocks))
    out.has_sorted_indices = True
    return out


def jacobian(d):
    """``d.jacobian()``: sparse ``(3 nv, 3 n + sum_i 3 V_i)`` derivative of the vertex coordinates (rows
    ``x0, y0, z0, x1, ...``) w.r.t. the site coordinates (first ``3 n`` columns), then the vertex
    coordinates of the metric of site 0, site 1, ... (each ``x0, y0, z0, x1, ...``, in the site's frame).

    A metric shared by several sites still gets its own columns for each site.
    """
    inputs = vertex_plane_inputs(d)
    n_main = inputs.n_sites + int(inputs.metric_offset[-1])
    block = np.full(inputs.n_points, -1, dtype=np.int64)
    block[:n_main] = np.arange(n_main)
    return points_jacobian(inputs, diagram_inputs(d), d.vertices, block, n_main)


def domain_jacobian(d):
    """``d.domain_jacobian()``: sparse ``(3 nv, 3 D)`` derivative of the vertex coordinates w.r.t. the
    domain's vertex coordinates (``d.domain.vertices``, each ``x, y, z``); see the module notes for the
    choice of triangle on a planar face."""
    inputs = vertex_plane_inputs(d)
    n_main = inputs.n_sites + int(inputs.metric_offset[-1])
    block = np.full(inputs.n_points, -1, dtype=np.int64)
    block[n_main:] = np.arange(inputs.n_domain_vertices)
    return points_jacobian(inputs, diagram_inputs(d), d.vertices, block, inputs.n_domain_vertices)


# --------------------------------------------------------------------------- design parameters


def parameter_jacobian(d, base_metrics, euler, radii=None):
    """``d.parameter_jacobian(base_metrics, euler, radii)``: sparse ``(3 nv, 3 n + 3 n + sum_i V_i)``
    derivative of the vertex coordinates w.r.t. the design parameters: site coordinates (``3 n``), per-site
    Euler angles (``3 n``: alpha, beta, gamma of site 0, then site 1, ...) and per-site vertex radii
    (``sum_i V_i``, site by site), for a diagram built with
    ``geometry.metric_parameters.design_metrics(base_metrics, euler, radii)``.

    Raises
    ------
    ValueError
        If the diagram's metrics are not those design metrics (vertices differ by more than ``1e-9`` of the
        metric's size).
    """
    n = len(d.sites)
    base, euler, radii = design_arguments(base_metrics, euler, radii, n)
    for i, (m, e, r) in enumerate(zip(base, euler, radii)):
        expected = (m.directions * r[:, None]) @ euler_matrix(e).T
        have = d.metrics[i].vertices
        if have.shape != expected.shape or np.abs(have - expected).max() > 1e-9 * np.abs(expected).max():
            raise ValueError(f"metric of site {i} is not base.with_radii(radii[{i}]).rotated(euler[{i}])")
    j = jacobian(d).tocsc()
    chain = metric_parameter_jacobian(base, euler, radii).tocsc()
    return sp.hstack([j[:, :3 * n], j[:, 3 * n:] @ chain], format="csr")
