"""The strut network of a unit cell (``cell.strut_network``): every strut is a Voronoi edge (at least
three site copies are nearest at its midpoint, an oracle independent of the construction), exclusion
keeps exactly the struts between different sites, tiling and periodic twins are consistent, and the
Jacobians match central finite differences of rebuilt networks."""

import naive
import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.geometry.metric_parameters import design_metrics
from starvoronoi.periodic import UnitCell
from starvoronoi.periodic.struts import lattice_ranks

M = sv.Metric
SITES = np.array([[-0.21, 0.13, 0.31], [0.27, -0.18, -0.09]])
BASE = [M.icosahedron(), M.tetrahedron()]
EULER = np.array([[0.3, 0.2, 0.1], [0.5, -0.4, 1.1]])


def _nearest_copies(cell, points, rel=1e-7):
    """For each point: the base sites of the copies at the smallest metric distance (within ``rel``)."""
    a = cell.size
    wrapped = np.mod(points + 0.5 * a, a) - 0.5 * a
    sites, metrics = cell.copy_sites()
    dist = np.array([m.distance(wrapped - s) for s, m in zip(sites, metrics)])  # (copies, points)
    nearest = dist <= dist.min(axis=0) * (1 + rel) + 1e-12
    _, base = cell.copies
    return [base[np.flatnonzero(nearest[:, p])] for p in range(len(points))]


def _midpoints(net):
    return 0.5 * (net.nodes[net.edges[:, 0]] + net.nodes[net.edges[:, 1]])


@pytest.fixture(scope="module")
def cell():
    return UnitCell(SITES, design_metrics(BASE, EULER), 1.0)


def test_simple_cubic_is_three_struts_of_one_cell_length():
    net = UnitCell.sc(M.octahedron(), 2.0).strut_network(exclude_self=False)
    assert len(net.edges) == 3 and np.sum(net.periodic_source == np.arange(len(net.nodes))) == 1
    d = net.nodes[net.edges[:, 1]] - net.nodes[net.edges[:, 0]]
    assert np.allclose(np.abs(d).sum(axis=1), 2.0) and np.allclose(np.abs(d).max(axis=1), 2.0)
    assert sorted(np.argmax(np.abs(d), axis=1).tolist()) == [0, 1, 2]
    nodes, edges = net.tiled(2)
    assert len(edges) == 24 and len(nodes) == 20  # the lattice points of a 2-block that struts reach
    assert np.allclose(np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1), 2.0)
    assert net.relative_density(0.1) == pytest.approx(3 * np.pi * 0.01 * 2.0 / 8.0)
    with pytest.raises(ValueError, match="radius must be positive"):
        net.relative_density(-0.1)
    with pytest.raises(ValueError, match="exclude_self removes every strut"):
        UnitCell.sc(M.octahedron(), 2.0).strut_network()
    with pytest.raises(ValueError, match="exclude_self must be True or False"):
        UnitCell.sc(M.octahedron(), 2.0).strut_network(exclude_self="no")


@pytest.mark.parametrize("make, drops", [(lambda: UnitCell.bcc(M.icosahedron(), 1.0), False),
                                         (lambda: UnitCell.random(3, M.tetrahedron(), 1.0, seed=2), True)],
                         ids=["bcc icosahedra", "three sites, self-faces"])
def test_struts_are_voronoi_edges_and_exclusion_keeps_different_sites(make, drops):
    cell = make()
    full = cell.strut_network(exclude_self=False, merge_tolerance=0.0)
    kept = cell.strut_network(exclude_self=True, merge_tolerance=0.0)
    for net in (full, kept):
        assert np.allclose(net.nodes, net.nodes[net.periodic_source] + net.size * net.periodic_shift, atol=1e-14)
        assert np.all(net.lengths > 0)
        # at least three cells meet at every strut's midpoint, and at every node
        for bases in _nearest_copies(cell, _midpoints(net)) + _nearest_copies(cell, net.nodes):
            assert len(bases) >= 3
    # exclusion keeps a strut iff two different sites meet at it
    distinct = np.array([len(set(b.tolist())) >= 2 for b in _nearest_copies(cell, _midpoints(full))])
    assert (distinct.sum() < len(full.edges)) == drops
    key = lambda net: np.round(np.mod(_midpoints(net) + 0.5, 1.0), 9)  # noqa: E731
    found = cKDTree(key(full)).query(key(kept))[0]
    assert found.max() < 1e-8 and len(kept.edges) == int(distinct.sum())


def test_struts_cover_the_cubic_lattice_cells():
    # BCC octahedra: the truncated-octahedron topology, 6 nodes and 12 struts per site, all four-valent
    net = UnitCell.bcc(M.octahedron(), 1.0).strut_network()
    assert len(net.edges) == 24 and np.all(net.degrees == 4) and len(net.degrees) == 12
    assert np.allclose(net.lengths, net.lengths[0])
    # every Voronoi edge of a random cell is found: the struts' total length equals the length of the
    # shell's edges where three cells meet, computed here from the triple points of the exact shell
    cell = UnitCell.random(4, M.icosahedron(), 1.0, seed=3)
    net = cell.strut_network(exclude_self=False, merge_tolerance=0.0)
    shell = cell.shell_mesh(exclude_self=False, merge_tolerance=0.0)
    t = shell.vertices[shell.triangles]
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    mids = edges.mean(axis=1)
    triple = np.array([len(b) >= 3 for b in _nearest_copies(cell, mids)])
    lengths = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)
    # interior edges appear in several triangles: count each geometric edge once
    _, first = np.unique(np.round(np.mod(mids + 0.5, 1.0), 9), axis=0, return_index=True)
    once = np.zeros(len(mids), dtype=bool)
    once[first] = True
    assert np.isclose(net.total_length, lengths[triple & once].sum(), rtol=1e-9)


