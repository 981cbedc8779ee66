"""Slow, obviously-correct reference implementations: the test oracles.

Nothing here imports the construction of ``starvoronoi``. A metric is used only
through its ``.vertices`` / ``.faces`` arrays (or a ``(vertices, faces)`` pair),
a domain only through its triangle mesh (``.vertices`` / ``.faces``, or the
corners of a box). Everything is plain NumPy / SciPy, written for clarity.

The main entry point is :func:`check_diagram`, which runs every oracle on a
diagram ``d = sv.voronoi(sites, metrics, domain)`` and raises ``AssertionError``
with a message naming the failed oracle.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# --------------------------------------------------------------------------
# Tolerances of the oracles (relative to the scale named in each comment)
# --------------------------------------------------------------------------

CONE_TOL = 1e-12  # cone coordinates >= -CONE_TOL * |w|_1 (scale-free)
EQUIDISTANT_RTOL = 1e-9  # |d_i - d_j| relative to the distance itself
NEARER_RTOL = 1e-9  # "no other site nearer" relative to the distance
TIE_RTOL = 1e-9  # best and second-best distances this close: a tie, skipped
DIST_FLOOR_RTOL = 1e-12  # plus an absolute floor on distances: this x size / r_min
# (coordinates carry ~1e-16 x size rounding, so tiny distances cannot be relatively exact)
VOLUME_RTOL = 1e-9  # sum of cell volumes vs domain volume
WELD_RTOL = 1e-10  # two vertices closer than this x size: stored twice (config.VERTEX_MERGE_REL_DIAGONAL)
ONSURFACE_RTOL = 1e-9  # boundary points off the domain surface, x size
TJUNCTION_RTOL = 1e-10  # vertex this close to an edge interior, x size (the weld resolution)
NORMAL_STEP = 1e-6  # step along a normal, x size, for the orientation oracle
WINDING_ATOL = 1e-6  # |winding - integer|
DEGENERATE_RTOL = 1e-12  # area / longest_edge^2 below this: a collinear triangle


# --------------------------------------------------------------------------
# Small meshes, built here so that the oracles do not depend on the library
# --------------------------------------------------------------------------


def box_mesh(lo, hi):
    """Closed, outward-oriented triangle mesh of an axis-aligned box.

    Returns ``(vertices (8,3), triangles (12,3))``.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    v = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
    # vertex k has bit a set when coordinate a is at hi
    quads = [(0, 2, 6, 4), (1, 3, 7, 5), (0, 1, 5, 4), (2, 3, 7, 6), (0, 1, 3, 2), (4, 5, 7, 6)]
    centre = 0.5 * (lo + hi)
    tris = []
    for q in quads:
        a, b, c, e = q
        nrm = np.cross(v[b] - v[a], v[c] - v[a])
        if nrm @ (v[list(q)].mean(axis=0) - centre) < 0:  # orient outward
            a, b, c, e = e, c, b, a
        tris.append((a, b, c))
        tris.append((a, c, e))
    t = np.array(tris, dtype=np.int64)
    return v, t


def octahedron_mesh():
    """Regular octahedron with vertices at distance 1 (its distance is the L1 norm)."""
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    t = []
    for sx in (0, 1):
        for sy in (2, 3):
            for sz in (4, 5):
                tri = [sx, sy, sz]
                if np.linalg.det(v[tri]) < 0:
                    tri = tri[::-1]
                t.append(tri)
    return v, np.array(t, dtype=np.int64)


def cube_metric_mesh():
    """Cube with corners (±1,±1,±1): its distance is the L-infinity norm."""
    v, t = box_mesh([-1, -1, -1], [1, 1, 1])
    return v, t


def convex_hull_mesh(points):
    """Outward-oriented convex hull of points around the origin (scipy.spatial)."""
    from scipy.spatial import ConvexHull

    points = np.asarray(points, float)
    hull = ConvexHull(points)
    t = hull.simplices.astype(np.int64).copy()
    for k, tri in enumerate(t):
        if np.linalg.det(points[tri]) < 0:
            t[k] = tri[::-1]
    return points, t


def icosahedron_mesh():
    """Regular icosahedron, vertices at distance 1 from the origin."""
    phi = (1 + 5**0.5) / 2
    v = []
    for a in (-1, 1):
        for b in (-phi, phi):
            v += [(0, a, b), (a, b, 0), (b, 0, a)]
    v = np.array(v, float)
    v /= np.linalg.norm(v, axis=1)[:, None]
    return convex_hull_mesh(v)


def tetrahedron_mesh():
    """Regular tetrahedron, vertices at distance 1 from the origin."""
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / 3**0.5
    return convex_hull_mesh(v)


def triangulate_polygon(poly):
    """Ear-clipping triangulation of a simple counter-clockwise 2D polygon.

    ``poly (k,2)`` -> ``(k-2, 3)`` indices into ``poly``. Slow, for small
    hand-made domain polygons only.
    """
    poly = np.asarray(poly, float)
    idx = list(range(len(poly)))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    out = []
    guard = 0
    while len(idx) > 3:
        guard += 1
        if guard > 10 * len(poly) ** 2:
            raise ValueError("ear clipping failed: polygon not simple or not CCW")
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= 1e-14:
                continue
            inside = False
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                p = poly[j]
                if cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0:
                    inside = True
                    break
            if inside:
                continue
            out.append((i0, i1, i2))
            idx.pop(k)
            break
    out.append(tuple(idx))
    return np.array(out, dtype=np.int64)


def prism_mesh(polygon, z0, z1):
    """Closed outward mesh of a simple CCW polygon ``(k,2)`` extruded over ``[z0, z1]``."""
    polygon = np.asarray(polygon, float)
    k = len(polygon)
    v = np.vstack([np.c_[polygon, np.full(k, z0)], np.c_[polygon, np.full(k, z1)]])
    cap = triangulate_polygon(polygon)
    tris = [tri[::-1] for tri in cap]  # bottom: normal -z
    tris += [tri + k for tri in cap]  # top: normal +z
    for a in range(k):
        b = (a + 1) % k
        tris.append((a, b, b + k))
        tris.append((a, b + k, a + k))
    t = np.array(tris, dtype=np.int64)
    assert signed_volume(v, t) > 0
    return v, t


def l_shape_mesh(size=1.0):
    """Non-convex L-shaped prism: ``[0,s]^3`` minus ``[s/2,s] x [s/2,s] x [0,s]``."""
    s = float(size)
    poly = np.array([[0, 0], [s, 0], [s, s / 2], [s / 2, s / 2], [s / 2, s], [0, s]])
    return prism_mesh(poly, 0.0, s)


