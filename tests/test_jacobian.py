"""Exact vertex Jacobians (diagram/jacobian.py) against central finite differences.

Two oracles:
* the closed-form map: the unperturbed diagram's ``vertex_planes`` re-solved with perturbed inputs
  (``jacobian.solve_vertices``); its finite differences are exactly what the Jacobian differentiates;
* the real diagram: ``sv.voronoi`` on perturbed inputs, on generic cases, must contain those perturbed
  vertices (combinatorial stability), and its vertices' finite differences must match too.
"""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.diagram import jacobian as jm
from starvoronoi.diagram.planes import PLANE_BOUNDARY, PLANE_SEPARATOR
from starvoronoi.geometry.metric import euler_matrix
from starvoronoi.geometry.metric_parameters import design_metrics
from starvoronoi.geometry.shapes import l_shape_domain

H = 1e-6
TOL = 1e-6
UNIT_BOX = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


def random_sites(domain, n, rng, margin=0.06):
    lo, hi = domain.bounds
    out = []
    while len(out) < n:
        p = rng.uniform(lo, hi)[None]
        if domain.contains(p)[0] and domain.distance_to_boundary(p)[0] > margin:
            out.append(p[0])
    return np.array(out)


def _case(name):
    rng = np.random.default_rng(sum(map(ord, name)))
    shape, domain_name = name.split("/")
    base = getattr(sv.Metric, shape)()
    domain = sv.Box(*UNIT_BOX) if domain_name == "box" else l_shape_domain()
    n = {"tetrahedron": 10, "icosahedron": 12, "subdivided_octahedron": 8}[shape]
    sites = random_sites(domain, n, rng)
    euler = rng.uniform(0.0, 2.0 * np.pi, (n, 3))
    radii = [rng.uniform(0.6, 1.4, len(base.vertices)) for _ in range(n)]
    metrics = design_metrics(base, euler, radii)
    return sv.voronoi(sites, metrics, domain), base, euler, radii


CASE_NAMES = ["icosahedron/box", "tetrahedron/box", "subdivided_octahedron/box", "icosahedron/lshape"]
_CACHE = {}


def case(name):
    if name not in _CACHE:
        _CACHE[name] = _case(name)
    return _CACHE[name]