def test_tiling_repeats_the_cell(cell):
    net = cell.strut_network(exclude_self=False)
    nodes, edges = net.tiled(2)
    assert len(edges) == 8 * len(net.edges)
    assert len(np.unique(np.round(nodes, 12), axis=0)) == len(nodes)
    base_lengths = np.sort(np.tile(net.lengths, 8))
    assert np.allclose(np.sort(np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)), base_lengths)


def _node_difference(build, x0, v, eps, reference):
    """Central difference of rebuilt networks' nodes along ``v``, matched to ``reference``'s by position."""

    def nodes(x):
        net = build(x)
        assert len(net.edges) == len(reference.edges)
        return net.nodes

    return naive.matched_central_difference(nodes, x0, v, eps, reference.nodes)


def test_jacobians_match_finite_differences(cell):
    n = len(SITES)
    # with exclusion this cell is an island (the wall between the sites closes around one): not a frame
    with pytest.raises(ValueError, match="no piece of the strut network spans the tiling"):
        cell.strut_network()
    net = cell.strut_network(exclude_self=False)
    metrics = cell.metrics
    x0 = np.concatenate([SITES.ravel()] + [m.vertices.ravel() for m in metrics])
    sizes = [m.vertices.size for m in metrics]

    def build(x):
        ms, off = [], 3 * n
        for m, k in zip(metrics, sizes):
            ms.append(M(x[off:off + k].reshape(-1, 3), m.faces))
            off += k
        return UnitCell(x[:3 * n].reshape(n, 3), ms, 1.0).strut_network(exclude_self=False)

    j = net.jacobian()
    assert j.shape == (3 * len(net.nodes), x0.size)
    v = np.random.default_rng(0).normal(size=x0.size)
    v /= np.linalg.norm(v)
    fd = _node_difference(build, x0, v, 1e-6, net)
    analytic = (j @ v).reshape(-1, 3)
    assert np.abs(analytic).max() > 0.1
    assert np.abs(fd - analytic).max() < 1e-6 * np.abs(analytic).max()

    radii = [m.radii for m in BASE]
    p0 = np.concatenate([SITES.ravel(), EULER.ravel()] + radii)

    def build_design(x):
        r, off = [], 6 * n
        for m in BASE:
            r.append(x[off:off + len(m.vertices)])
            off += len(m.vertices)
        return UnitCell(x[:3 * n].reshape(n, 3), design_metrics(BASE, x[3 * n:6 * n].reshape(n, 3), r),
                        1.0).strut_network(exclude_self=False)

    jp = net.parameter_jacobian(BASE, EULER)
    v = np.random.default_rng(1).normal(size=p0.size)
    v /= np.linalg.norm(v)
    fd = _node_difference(build_design, p0, v, 1e-6, net)
    assert np.abs(fd - (jp @ v).reshape(-1, 3)).max() < 1e-6 * np.abs(fd).max()
    with pytest.raises(ValueError, match="not base.with_radii"):
        net.parameter_jacobian(BASE, EULER + 0.1)


def test_pieces_that_do_not_span_are_dropped():
    # the paper's Table 2 start: rotated icosahedra make closed rings of struts (three cells around a hole
    # in a face), which carry no load; what is left spans the tiling and is no mechanism
    rng = np.random.default_rng(1)
    metrics = [M.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(3)]
    cell = UnitCell.random(3, metrics, size=1.0, seed=1)
    net = cell.strut_network(merge_tolerance=0.0)
    assert net.stats["pieces"] == 1 and net.stats["dropped_pieces"] == 3 and net.stats["dropped_struts"] == 17
    keys = np.column_stack([net.periodic_source[net.edges],
                            net.periodic_shift[net.edges[:, 1]] - net.periodic_shift[net.edges[:, 0]]])
    labels, ranks = lattice_ranks(int(net.periodic_source.max()) + 1, keys)
    assert np.array_equal(ranks, [3])
    C = sv.FrameHomogenization(net, sv.Material(), radius=2e-5).elasticity_tensor()
    assert np.linalg.eigvalsh(C).min() > 0
    ring = np.array([[0, 1, 0, 0, 0], [1, 2, 0, 0, 0], [0, 2, 0, 0, 0], [3, 3, 1, 0, 0]])
    assert np.array_equal(lattice_ranks(4, ring)[1], [0, 1])


def test_merges_that_add_wall_pieces_keep_their_site_copies():
    # the merge appends new triangle groups (two walls joined into one piece): the strut classification read
    # the clipped diagram's groups and failed with an IndexError on these cells (design runs died on them)
    rng = np.random.default_rng(1)
    metrics = [M.icosahedron().rotated(rng.uniform(0, 6, 3)) for _ in range(8)]
    cell = UnitCell(sv.periodic.random_sites(8, 1.0, seed=1), metrics, 1.0)
    merged = cell.strut_network()
    exact = cell.strut_network(merge_tolerance=0.0)
    assert merged.shell._group_copies.shape[0] > len(merged.shell._clipped.groups)  # the case in question
    assert np.allclose(merged.nodes, merged.nodes[merged.periodic_source] + merged.periodic_shift, atol=1e-14)
    for bases in _nearest_copies(cell, _midpoints(exact)):
        assert len(bases) >= 3
    # merging removes struts shorter than 0.01 a and moves nodes by as much: the length barely changes
    assert merged.total_length == pytest.approx(exact.total_length, rel=0.02)