def rotation_matrix(euler):
    """Rotation matrix from three angles (z-y-x order). Only used to make test data."""
    a, b, c = euler
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cc, -sc], [0, sc, cc]])
    return rz @ ry @ rx


# --------------------------------------------------------------------------
# Access to library objects through their arrays only
# --------------------------------------------------------------------------


def metric_arrays(metric):
    """``(vertices, faces)`` of a metric given as an object or a pair."""
    if isinstance(metric, (tuple, list)) and len(metric) == 2 and not hasattr(metric, "vertices"):
        v, f = metric
    else:
        v, f = metric.vertices, metric.faces
    return np.asarray(v, float), np.asarray(f, np.int64)


def metric_list(metrics, n):
    """One ``(vertices, faces)`` pair per site from a single metric or a sequence."""
    if hasattr(metrics, "vertices") or (
        isinstance(metrics, tuple) and len(metrics) == 2 and np.ndim(metrics[0]) == 2
    ):
        m = metric_arrays(metrics)
        return [m] * n
    metrics = list(metrics)
    if len(metrics) != n:
        raise ValueError(f"{len(metrics)} metrics for {n} sites")
    return [metric_arrays(m) for m in metrics]


def domain_mesh(domain):
    """``(vertices, triangles)`` of a domain: an object with a mesh, a box, or a pair."""
    if isinstance(domain, (tuple, list)) and len(domain) == 2:
        v, t = domain
        v = np.asarray(v, float)
        if v.shape == (3,):  # (lo, hi)
            return box_mesh(domain[0], domain[1])
        return v, np.asarray(t, np.int64)
    for fv, ft in (("vertices", "faces"), ("vertices", "triangles")):
        if hasattr(domain, fv) and hasattr(domain, ft):
            return np.asarray(getattr(domain, fv), float), np.asarray(getattr(domain, ft), np.int64)
    for lo, hi in (("lo", "hi"), ("low", "high"), ("min", "max")):
        if hasattr(domain, lo) and hasattr(domain, hi):
            return box_mesh(getattr(domain, lo), getattr(domain, hi))
    raise TypeError(f"cannot read a triangle mesh from domain {domain!r}")


# --------------------------------------------------------------------------
# Star-shaped distance, by brute force over the faces of the metric
# --------------------------------------------------------------------------


def cone_inverses(metric_vertices, metric_faces):
    """``(F, 3, 3)`` inverses of the column matrices ``[a b c]`` of the faces.

    By the cofactor formula: the rows of ``[a b c]^-1`` are ``b x c``, ``c x a``,
    ``a x b`` over ``det = a . (b x c)``.
    """
    mv = np.asarray(metric_vertices, float)
    mf = np.asarray(metric_faces, np.int64)
    a, b, c = mv[mf[:, 0]], mv[mf[:, 1]], mv[mf[:, 2]]
    rows = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1)
    det = np.einsum("ij,ij->i", a, rows[:, 0])
    return rows / det[:, None, None]


def star_distance(points, site, metric_vertices, metric_faces):
    """Star-shaped distance ``d(p)`` from ``site`` with the given metric polyhedron.

    For each face ``(a, b, c)`` solve ``[a b c] w = p - site``; the face whose cone
    contains ``p - site`` (all ``w >= -CONE_TOL |w|_1``) gives ``d = sum(w)``.
    Among several accepting faces (on a cone boundary) the most interior one is
    taken; they agree there up to rounding.

    Parameters
    ----------
    points : (n, 3) float
    site : (3,) float
    metric_vertices : (V, 3) float
    metric_faces : (F, 3) int

    Returns
    -------
    (n,) float
    """
    points = np.atleast_2d(np.asarray(points, float))
    x = points - np.asarray(site, float)[None, :]
    inv = cone_inverses(metric_vertices, metric_faces)
    out = np.empty(len(x))
    chunk = max(1, 200_000 // max(1, len(inv)))
    for s in range(0, len(x), chunk):
        xs = x[s : s + chunk]
        w = (xs @ inv.reshape(-1, 3).T).reshape(len(xs), -1, 3)  # (n,F,3): w[n,f] = inv[f] @ x[n]
        l1 = np.abs(w).sum(axis=2)
        score = w.min(axis=2) / np.where(l1 > 0, l1, 1.0)  # scale-free "how interior"
        best = np.argmax(score, axis=1)
        ok = (score[np.arange(len(xs)), best] >= -CONE_TOL) | (l1.max(axis=1) == 0)
        if not ok.all():
            raise ValueError("a point lies in no cone: the metric is not star-shaped")
        out[s : s + chunk] = w[np.arange(len(xs)), best].sum(axis=1)
    return out


def star_distance_by_ray(points, site, metric_vertices, metric_faces):
    """Second, independent oracle: ``|p - c| / t`` where ``c + t u`` hits the surface.

    Möller–Trumbore ray/triangle intersection, one ray per point. Works for
    non-convex star-shaped metrics (exactly one hit per ray). Slow.
    """
    points = np.atleast_2d(np.asarray(points, float))
    x = points - np.asarray(site, float)[None, :]
    mv = np.asarray(metric_vertices, float)
    mf = np.asarray(metric_faces, np.int64)
    a, b, c = mv[mf[:, 0]], mv[mf[:, 1]], mv[mf[:, 2]]
    e1, e2 = b - a, c - a
    out = np.zeros(len(x))
    for k, p in enumerate(x):
        r = np.linalg.norm(p)
        if r == 0:
            continue
        u = p / r
        h = np.cross(u[None, :], e2)
        det = np.einsum("fi,fi->f", e1, h)
        s = -a  # ray origin 0
        with np.errstate(divide="ignore", invalid="ignore"):
            bu = np.einsum("fi,fi->f", s, h) / det
            q = np.cross(s, e1)
            bv = (q @ u) / det
            t = np.einsum("fi,fi->f", e2, q) / det
        eps = 1e-12
        hit = (np.abs(det) > 0) & (bu >= -eps) & (bv >= -eps) & (bu + bv <= 1 + eps) & (t > 0)
        ts = t[hit]
        if len(ts) == 0:
            raise ValueError("ray misses the metric surface")
        out[k] = r / ts.min()
    return out


def distance_matrix(points, sites, metrics):
    """``(n_points, n_sites)`` star distances, brute force over all sites."""
    sites = np.asarray(sites, float)
    ms = metric_list(metrics, len(sites))
    points = np.atleast_2d(np.asarray(points, float))
    D = np.empty((len(points), len(sites)))
    for i, (mv, mf) in enumerate(ms):
        D[:, i] = star_distance(points, sites[i], mv, mf)
    return D


def nearest_sites(points, sites, metrics):
    """Brute-force nearest site of every point.

    Returns
    -------
    labels : (n,) int     index of the nearest site
    dmin : (n,) float     its distance
    dsecond : (n,) float  second-smallest distance (inf with a single site)
    """
    D = distance_matrix(points, sites, metrics)
    labels = np.argmin(D, axis=1)
    if D.shape[1] == 1:
        return labels, D[:, 0].copy(), np.full(len(D), np.inf)
    part = np.partition(D, 1, axis=1)
    return labels, part[:, 0], part[:, 1]


# --------------------------------------------------------------------------
# Mesh primitives
# --------------------------------------------------------------------------


def triangle_normals(vertices, triangles, unit=True):
    """Right-hand-rule normals (length = 2 x area unless ``unit``)."""
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, np.int64)
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    if unit:
        ln = np.linalg.norm(n, axis=1)
        n = n / np.where(ln > 0, ln, 1.0)[:, None]
    return n