def relative_error(approx, exact):
    """Largest entry error relative to the largest entry, of each row block (vertex); the worst vertex."""
    approx = approx.reshape(len(approx) // 3, -1)
    exact = exact.reshape(len(exact) // 3, -1)
    scale = np.abs(exact).max(axis=1)
    return float((np.abs(approx - exact).max(axis=1) / np.maximum(scale, 1e-300)).max())


def global_relative_error(approx, exact):
    """Largest entry error relative to the largest entry of all. Used against the real diagram, whose
    vertices carry the construction's own rounding (~1e-12 here, so ~1e-6 of a small derivative at h=1e-6)."""
    return float(np.abs(approx - exact).max() / np.abs(exact).max())


def fd_columns(fn, points, h=H):
    """Central finite differences of ``fn(points) -> (nv, 3)`` w.r.t. every coordinate of ``points``."""
    flat = points.ravel()
    cols = []
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = h
        cols.append(((fn((flat + e).reshape(points.shape)) - fn((flat - e).reshape(points.shape))) / (2 * h))
                    .ravel())
    return np.array(cols).T


@pytest.fixture(scope="module", params=CASE_NAMES)
def fd_case(request):
    """A case, its Jacobian w.r.t. every input point, and the finite differences of the closed-form map."""
    d, base, euler, radii = case(request.param)
    inputs = jm.vertex_plane_inputs(d)
    points = jm.diagram_inputs(d)
    dense = np.hstack([d.jacobian().toarray(), d.domain_jacobian().toarray()])
    fd = fd_columns(lambda p: jm.solve_vertices(inputs, p), points)
    return request.param, d, dense, fd


# --------------------------------------------------------------------------- per plane kind


def _check_kind(plane_fn, gradient_fn, args, x):
    """The gradient of ``phi = n . x + b`` w.r.t. each argument point, by central differences."""
    grad = gradient_fn(*args, x)
    flat = [np.array(a, dtype=float) for a in args]
    # expand argument points into slots (a corners argument (m, 3, 3) holds three points)
    slots = []
    for q, a in enumerate(flat):
        if a.ndim == 2:
            slots.append((q, None))
        else:
            slots.extend((q, r) for r in range(3))
    assert grad.shape[1] == len(slots)
    for slot, (q, r) in enumerate(slots):
        for c in range(3):
            plus = [a.copy() for a in flat]
            minus = [a.copy() for a in flat]
            if r is None:
                plus[q][:, c] += H
                minus[q][:, c] -= H
            else:
                plus[q][:, r, c] += H
                minus[q][:, r, c] -= H
            n_p, b_p = plane_fn(*plus)
            n_m, b_m = plane_fn(*minus)
            fd = ((n_p * x).sum(1) + b_p - (n_m * x).sum(1) - b_m) / (2 * H)
            assert np.abs(fd - grad[:, slot, c]).max() <= TOL * np.abs(grad).max(), (slot, c)


def test_boundary_plane_gradient(rng):
    p = rng.standard_normal((3, 20, 3))
    _check_kind(jm.boundary_plane, jm.boundary_gradient, list(p), rng.standard_normal((20, 3)))


def test_separator_plane_gradient(rng):
    p = rng.standard_normal((3, 20, 3))
    _check_kind(jm.separator_plane, jm.separator_gradient, list(p), rng.standard_normal((20, 3)))


def test_bisector_plane_gradient(rng):
    ci, cj = rng.standard_normal((2, 20, 3))
    # well-conditioned cones: perturbed orthonormal-ish frames
    corners_a = np.eye(3) + 0.3 * rng.standard_normal((20, 3, 3))
    corners_b = np.eye(3) + 0.3 * rng.standard_normal((20, 3, 3))
    _check_kind(jm.bisector_plane, jm.bisector_gradient, [ci, corners_a, cj, corners_b],
                rng.standard_normal((20, 3)))


# --------------------------------------------------------------------------- layout and planes


@pytest.mark.parametrize("name", CASE_NAMES)
def test_layout_matches_api(name):
    d, _, _, _ = case(name)
    n, nv = len(d.sites), len(d.vertices)
    sum_v = sum(len(m.vertices) for m in d.metrics)
    assert d.jacobian().shape == (3 * nv, 3 * n + 3 * sum_v)
    assert d.domain_jacobian().shape == (3 * nv, 3 * len(d.domain.vertices))
    assert d.parameter_jacobian(*case(name)[1:]).shape == (3 * nv, 6 * n + sum_v)


@pytest.mark.parametrize("name", CASE_NAMES)
def test_planes_are_the_constructions_planes(name):
    # the Jacobian's planes (other scales, boundary planes from one triangle) are the diagram's planes,
    # except separators that hold the vertex only by a metric symmetry, which are swapped for genuine ones
    d, _, _, _ = case(name)
    inputs = jm.vertex_plane_inputs(d)
    points = jm.diagram_inputs(d)
    normal, offset = jm.plane_coefficients(inputs, points)
    ref_n, ref_b = d.planes.coefficients(d.vertex_planes.ravel())
    mine = np.column_stack([normal.reshape(-1, 3), offset.ravel()])
    mine /= np.linalg.norm(mine[:, :3], axis=1, keepdims=True)
    ref = np.column_stack([ref_n, ref_b]) / np.linalg.norm(ref_n, axis=1, keepdims=True)
    sign = np.sign((mine * ref).sum(1))[:, None]
    same = np.abs(mine * sign - ref).max(axis=1) < 1e-12
    kind = inputs.kind.ravel()
    assert np.all(same[kind != PLANE_SEPARATOR])
    # every separator used is genuine: the vertex lies in the wedge of its metric edge
    idx = inputs.points.reshape(-1, jm.MAX_POINTS)[kind == PLANE_SEPARATOR]
    w = np.repeat(d.vertices, 3, axis=0)[kind == PLANE_SEPARATOR] - points[idx[:, 0]]
    ab = np.stack([points[idx[:, 1]], points[idx[:, 2]]], axis=2)
    sol = np.linalg.solve(np.einsum("mki,mkj->mij", ab, ab), np.einsum("mki,mk->mi", ab, w)[..., None])[..., 0]
    assert sol.min() > -1e-9
    assert np.abs(np.einsum("mij,mj->mi", ab, sol) - w).max() < 1e-11
    assert np.abs(jm.solve_vertices(inputs, points) - d.vertices).max() < 1e-11


# --------------------------------------------------------------------------- against finite differences


@pytest.mark.parametrize("code", range(len(sv.VERTEX_TYPES)), ids=list(sv.VERTEX_TYPES))
def test_each_vertex_type_matches_finite_differences(fd_case, code):
    name, d, dense, fd = fd_case
    mine = np.flatnonzero(d.vertex_types == code)
    if len(mine) == 0:
        pytest.skip(f"no {sv.VERTEX_TYPES[code]} vertex in {name}")
    rows = (3 * mine[:, None] + np.arange(3)).ravel()
    assert relative_error(dense[rows], fd[rows]) < TOL


def test_every_vertex_type_is_covered():
    present = set()
    for name in CASE_NAMES:
        present |= set(case(name)[0].vertex_types.tolist())
    assert present >= set(range(len(sv.VERTEX_TYPES)))


def test_all_vertices_match_finite_differences(fd_case):
    _, d, dense, fd = fd_case
    assert relative_error(dense, fd) < TOL
    # the boundary-free types do not depend on the domain
    interior = np.isin(d.vertex_types, [sv.VERTEX_TYPES.index(t) for t in ("2M1V", "MM1V", "1M2V", "3V")])
    rows = (3 * np.flatnonzero(interior)[:, None] + np.arange(3)).ravel()
    assert np.all(d.domain_jacobian().toarray()[rows] == 0.0)


@pytest.mark.parametrize("name", CASE_NAMES)
def test_rigid_translation_and_scaling(name):
    # moving every input point (sites, domain) by t moves every vertex by t; scaling all positions and
    # metric vertices about the origin by s scales every vertex: J [inputs] = vertices (homogeneity)
    d, _, _, _ = case(name)
    full = np.hstack([d.jacobian().toarray(), d.domain_jacobian().toarray()])
    n, sum_v = len(d.sites), sum(len(m.vertices) for m in d.metrics)
    t = np.array([0.3, -0.2, 0.7])
    shift = np.vstack([np.tile(t, (n, 1)), np.zeros((sum_v, 3)), np.tile(t, (len(d.domain.vertices), 1))])
    assert np.abs(full @ shift.ravel() - np.tile(t, len(d.vertices))).max() < 1e-9
    assert np.abs(full @ jm.diagram_inputs(d).ravel() - d.vertices.ravel()).max() < 1e-9


# --------------------------------------------------------------------------- the real diagram


def _matched(d_perturbed, expected, tol=1e-9):
    """Vertices of the perturbed diagram at the expected positions (each must exist)."""
    dist, idx = cKDTree(d_perturbed.vertices).query(expected)
    assert dist.max() < tol, f"{(dist >= tol).sum()} perturbed vertices missing (max distance {dist.max():.2e})"
    return d_perturbed.vertices[idx]


@pytest.mark.parametrize("name", ["icosahedron/box", "icosahedron/lshape"])
def test_real_diagram_sites_and_metric_vertices(name):
    d, _, _, _ = case(name)
    rng = np.random.default_rng(7)
    inputs = jm.vertex_plane_inputs(d)
    ds = rng.standard_normal(d.sites.shape)
    dm = [rng.standard_normal(m.vertices.shape) for m in d.metrics]
    exact = d.jacobian() @ np.concatenate([ds.ravel()] + [v.ravel() for v in dm])
    real = []
    for sign in (1, -1):
        sites = d.sites + sign * H * ds
        metric_vertices = [m.vertices + sign * H * v for m, v in zip(d.metrics, dm)]
        metrics = [sv.Metric(v, m.faces) for v, m in zip(metric_vertices, d.metrics)]
        perturbed = sv.voronoi(sites, metrics, d.domain)
        assert len(perturbed.vertices) == len(d.vertices)  # combinatorially stable
        expected = jm.solve_vertices(inputs, jm.stack_inputs(sites, metric_vertices, d.domain.vertices))
        real.append(_matched(perturbed, expected))
    assert global_relative_error((real[0] - real[1]).ravel() / (2 * H), exact) < TOL


# the perturbed L-shape's faces are a step H away from coplanar, kept so (coplanar_tolerance=0: the Jacobian
# is that of the exact construction): a near-degenerate domain, whose diagram may come out with open cells
# (reported, see diagram.defects); only the matched vertices are compared
@pytest.mark.filterwarnings("ignore::starvoronoi.diagram.defects.DiagramDefectWarning")
def test_domain_jacobian_real_diagram_lshape():
    # moving the L-shape's vertices breaks its coplanar triangles apart: each vertex follows the plane of
    # the triangle it lies in, which is the plane the domain Jacobian differentiates
    d, _, _, _ = case("icosahedron/lshape")
    rng = np.random.default_rng(8)
    inputs = jm.vertex_plane_inputs(d)
    dv = rng.standard_normal(d.domain.vertices.shape)
    exact = d.domain_jacobian() @ dv.ravel()
    real = []
    for sign in (1, -1):
        vertices = d.domain.vertices + sign * H * dv
        perturbed = sv.voronoi(d.sites, d.metrics, sv.Domain(vertices, d.domain.faces, coplanar_tolerance=0))
        expected = jm.solve_vertices(inputs, jm.stack_inputs(d.sites, [m.vertices for m in d.metrics], vertices))
        real.append(_matched(perturbed, expected))
    assert global_relative_error((real[0] - real[1]).ravel() / (2 * H), exact) < TOL


# --------------------------------------------------------------------------- design parameters


def _parameter_map(d, base, n):
    """``(sites, euler, radii) -> vertices`` through the closed-form planes, as one flat vector map."""
    inputs = jm.vertex_plane_inputs(d)
    counts = [len(b.vertices) for b in ([base] * n if isinstance(base, sv.Metric) else base)]
    split = np.cumsum(counts)[:-1]

    def unpack(u):
        sites = u[:3 * n].reshape(n, 3)
        euler = u[3 * n:6 * n].reshape(n, 3)
        radii = np.split(u[6 * n:], split)
        return sites, euler, radii

    bases = [base] * n if isinstance(base, sv.Metric) else list(base)

    def vertices(u):
        # Metric.with_radii then Metric.rotated, without building Metric objects (checked against them below)
        sites, euler, radii = unpack(u)
        metric_vertices = [(b.directions * r[:, None]) @ euler_matrix(e).T for b, e, r in zip(bases, euler, radii)]
        return jm.solve_vertices(inputs, jm.stack_inputs(sites, metric_vertices, d.domain.vertices))

    return vertices, unpack


@pytest.mark.parametrize("name", CASE_NAMES)
def test_parameter_jacobian_matches_finite_differences(name):
    d, base, euler, radii = case(name)
    n = len(d.sites)
    vertices, _ = _parameter_map(d, base, n)
    u = np.concatenate([d.sites.ravel(), euler.ravel()] + list(radii))
    assert np.abs(vertices(u) - d.vertices).max() < 1e-11  # the map is the diagram's, at u
    dense = d.parameter_jacobian(base, euler, radii).toarray()
    fd = fd_columns(lambda v: vertices(v), u)
    assert relative_error(dense, fd) < TOL


@pytest.mark.parametrize("name", CASE_NAMES)
def test_parameter_jacobian_real_diagram(name):
    # rotations and radii keep a metric's symmetries (coplanar rays), so every metric is checked here
    d, base, euler, radii = case(name)
    n = len(d.sites)
    rng = np.random.default_rng(9)
    vertices, unpack = _parameter_map(d, base, n)
    u = np.concatenate([d.sites.ravel(), euler.ravel()] + list(radii))
    du = rng.standard_normal(u.shape)
    exact = d.parameter_jacobian(base, euler, radii) @ du
    real = []
    for sign in (1, -1):
        sites, e, r = unpack(u + sign * H * du)
        perturbed = sv.voronoi(sites, design_metrics(base, e, r), d.domain)
        assert len(perturbed.vertices) == len(d.vertices)
        real.append(_matched(perturbed, vertices(u + sign * H * du)))
    assert global_relative_error((real[0] - real[1]).ravel() / (2 * H), exact) < TOL


def test_radii_and_rotation_commute():
    rng = np.random.default_rng(3)
    base = sv.Metric.icosahedron()
    e, r = rng.uniform(0, 6, 3), rng.uniform(0.5, 1.5, 12)
    a = base.with_radii(r).rotated(e).vertices
    b = base.rotated(e).with_radii(r).vertices
    assert np.abs(a - b).max() < 1e-14


def test_parameter_jacobian_rejects_other_metrics():
    d, base, euler, radii = case("tetrahedron/box")
    with pytest.raises(ValueError, match="metric of site 0"):
        d.parameter_jacobian(base, euler + 0.1, radii)


# --------------------------------------------------------------------------- degenerate vertices


def test_degenerate_lattice_translation():
    # a BCC lattice with octahedra: many vertices have more than three planes. Translating every site (a
    # direction in which the combinatorics of the interior stay the same) moves every interior vertex
    # rigidly, whichever triple defines it
    g = (np.arange(3) + 0.5) / 3
    sc = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    body = sc[np.all(sc < 0.8, axis=1)] + 1 / 6
    sites = np.vstack([sc, body])
    d = sv.voronoi(sites, sv.Metric.octahedron(), sv.Box(*UNIT_BOX))
    j = d.jacobian()
    t = np.array([0.2, -0.5, 0.4])
    moved = (j[:, :3 * len(sites)] @ np.tile(t, len(sites))).reshape(-1, 3)
    interior = d.planes.ids.kind(d.vertex_planes).min(axis=1) > 0
    assert interior.sum() > 0 and np.all(np.isfinite(moved))
    assert np.abs(moved[interior] - t).max() < 1e-9


def test_symmetric_separator_is_swapped_for_a_genuine_one():
    # icosahedron great circles: a separator of a non-adjacent edge can contain a metric vertex's ray. Put
    # such a plane into the triple of 2M1V vertices: the derivative must not change (the repair applies)
    d, _, _, _ = case("icosahedron/box")
    ids, cones = d.planes.ids, d.planes.cones
    vertex_planes = d.vertex_planes.copy()
    changed = []
    for v in np.flatnonzero(d.vertex_types == sv.VERTEX_TYPES.index("2M1V")):
        kind = ids.kind(vertex_planes[v])
        slots = np.flatnonzero(kind == PLANE_SEPARATOR)
        if len(slots) != 2:
            continue
        sep = ids.separator(vertex_planes[v, slots])
        shared = set(cones.sep_edge[sep[0]]) & set(cones.sep_edge[sep[1]])
        if cones.sep_site[sep[0]] != cones.sep_site[sep[1]] or len(shared) != 1:
            continue
        ray = shared.pop()
        others = np.flatnonzero(cones.sep_site == cones.sep_site[sep[0]])
        n, b = d.planes.coefficients(others + ids.n_boundary)
        on = (np.abs(n @ d.vertices[v] + b) < 1e-12) & ~np.any(cones.sep_edge[others] == ray, axis=1)
        if on.any():
            vertex_planes[v, slots[0]] = others[on][0] + ids.n_boundary
            changed.append(v)
    assert len(changed) >= 5
    symmetric = dataclasses.replace(d, vertex_planes=vertex_planes)
    rows = (3 * np.array(changed)[:, None] + np.arange(3)).ravel()
    expected = d.jacobian()[rows].toarray()
    assert np.abs(symmetric.jacobian()[rows].toarray() - expected).max() < 1e-9 * np.abs(expected).max()


@pytest.mark.parametrize("name", ["icosahedron/box", "icosahedron/lshape"])
def test_boundary_planes_use_the_triangle_holding_the_vertex(name):
    d, _, _, _ = case(name)
    inputs = jm.vertex_plane_inputs(d)
    points = jm.diagram_inputs(d)
    kind = inputs.kind.ravel()
    idx = inputs.points.reshape(-1, jm.MAX_POINTS)[kind == PLANE_BOUNDARY]
    x = np.repeat(d.vertices, 3, axis=0)[kind == PLANE_BOUNDARY]
    p0, e1, e2 = points[idx[:, 0]], points[idx[:, 1]] - points[idx[:, 0]], points[idx[:, 2]] - points[idx[:, 0]]
    g12 = (e1 * e2).sum(1)
    gram = np.stack([np.stack([(e1 * e1).sum(1), g12], 1), np.stack([g12, (e2 * e2).sum(1)], 1)], 1)
    lam = np.linalg.solve(gram, np.stack([((x - p0) * e1).sum(1), ((x - p0) * e2).sum(1)], 1)[..., None])[..., 0]
    assert np.minimum(lam.min(axis=1), 1 - lam.sum(axis=1)).min() > -1e-9


def test_closed_form_map_is_well_conditioned_at_millimetre_scale():
    # boundary planes from triangle corners scale as length^2 and bisectors as 1/length: at a domain of
    # 1 mm the unscaled plane rows made solve_vertices (the finite-difference oracle) lose 1e-5 of a
    # derivative w.r.t. the metric vertices to rounding; unit rows keep it near 1e-10
    domain = l_shape_domain(1e-3)
    sites = np.array([[2.1e-4, 3.3e-4, 4.4e-4], [7.2e-4, 1.9e-4, 6.1e-4]])
    rng = np.random.default_rng(1)
    metrics = [sv.Metric.octahedron().with_radii(rng.uniform(0.4, 1.6, 6)) for _ in sites]
    d = sv.voronoi(sites, metrics, domain)
    inputs = jm.vertex_plane_inputs(d)
    points = jm.diagram_inputs(d)
    n, n_free = len(sites), len(sites) + sum(len(m.vertices) for m in metrics)
    direction = np.zeros_like(points)
    direction[n:n_free] = rng.standard_normal((n_free - n, 3))
    fd = (jm.solve_vertices(inputs, points + H * direction)
          - jm.solve_vertices(inputs, points - H * direction)) / (2 * H)
    exact = d.jacobian() @ direction[:n_free].ravel()
    assert global_relative_error(fd.ravel(), exact) < TOL
