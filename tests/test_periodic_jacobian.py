"""Derivatives of the periodic shell: ``shell.jacobian()`` and ``shell.parameter_jacobian()`` against
central finite differences of rebuilt shells (the cell is built again from perturbed inputs, vertices
matched by position), with refinement and the default merging on."""

import naive
import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.geometry.metric_parameters import design_metrics
from starvoronoi.periodic import UnitCell

M = sv.Metric
SITES = np.array([[-0.21, 0.13, 0.31], [0.27, -0.18, -0.09]])
BASE = [M.icosahedron(), M.tetrahedron()]
EULER = np.array([[0.3, 0.2, 0.1], [0.5, -0.4, 1.1]])
OPTIONS = dict(exclude_self=True, target_edge_length=1.0 / 3)


def _shell(sites, metrics):
    return UnitCell(sites, metrics, 1.0).shell_mesh(**OPTIONS)


def _difference(build, x0, v, eps, reference):
    """Central difference of the rebuilt shells' vertices along ``v``, matched to ``reference``'s."""

    def vertices(x):
        shell = build(x)
        assert np.array_equal(np.sort(shell.vertex_kind), np.sort(reference.vertex_kind))
        return shell.vertices

    return naive.matched_central_difference(vertices, x0, v, eps, reference.vertices)


@pytest.fixture(scope="module")
def metrics():
    return design_metrics(BASE, EULER)


@pytest.fixture(scope="module")
def shell(metrics):
    return _shell(SITES, metrics)


def test_shapes_and_periodic_rows(shell, metrics):
    j = shell.jacobian()
    n_cols = 3 * len(SITES) + sum(3 * len(m.vertices) for m in metrics)
    assert j.shape == (3 * len(shell.vertices), n_cols)
    dense = j.toarray().reshape(len(shell.vertices), 3, -1)
    # images on + faces move with their free vertex
    assert np.array_equal(dense, dense[shell.periodic_source])
    # translating every site moves the Voronoi vertices inside the cell with them; points cut by a cell
    # plane stay in it
    inside = (shell.vertex_kind == 0) & np.all(np.abs(shell.vertices) < 0.5 - 1e-9, axis=1)
    on_plane = np.abs(np.abs(shell.vertices) - 0.5) < 1e-12
    for k in range(3):
        t = np.zeros(n_cols)
        t[k:3 * len(SITES):3] = 1.0
        moved = dense @ t
        assert np.allclose(moved[inside], np.eye(3)[k], atol=1e-9)
        assert np.allclose(moved[on_plane[:, k], k], 0.0, atol=1e-12)
    q = shell.quality()
    assert q["max_edge"] <= 1.0 / 3 + 1e-12
    assert np.sum(shell.vertex_kind == -1) >= 20  # refinement is on
    # default merging is on: means of merged points, points moved onto cell planes, a cap removed
    assert q["merged_vertices"] > 0 and q["snapped_to_plane"] > 0 and q["caps_removed"] > 0


def test_jacobian_matches_finite_differences(shell, metrics):
    n = len(SITES)
    x0 = np.concatenate([SITES.ravel()] + [m.vertices.ravel() for m in metrics])
    sizes = [m.vertices.size for m in metrics]

    def build(x):
        ms, off = [], 3 * n
        for m, k in zip(metrics, sizes):
            ms.append(M(x[off:off + k].reshape(-1, 3), m.faces))
            off += k
        return _shell(x[:3 * n].reshape(n, 3), ms)

    j = shell.jacobian()
    rng = np.random.default_rng(0)
    for v in (rng.normal(size=x0.size), np.eye(x0.size)[3 * n + 4]):
        v = v / np.linalg.norm(v)
        fd = _difference(build, x0, v, 1e-6, shell)
        analytic = (j @ v).reshape(-1, 3)
        assert np.abs(analytic).max() > 0.1
        assert np.abs(fd - analytic).max() < 1e-6 * max(1.0, np.abs(analytic).max())


def test_parameter_jacobian_matches_finite_differences(shell):
    n = len(SITES)
    radii = [m.radii for m in BASE]
    x0 = np.concatenate([SITES.ravel(), EULER.ravel()] + radii)

    def build(x):
        sites, euler = x[:3 * n].reshape(n, 3), x[3 * n:6 * n].reshape(n, 3)
        r, off = [], 6 * n
        for m in BASE:
            r.append(x[off:off + len(m.vertices)])
            off += len(m.vertices)
        return _shell(sites, design_metrics(BASE, euler, r))

    j = shell.parameter_jacobian(BASE, EULER)
    assert j.shape == (3 * len(shell.vertices), x0.size)
    v = np.random.default_rng(1).normal(size=x0.size)
    v /= np.linalg.norm(v)
    fd = _difference(build, x0, v, 1e-6, shell)
    assert np.abs(fd - (j @ v).reshape(-1, 3)).max() < 1e-6 * max(1.0, np.abs(fd).max())
    with pytest.raises(ValueError, match="not base.with_radii"):
        shell.parameter_jacobian(BASE, EULER + 0.1)