def triangle_areas(vertices, triangles):
    return 0.5 * np.linalg.norm(triangle_normals(vertices, triangles, unit=False), axis=1)


def signed_volume(vertices, triangles):
    """Volume enclosed by a closed, outward-oriented triangle mesh (divergence theorem)."""
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    if len(t) == 0:
        return 0.0
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    # translate to the centroid of the vertices used: less cancellation
    o = v[np.unique(t)].mean(axis=0)
    a, b, c = a - o, b - o, c - o
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def closed_oriented_problems(triangles, allow_pinch=False):
    """Why a triangle soup is not a closed, consistently oriented surface ('' if it is).

    Strict (default): no triangle repeats a vertex, and every directed edge
    ``(a, b)`` occurs exactly once and its reverse ``(b, a)`` exactly once.

    ``allow_pinch=True``: a directed edge may occur ``k > 1`` times if its
    reverse occurs exactly ``k`` times too: the surface is still closed and
    consistently oriented, but pinched along that edge (a cell touching itself
    along an edge, which happens in degenerate inputs with different metrics).
    """
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    if len(t) == 0:
        return "empty surface"
    bad = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 2] == t[:, 0])
    if bad.any():
        return f"{int(bad.sum())} triangle(s) repeat a vertex, e.g. {t[bad][0].tolist()}"
    e = np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    if (counts > 1).any() and not allow_pinch:
        k = np.argmax(counts > 1)
        return (
            f"{int((counts > 1).sum())} directed edge(s) used more than once "
            f"(inconsistent orientation or non-manifold), e.g. {uniq[k].tolist()} x{counts[k]}"
        )
    fwd = {(int(a), int(b)): int(c) for (a, b), c in zip(uniq, counts)}
    missing = [(a, b) for (a, b) in fwd if (b, a) not in fwd]
    if missing:
        return f"{len(missing)} edge(s) without their reverse (open surface), e.g. {list(missing[0])}"
    unbalanced = [(a, b) for (a, b), c in fwd.items() if fwd[(b, a)] != c]
    if unbalanced:
        a, b = unbalanced[0]
        return (
            f"{len(unbalanced)} edge(s) used a different number of times in each direction "
            f"(inconsistent orientation), e.g. {[a, b]} x{fwd[(a, b)]} vs x{fwd[(b, a)]}"
        )
    return ""


def is_closed_oriented(triangles):
    """True when every directed edge occurs exactly once and its reverse exactly once."""
    return closed_oriented_problems(triangles) == ""


def solid_angles(points, vertices, triangles):
    """``(n_points, n_triangles)`` signed solid angles, by L'Huilier's theorem.

    The area of the spherical triangle cut out of the unit sphere is its spherical excess
    ``E = 4 atan(sqrt(tan(s/2) tan((s-a)/2) tan((s-b)/2) tan((s-c)/2)))`` from its arc lengths
    ``a, b, c`` and half-perimeter ``s``; the sign is that of ``det[a, b, c]``. A different formula
    from the package's (Van Oosterom-Strackee, ``geometry/triangles.py``), so the two check each other.
    """
    p = np.atleast_2d(np.asarray(points, float))
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    A, B, C = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    out = np.empty((len(p), len(t)))
    chunk = max(1, 2_000_000 // max(1, len(t)))

    def arc(x, y):  # angle between directions, accurate near 0 and pi
        return np.arctan2(np.linalg.norm(np.cross(x, y), axis=2), np.einsum("nti,nti->nt", x, y))

    for s in range(0, len(p), chunk):
        ps = p[s : s + chunk, None, :]
        a, b, c = A[None] - ps, B[None] - ps, C[None] - ps
        bc, ca, ab = arc(b, c), arc(c, a), arc(a, b)
        half = (bc + ca + ab) / 2
        product = np.tan(half / 2) * np.tan((half - bc) / 2) * np.tan((half - ca) / 2) * np.tan((half - ab) / 2)
        excess = 4.0 * np.arctan(np.sqrt(np.clip(product, 0.0, None)))
        out[s : s + chunk] = np.sign(np.einsum("nti,nti->nt", a, np.cross(b, c))) * excess
    return out


def winding_number(points, vertices, triangles):
    """Generalized winding number of a triangle mesh at each point: sum of solid angles / 4 pi."""
    return solid_angles(points, vertices, triangles).sum(axis=1) / (4 * np.pi)


def closest_point_on_triangles(p, a, b, c):
    """Closest point to ``p`` on triangles ``(a, b, c)`` (all (n,3), broadcastable).

    The region-by-region method of Ericson, *Real-Time Collision Detection* §5.1.5.
    """
    p, a, b, c = np.broadcast_arrays(*(np.asarray(x, float) for x in (p, a, b, c)))
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    out = np.empty_like(p)
    done = np.zeros(len(p), bool)

    def put(mask, val):
        m = mask & ~done
        out[m] = val[m]
        done[m] = True

    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), a)
        put((d3 >= 0) & (d4 <= d3), b)
        put((d6 >= 0) & (d5 <= d6), c)
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + v[:, None] * ab)
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + w[:, None] * ac)
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + w[:, None] * (c - b))
        den = va + vb + vc
        v = vb / den
        w = vc / den
        put(np.ones(len(p), bool), a + v[:, None] * ab + w[:, None] * ac)
    return out


def point_triangle_distance(points, a, b, c):
    """Euclidean distance from each point to the triangle ``(a, b, c)`` (broadcast)."""
    p = np.atleast_2d(np.asarray(points, float))
    q = closest_point_on_triangles(p, a, b, c)
    return np.linalg.norm(np.broadcast_to(p, q.shape) - q, axis=1)


def point_mesh_distance(points, vertices, triangles):
    """Distance from each point to a triangle mesh and the index of the nearest triangle."""
    p = np.atleast_2d(np.asarray(points, float))
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, np.int64)
    best = np.full(len(p), np.inf)
    arg = np.zeros(len(p), np.int64)
    for k, tri in enumerate(t):
        dk = point_triangle_distance(p, v[tri[0]][None], v[tri[1]][None], v[tri[2]][None])
        better = dk < best
        best[better] = dk[better]
        arg[better] = k
    return best, arg


def sample_triangles(vertices, triangles, k, rng, include_centroid=True):
    """Points on each triangle: its centroid and ``k`` uniform random points.

    Returns ``(points (m,3), owner (m,))`` with ``owner`` the triangle index.
    """
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    A, B, C = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    pts, own = [], []
    if include_centroid:
        pts.append((A + B + C) / 3)
        own.append(np.arange(len(t)))
    for _ in range(k):
        r1 = rng.random(len(t))
        r2 = rng.random(len(t))
        s = np.sqrt(r1)
        u, w = 1 - s, s * (1 - r2)
        pts.append(u[:, None] * A + w[:, None] * B + (1 - u - w)[:, None] * C)
        own.append(np.arange(len(t)))
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    return np.vstack(pts), np.concatenate(own)


def random_points_in_mesh(vertices, triangles, n, rng):
    """``n`` uniform random points inside a closed mesh (rejection in its bounding box)."""
    v = np.asarray(vertices, float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    out = []
    count = 0
    for _ in range(1000):
        p = lo + (hi - lo) * rng.random((max(2 * n, 16), 3))
        inside = winding_number(p, v, triangles) > 0.5
        out.append(p[inside])
        count += int(inside.sum())
        if count >= n:
            break
    return np.vstack(out)[:n]


# --------------------------------------------------------------------------
# Diagram helpers
# --------------------------------------------------------------------------


def cell_surface(d, i):
    """Triangles of cell ``i``: its interfaces (flipped where ``i`` is the second site)
    and its boundary triangles. ``(m, 3)`` int, indices into ``d.vertices``."""
    it = np.asarray(d.interfaces, np.int64).reshape(-1, 3)
    isites = np.asarray(d.interface_sites, np.int64).reshape(-1, 2)
    bt = np.asarray(d.boundary, np.int64).reshape(-1, 3)
    bs = np.asarray(d.boundary_sites, np.int64).reshape(-1)
    first = it[isites[:, 0] == i]
    second = it[isites[:, 1] == i][:, ::-1]
    own = bt[bs == i]
    return np.vstack([first, second, own]).astype(np.int64)


def cell_volumes(d, n):
    """Signed volume of every cell surface."""
    v = np.asarray(d.vertices, float)
    return np.array([signed_volume(v, cell_surface(d, i)) for i in range(n)])


def cell_winding_numbers(d, n, points):
    """``(n_points, n)`` winding number of every cell surface at every point.

    Same as ``winding_number(points, d.vertices, cell_surface(d, i))`` for each ``i``
    but each triangle's solid angle is computed once and added to its cells
    (+ for the first site, - for the second, + for a boundary triangle's cell).
    """
    from scipy.sparse import coo_matrix

    v = np.asarray(d.vertices, float)
    it = np.asarray(d.interfaces, np.int64).reshape(-1, 3)
    isites = np.asarray(d.interface_sites, np.int64).reshape(-1, 2)
    bt = np.asarray(d.boundary, np.int64).reshape(-1, 3)
    bs = np.asarray(d.boundary_sites, np.int64).reshape(-1)
    tris = np.vstack([it, bt])
    ni = len(it)
    rows = np.concatenate([np.arange(ni), np.arange(ni), ni + np.arange(len(bt))])
    cols = np.concatenate([isites[:, 0], isites[:, 1], bs])
    vals = np.concatenate([np.ones(ni), -np.ones(ni), np.ones(len(bt))])
    S = coo_matrix((vals, (rows, cols)), shape=(len(tris), n)).tocsr()
    omega = solid_angles(points, v, tris)
    return np.asarray(S.T.dot(omega.T).T) / (4 * np.pi)


def _fail(name, msg):
    raise AssertionError(f"[oracle {name}] {msg}")


class Case:
    """Inputs and output of one diagram, read once, shared by the oracles."""

    def __init__(self, d, sites, metrics, domain, seed=0):
        self.d = d
        self.rng = np.random.default_rng(seed)
        self.sites = np.asarray(sites, float)
        self.n = len(self.sites)
        self.metrics = metric_list(metrics, self.n)
        self.dv, self.dt = domain_mesh(domain)
        self.size = float(np.linalg.norm(self.dv.max(axis=0) - self.dv.min(axis=0)))
        r_min = min(1.0 / np.linalg.norm(cone_inverses(mv, mf).sum(axis=1), axis=1).max() for mv, mf in self.metrics)
        self.dfloor = DIST_FLOOR_RTOL * self.size / r_min
        self.V = np.asarray(d.vertices)
        self.IT = np.asarray(d.interfaces)
        self.IS = np.asarray(d.interface_sites)
        self.BT = np.asarray(d.boundary)
        self.BS = np.asarray(d.boundary_sites)

    @property
    def alltris(self):
        return np.vstack([self.IT.reshape(-1, 3), self.BT.reshape(-1, 3)]).astype(np.int64)

    def distances(self, points):
        return distance_matrix(points, self.sites, self.metrics)


def check_structure(c, check_degenerate=True):
    """Shapes, dtypes, index ranges, finite coordinates, no degenerate triangles."""
    V, IT, IS, BT, BS, n = c.V, c.IT, c.IS, c.BT, c.BS, c.n
    if V.ndim != 2 or V.shape[1] != 3:
        _fail("structure", f"vertices shape {V.shape}, expected (nv, 3)")
    if V.dtype != np.float64:
        _fail("structure", f"vertices dtype {V.dtype}, expected float64")
    for name, arr, width in (("interfaces", IT, 3), ("interface_sites", IS, 2), ("boundary", BT, 3)):
        if arr.ndim != 2 or arr.shape[1] != width:
            _fail("structure", f"{name} shape {arr.shape}, expected (k, {width})")
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            _fail("structure", f"{name} dtype {arr.dtype}, expected an integer type")
    if BS.ndim != 1 or len(BS) != len(BT):
        _fail("structure", f"boundary_sites shape {BS.shape}, expected ({len(BT)},)")
    if BS.size and not np.issubdtype(BS.dtype, np.integer):
        _fail("structure", f"boundary_sites dtype {BS.dtype}, expected an integer type")
    if len(IS) != len(IT):
        _fail("structure", f"{len(IS)} interface_sites rows for {len(IT)} interfaces")
    if not np.isfinite(V).all():
        _fail("structure", "non-finite vertex coordinates")
    nv = len(V)
    for name, arr in (("interfaces", IT), ("boundary", BT)):
        if arr.size and (arr.min() < 0 or arr.max() >= nv):
            _fail("structure", f"{name} index out of range [0, {nv})")
    for name, arr in (("interface_sites", IS), ("boundary_sites", BS)):
        if arr.size and (arr.min() < 0 or arr.max() >= n):
            _fail("structure", f"{name} label out of range [0, {n})")
    c.IT, c.IS, c.BT, c.BS = (x.astype(np.int64) for x in (IT, IS, BT, BS))
    if (c.IS[:, 0] == c.IS[:, 1]).any():
        _fail("structure", f"interface between a cell and itself: {c.IS[c.IS[:, 0] == c.IS[:, 1]][0].tolist()}")
    if len(c.BT) == 0:
        _fail("structure", "no boundary triangles")
    T = c.alltris
    rep = (T[:, 0] == T[:, 1]) | (T[:, 1] == T[:, 2]) | (T[:, 2] == T[:, 0])
    if rep.any():
        _fail("structure", f"{int(rep.sum())} triangle(s) repeat a vertex, e.g. {T[rep][0].tolist()}")
    key, cnt = np.unique(np.sort(T, axis=1), axis=0, return_counts=True)
    if (cnt > 1).any():
        _fail(
            "structure",
            f"{int((cnt > 1).sum())} triangle(s) stored more than once (interfaces + boundary), "
            f"e.g. vertices {key[np.argmax(cnt > 1)].tolist()}",
        )
    if check_degenerate and len(T):
        P = V[T]
        e0, e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 1], P[:, 0] - P[:, 2]
        longest = np.max([(e * e).sum(axis=1) for e in (e0, e1, e2)], axis=0)
        area2 = np.linalg.norm(np.cross(e0, -e2), axis=1)  # 2 x area
        degen = area2 <= DEGENERATE_RTOL * longest
        if degen.any():
            k = int(np.argmax(degen))
            _fail(
                "structure",
                f"{int(degen.sum())} collinear (zero-area) triangle(s), e.g. {T[k].tolist()} "
                f"at {P[k].round(6).tolist()}",
            )


def check_unique_vertices(c):
    """(h) No two vertices closer than ``WELD_RTOL`` x size."""
    if len(c.V) > 1:
        pairs = cKDTree(c.V).query_pairs(WELD_RTOL * c.size, output_type="ndarray")
        if len(pairs):
            a, b = pairs[0]
            _fail(
                "h-unique",
                f"{len(pairs)} pair(s) of vertices closer than {WELD_RTOL:g} x size, "
                f"e.g. {a} and {b} at {c.V[a].tolist()}",
            )


def check_equidistant(c, samples_per_triangle=2, max_sample_points=30_000):
    """(a) Interface points equidistant from their two sites; no other site nearer."""
    V, IT, IS = c.V, c.IT, c.IS
    if len(IT) == 0:
        return
    pts, own = sample_triangles(V, IT, samples_per_triangle, c.rng)
    if len(pts) > max_sample_points:
        keep = c.rng.choice(len(pts), max_sample_points, replace=False)
        if len(IT) < max_sample_points:  # keep every centroid
            keep = np.union1d(np.arange(len(IT)), keep)[:max_sample_points]
        pts, own = pts[keep], own[keep]
    D = c.distances(pts)
    r = np.arange(len(pts))
    di = D[r, IS[own, 0]]
    dj = D[r, IS[own, 1]]
    dref = np.maximum(np.maximum(di, dj), 1e-300)
    excess = np.abs(di - dj) - (EQUIDISTANT_RTOL * dref + c.dfloor)
    gap = np.abs(di - dj) / dref
    k = int(np.argmax(excess))
    if excess[k] > 0:
        _fail(
            "a-equidistant",
            f"interface triangle {own[k]} (sites {IS[own[k]].tolist()}) point {pts[k].tolist()}: "
            f"d_i={di[k]!r}, d_j={dj[k]!r}, relative gap {gap[k]:.3g} > {EQUIDISTANT_RTOL:g} "
            f"({int((excess > 0).sum())} of {len(pts)} sample points fail)",
        )
    dmin = D.min(axis=1)
    nearer = (np.minimum(di, dj) - dmin) - (NEARER_RTOL * dref + c.dfloor)
    k = int(np.argmax(nearer))
    if nearer[k] > 0:
        _fail(
            "a-equidistant",
            f"interface triangle {own[k]} (sites {IS[own[k]].tolist()}) point {pts[k].tolist()}: "
            f"site {int(np.argmin(D[k]))} is nearer ({dmin[k]!r} < {min(di[k], dj[k])!r}); "
            f"{int((nearer > 0).sum())} of {len(pts)} sample points fail",
        )


def check_orientation(c, max_triangles=5000):
    """(b) Each interface normal points from its first site into its second.

    A point ``NORMAL_STEP x size`` along +normal from the centroid must be nearer
    to ``j`` than to ``i``, along -normal nearer to ``i``; triangles too small for
    that step are skipped. On fat triangles (inradius > 1000 steps) ``j`` / ``i``
    must also be the nearest of all sites there.
    """
    V, IT, IS = c.V, c.IT, c.IS
    if len(IT) == 0:
        return
    eps = NORMAL_STEP * c.size
    idx = np.nonzero(_inradius(V[IT]) > 10 * eps)[0]
    if len(idx) > max_triangles:
        idx = c.rng.choice(idx, max_triangles, replace=False)
    if len(idx) == 0:
        return
    cen = V[IT[idx]].mean(axis=1)
    nrm = triangle_normals(V, IT[idx])
    Dp = c.distances(cen + eps * nrm)
    Dm = c.distances(cen - eps * nrm)
    rr = np.arange(len(idx))
    i_, j_ = IS[idx, 0], IS[idx, 1]
    # exact ties (identical cone functions, as in lattices) belong to the lower site index (the
    # construction's documented rule), so a tie on one side is right when that side's cell has the lower index
    tie = 1e-12 * np.maximum(Dp.max(axis=1), Dm.max(axis=1))
    beats_plus = (Dp[rr, j_] < Dp[rr, i_] - tie) | ((np.abs(Dp[rr, j_] - Dp[rr, i_]) <= tie) & (j_ < i_))
    beats_minus = (Dm[rr, i_] < Dm[rr, j_] - tie) | ((np.abs(Dm[rr, i_] - Dm[rr, j_]) <= tie) & (i_ < j_))
    wrong = ~beats_plus | ~beats_minus
    if wrong.any():
        k = int(np.argmax(wrong))
        _fail(
            "b-orientation",
            f"{int(wrong.sum())} of {len(idx)} tested interface triangles point the wrong way, "
            f"e.g. triangle {idx[k]} (i, j) = {IS[idx[k]].tolist()}: at +normal d_i={Dp[k, i_[k]]:.9g}, "
            f"d_j={Dp[k, j_[k]]:.9g}; at -normal d_i={Dm[k, i_[k]]:.9g}, d_j={Dm[k, j_[k]]:.9g}",
        )
    fat = _inradius(V[IT[idx]]) > 1000 * eps
    if fat.any():
        def bad(Dx, want):
            dw = Dx[rr, want]
            return fat & ((dw - Dx.min(axis=1)) > NEARER_RTOL * dw + c.dfloor)

        bp, bm = bad(Dp, j_), bad(Dm, i_)
        if (bp | bm).any():
            k = int(np.argmax(bp | bm))
            _fail(
                "b-orientation",
                f"interface triangle {idx[k]} (i, j) = {IS[idx[k]].tolist()}: site "
                f"{int(np.argmin(Dp[k] if bp[k] else Dm[k]))} is nearest just beside it",
            )


def check_closed_cells(c, allow_pinch=True):
    """(c) Each cell surface closed, consistently oriented, with positive volume.

    ``allow_pinch``: accept a cell touching itself along an edge (each directed
    edge used as often as its reverse); ``False`` demands a manifold surface.
    """
    vols = np.zeros(c.n)
    for i in range(c.n):
        surf = cell_surface(c.d, i)
        prob = closed_oriented_problems(surf, allow_pinch=allow_pinch)
        if prob:
            _fail("c-closed", f"cell {i}: {prob}")
        vols[i] = signed_volume(c.V, surf)
        if not vols[i] > 0:
            _fail("c-closed", f"cell {i} has volume {vols[i]!r} <= 0 (inward-oriented?)")
    c.volumes = vols
    return vols


def check_volume_sum(c):
    """(d) Cell volumes sum to the domain volume."""
    vols = getattr(c, "volumes", None)
    if vols is None:
        vols = cell_volumes(c.d, c.n)
    dom = signed_volume(c.dv, c.dt)
    if abs(vols.sum() - dom) > VOLUME_RTOL * abs(dom):
        _fail(
            "d-volume",
            f"cell volumes sum to {vols.sum()!r}, domain volume {dom!r} "
            f"(relative error {abs(vols.sum() - dom) / dom:.3g} > {VOLUME_RTOL:g})",
        )
    return dom


def check_boundary(c):
    """(g) Boundary triangles lie on the domain surface, face outward, cover it,
    and are labelled by the nearest site of their centroid (ties skipped)."""
    V, BT, BS = c.V, c.BT, c.BS
    bpts, _ = sample_triangles(V, BT, 1, c.rng)
    bpts = np.vstack([bpts, V[np.unique(BT)]])
    dist, _ = point_mesh_distance(bpts, c.dv, c.dt)
    k = int(np.argmax(dist))
    if dist[k] > ONSURFACE_RTOL * c.size:
        _fail("g-boundary", f"boundary point {bpts[k].tolist()} is {dist[k]:.3g} off the domain surface")
    cen = V[BT].mean(axis=1)
    _, near_tri = point_mesh_distance(cen, c.dv, c.dt)
    nb = triangle_normals(V, BT)
    nd = triangle_normals(c.dv, c.dt)[near_tri]
    cosang = np.einsum("ij,ij->i", nb, nd)
    if (cosang < 1 - 1e-6).any():
        k = int(np.argmin(cosang))
        _fail(
            "g-boundary",
            f"boundary triangle {k} normal {nb[k].tolist()} disagrees with the domain normal "
            f"{nd[k].tolist()} there (inward, or not on the face)",
        )
    barea = triangle_areas(V, BT).sum()
    darea = triangle_areas(c.dv, c.dt).sum()
    if abs(barea - darea) > 1e-9 * darea:
        _fail("g-boundary", f"boundary triangles cover area {barea!r}, domain surface area {darea!r}")
    lab, d1, d2 = nearest_sites(cen, c.sites, c.metrics)
    clear = (d2 - d1) > TIE_RTOL * d2 + c.dfloor
    wrong = clear & (lab != BS)
    if wrong.any():
        k = int(np.argmax(wrong))
        _fail(
            "g-boundary",
            f"{int(wrong.sum())} boundary triangle(s) carry the wrong cell, e.g. triangle {k} "
            f"labelled {BS[k]} but the nearest site of its centroid is {lab[k]}",
        )


def check_no_tjunctions(c):
    """(f) No vertex of the combined mesh lies inside one of its edges."""
    V = c.V
    T = c.alltris
    used = np.unique(T)
    E = np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    E = np.unique(np.sort(E, axis=1), axis=0)
    tree = cKDTree(V[used])
    a, b = V[E[:, 0]], V[E[:, 1]]
    mid = 0.5 * (a + b)
    length = np.linalg.norm(b - a, axis=1)
    tol = TJUNCTION_RTOL * c.size
    cand = tree.query_ball_point(mid, 0.5 * length + tol)
    for e, lst in enumerate(cand):
        if len(lst) <= 2:
            continue
        ids = used[np.asarray(lst)]
        ids = ids[(ids != E[e, 0]) & (ids != E[e, 1])]
        q = V[ids]
        ab = b[e] - a[e]
        t = ((q - a[e]) @ ab) / (ab @ ab)
        foot = a[e] + t[:, None] * ab
        dd = np.linalg.norm(q - foot, axis=1)
        inner = (dd <= tol) & (t * length[e] > tol) & ((1 - t) * length[e] > tol)
        if inner.any():
            vtx = ids[inner][0]
            _fail(
                "f-tjunction",
                f"vertex {vtx} at {V[vtx].tolist()} lies inside edge {E[e].tolist()} (T-junction)",
            )


def check_winding_labels(c, n_points=300):
    """(e) Random points of the domain (and the sites themselves) lie in exactly
    one cell by generalized winding number, the brute-force nearest one."""
    n = c.n
    pts = random_points_in_mesh(c.dv, c.dt, n_points, c.rng)
    pts = np.vstack([c.sites, pts])
    W = cell_winding_numbers(c.d, n, pts)
    Wr = np.rint(W)
    off = np.abs(W - Wr).max(axis=1)
    lab, d1, d2 = nearest_sites(pts, c.sites, c.metrics)
    clear = (d2 - d1) > TIE_RTOL * d2 + c.dfloor
    # a site is never tied (distance 0 from itself only), but the winding number loses accuracy as
    # (size / distance to the surface)^2 * eps: sites hugging the domain boundary are not tested there
    near_wall = point_mesh_distance(c.sites, c.dv, c.dt)[0] < 1e-4 * c.size
    clear[:n] = ~near_wall
    k = int(np.argmax(np.where(clear, off, 0)))
    if clear[k] and off[k] > WINDING_ATOL:
        _fail(
            "e-winding",
            f"non-integer winding number {W[k][np.argmax(np.abs(W[k] - Wr[k]))]!r} at {pts[k].tolist()}",
        )
    ones = (Wr == 1).sum(axis=1)
    other = ((Wr != 0) & (Wr != 1)).any(axis=1)
    bad = clear & ((ones != 1) | other)
    if bad.any():
        k = int(np.argmax(bad))
        got = {int(j): float(W[k, j]) for j in np.nonzero(Wr[k])[0]}
        _fail("e-winding", f"point {pts[k].tolist()} has winding numbers {got} (expected exactly one cell with 1)")
    wl = np.argmax(Wr, axis=1)
    bad = clear & (wl != lab)
    if bad.any():
        k = int(np.argmax(bad))
        what = "site" if k < n else "random point"
        _fail(
            "e-winding",
            f"{int(bad.sum())} of {int(clear.sum())} points mislabelled, e.g. {what} {pts[k].tolist()} "
            f"lies in cell {wl[k]} but its nearest site is {lab[k]}",
        )


def check_diagram(
    d,
    sites,
    metrics,
    domain,
    *,
    samples_per_triangle=2,
    max_sample_points=30_000,
    n_winding_points=300,
    seed=0,
    check_degenerate=True,
    allow_pinch=True,
    max_orientation_triangles=5000,
):
    """Run every oracle on ``d = sv.voronoi(sites, metrics, domain)``.

    Raises ``AssertionError("[oracle X] ...")`` at the first failure:

    * ``structure``  shapes, dtypes, index ranges, finite vertices, no triangle
      repeating a vertex, collinear or stored twice, interface sites distinct,
      some boundary;
    * ``h-unique``   no two vertices closer than ``WELD_RTOL`` x size;
    * ``f-tjunction`` no vertex inside an edge of the combined mesh;
    * ``a-equidistant`` sampled interface points (centroid + random) equidistant
      from their two sites, no third site nearer;
    * ``b-orientation`` interface normals point from the first site into the second;
    * ``c-closed``   each cell surface closed, consistently oriented, positive volume
      (pinched along an edge allowed unless ``allow_pinch=False``);
    * ``d-volume``   cell volumes sum to the domain volume;
    * ``g-boundary`` boundary triangles on the domain surface, outward, covering
      its area, labelled by the nearest site;
    * ``e-winding``  random points (and the sites) lie in exactly one cell by
      winding number: the brute-force nearest one.

    ``sites``, ``metrics`` (one or one per site; objects with ``.vertices`` /
    ``.faces`` or pairs) and ``domain`` (an object with a mesh, or ``(lo, hi)``,
    or ``(vertices, faces)``) are the inputs given to the construction.
    Returns a dict of statistics.
    """
    c = Case(d, sites, metrics, domain, seed=seed)
    check_structure(c, check_degenerate=check_degenerate)
    check_unique_vertices(c)
    check_no_tjunctions(c)
    check_equidistant(c, samples_per_triangle, max_sample_points)
    check_orientation(c, max_orientation_triangles)
    vols = check_closed_cells(c, allow_pinch=allow_pinch)
    dom = check_volume_sum(c)
    check_boundary(c)
    check_winding_labels(c, n_winding_points)
    return {
        "n_vertices": len(c.V),
        "n_interfaces": len(c.IT),
        "n_boundary": len(c.BT),
        "volumes": vols,
        "domain_volume": dom,
    }


def _inradius(P):
    """Inradius of triangles ``P (m,3,3)``."""
    la = np.linalg.norm(P[:, 1] - P[:, 2], axis=1)
    lb = np.linalg.norm(P[:, 2] - P[:, 0], axis=1)
    lc = np.linalg.norm(P[:, 0] - P[:, 1], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    return 2 * area / np.maximum(la + lb + lc, 1e-300)


class HandDiagram:
    """A diagram given by its arrays, for testing the oracles without the construction."""

    def __init__(self, vertices, interfaces, interface_sites, boundary, boundary_sites):
        self.vertices = np.asarray(vertices, np.float64)
        self.interfaces = np.asarray(interfaces, np.int64).reshape(-1, 3)
        self.interface_sites = np.asarray(interface_sites, np.int64).reshape(-1, 2)
        self.boundary = np.asarray(boundary, np.int64).reshape(-1, 3)
        self.boundary_sites = np.asarray(boundary_sites, np.int64).reshape(-1)


def grid_cells_diagram(xs, ys, zs):
    """Exact hand-made diagram whose cells are the boxes of a rectilinear grid.

    ``xs, ys, zs`` are increasing grid coordinates (the domain is the box from
    their first to their last values). Cell ``(ix, iy, iz)`` has index
    ``(ix * (len(ys) - 1) + iy) * (len(zs) - 1) + iz``. Every grid face is
    split into two triangles; interfaces point from the lower cell to the upper.
    It is the exact diagram of sites at the box centres with the octahedron
    (L1) metric when the grid is uniform, and of slabs (one row) with sites on
    a line parallel to x at the right places.
    """
    g = [np.asarray(x, float) for x in (xs, ys, zs)]
    m = [len(x) for x in g]
    c_ = [k - 1 for k in m]
    verts = np.array([[x, y, z] for x in g[0] for y in g[1] for z in g[2]])

    def vid(i, j, k):
        return (i * m[1] + j) * m[2] + k

    def cid(i, j, k):
        return (i * c_[1] + j) * c_[2] + k

    interfaces, isites, boundary, bsites = [], [], [], []
    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        for p in range(m[axis]):  # plane index along axis
            for i in range(c_[u]):
                for j in range(c_[w]):
                    corners = []
                    for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        idx = [0, 0, 0]
                        idx[axis], idx[u], idx[w] = p, i + du, j + dw
                        corners.append(vid(*idx))
                    quad = np.array(corners)
                    # orient the quad so its normal is +axis
                    nrm = np.cross(verts[quad[1]] - verts[quad[0]], verts[quad[2]] - verts[quad[0]])
                    if nrm[axis] < 0:
                        quad = quad[::-1]
                    tris = [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
                    below = [0, 0, 0]
                    below[u], below[w] = i, j
                    if 0 < p < m[axis] - 1:
                        lo_c = list(below)
                        lo_c[axis] = p - 1
                        hi_c = list(below)
                        hi_c[axis] = p
                        interfaces += tris
                        isites += [(cid(*lo_c), cid(*hi_c))] * 2
                    elif p == 0:
                        below[axis] = 0
                        boundary += [t[::-1] for t in tris]  # normal -axis
                        bsites += [cid(*below)] * 2
                    else:
                        below[axis] = p - 1
                        boundary += tris
                        bsites += [cid(*below)] * 2
    return HandDiagram(verts, interfaces, isites, boundary, bsites)


def grid_sites(xs, ys, zs):
    """Centres of the boxes of :func:`grid_cells_diagram`, in its cell order."""
    cx, cy, cz = (0.5 * (np.asarray(x[1:], float) + np.asarray(x[:-1], float)) for x in (xs, ys, zs))
    return np.array([[x, y, z] for x in cx for y in cy for z in cz])


# --------------------------------------------------------------------------
# Test data
# --------------------------------------------------------------------------


def random_sites(n, domain, rng, margin=1e-3, separation=1e-3, max_tries=1000):
    """``n`` random sites inside ``domain``, at least ``margin`` from its surface
    and ``separation`` from each other (both in length units)."""
    dv, dt = domain_mesh(domain)
    lo, hi = dv.min(axis=0), dv.max(axis=0)
    out = np.zeros((0, 3))
    for _ in range(max_tries):
        p = lo + (hi - lo) * rng.random((2 * n + 8, 3))
        p = p[winding_number(p, dv, dt) > 0.5]
        if len(p):
            p = p[point_mesh_distance(p, dv, dt)[0] >= margin]
        for q in p:
            if len(out) == n:
                break
            if len(out) == 0 or np.linalg.norm(out - q, axis=1).min() >= separation:
                out = np.vstack([out, q])
        if len(out) == n:
            return out
    raise RuntimeError("could not place the sites")


def tie_fraction(sites, metrics, domain, n_points=2000, seed=0, rtol=1e-12):
    """Fraction of random domain points whose two nearest sites are tied.

    A positive fraction means the input has full-dimensional ties (e.g. L1 or
    L-infinity sites on a diagonal) and no diagram is well defined there: a test
    case must not be built like that.
    """
    rng = np.random.default_rng(seed)
    dv, dt = domain_mesh(domain)
    p = random_points_in_mesh(dv, dt, n_points, rng)
    _, d1, d2 = nearest_sites(p, sites, metrics)
    return float(np.mean(d2 - d1 <= rtol * d2))


def may_tie_on_regions(sites, metrics, rtol=1e-9):
    """True if two sites could be tied on a full-dimensional region.

    Inside cone ``f`` of site ``i`` the distance is the affine function
    ``g_f . (p - c_i)`` with ``g_f = 1^T [a b c]^-1``. Two sites tie on an open
    set only where both are affine with the same function: ``g_f = g_g`` and
    ``g_f . (c_i - c_j) = 0``. This checks that sufficient condition for
    well-posedness exactly (conservatively: it does not ask whether the tie
    region is shadowed by a third site). Generic inputs never trigger it;
    shrunk hypothesis examples (unrotated metrics, aligned sites) do.
    """
    sites = np.asarray(sites, float)
    ms = metric_list(metrics, len(sites))
    grads, owner = [], []
    for i, (mv, mf) in enumerate(ms):
        inv = np.linalg.inv(np.transpose(mv[mf], (0, 2, 1)))
        grads.append(inv.sum(axis=1))
        owner.append(np.full(len(mf), i))
    G = np.vstack(grads)
    own = np.concatenate(owner)
    scale = np.linalg.norm(G, axis=1)
    # bucket gradients by rounded direction to avoid an all-pairs comparison
    key = np.round(G / (rtol ** 0.5 * scale.max()))
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    bounds = np.flatnonzero(np.diff(np.r_[-1, inverse[order], -2]))
    for s, e in zip(bounds[:-1], bounds[1:]):
        grp = order[s:e]
        if len(grp) < 2:
            continue
        for a in range(len(grp)):
            for b in range(a + 1, len(grp)):
                fa, fb = grp[a], grp[b]
                i, j = own[fa], own[fb]
                if i == j:
                    continue
                if np.linalg.norm(G[fa] - G[fb]) > rtol * scale[fa]:
                    continue
                dc = sites[i] - sites[j]
                if abs(G[fa] @ dc) <= rtol * scale[fa] * np.linalg.norm(dc):
                    return True
    return False


def clip_polygon(poly, signed):
    """Sutherland–Hodgman: the part of a polygon (a list of points) where ``signed(point) >= 0``, for a
    ``signed`` affine in the point (a half-plane or half-space)."""
    out = []
    for j in range(len(poly)):
        s, e = poly[j], poly[(j + 1) % len(poly)]
        ss, se = signed(s), signed(e)
        if ss >= 0:
            out.append(s)
        if ss * se < 0:
            out.append(s + ss / (ss - se) * (e - s))
    return out


# --------------------------------------------------------------------------
# Finite differences of rebuilt meshes
# --------------------------------------------------------------------------


def central_difference(f, z, h):
    """Central differences of ``f`` (scalar or array valued) over the entries of ``z``: ``(..., z.size)``."""
    z = np.asarray(z, dtype=np.float64)
    cols = []
    for i in range(z.size):
        zp, zm = z.copy().ravel(), z.copy().ravel()
        zp[i] += h
        zm[i] -= h
        cols.append((np.asarray(f(zp.reshape(z.shape))) - np.asarray(f(zm.reshape(z.shape)))) / (2 * h))
    return np.stack(cols, axis=-1)


def matched_central_difference(points_of, x0, v, eps, reference):
    """Central difference along ``v`` of the points ``points_of(x)`` rebuilds, each matched by position to
    its point of ``reference (m, 3)`` (a rebuilt mesh numbers its points its own way). The match must be
    one to one and within ``1e3 eps``."""
    moved = []
    for sign in (1, -1):
        points = points_of(x0 + sign * eps * v)
        assert len(points) == len(reference)
        dist, idx = cKDTree(points).query(reference)
        assert len(np.unique(idx)) == len(idx) and dist.max() < 1e3 * eps
        moved.append(points[idx])
    return (moved[0] - moved[1]) / (2 * eps)
