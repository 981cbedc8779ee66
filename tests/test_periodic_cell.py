"""Unit cells: lattice helpers, the exact gauge maximum over a box, and the sound choice of copies."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.periodic import UnitCell, bcc_sites, fcc_sites, random_sites, sc_sites
from starvoronoi.periodic.unit_cell import max_distance_over_boxes

M = sv.Metric


def _dented_icosahedron():
    ico = M.icosahedron()
    v = ico.vertices.copy()
    v[0] *= 0.45  # a non-convex, still star-shaped metric
    return M(v, ico.faces)


def test_lattice_sites():
    a = 0.02
    assert np.array_equal(sc_sites(a), [[-0.01, -0.01, -0.01]])
    assert np.array_equal(bcc_sites(a), [[-0.01] * 3, [0, 0, 0]])
    f = fcc_sites(a)
    assert f.shape == (4, 3) and np.all((f >= -a / 2) & (f < a / 2))
    # FCC: every site has 12 nearest neighbours at a / sqrt(2) in the periodic lattice
    shifts = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)])
    copies = (f[None] + a * shifts[:, None]).reshape(-1, 3)
    dist = np.linalg.norm(copies - f[0], axis=1)
    assert np.sum(np.abs(dist - a / np.sqrt(2)) < 1e-12) == 12
    r = random_sites(5, a, seed=3, min_separation=0.1)
    assert r.shape == (5, 3) and np.all((r >= -a / 2) & (r < a / 2))
    assert np.array_equal(r, random_sites(5, a, seed=3, min_separation=0.1))
    with pytest.raises(ValueError, match="could not place"):
        random_sites(4, a, seed=0, min_separation=0.7)
    # layouts no placement reaches are refused at once, not after a million throws
    with pytest.raises(ValueError, match=r"50 sites at least 0.5 \* size apart would fill 3.27 of the cell .* "
                                         r"more than any packing reaches \(0.74\)"):
        random_sites(50, a, seed=0, min_separation=0.5)
    with pytest.raises(ValueError, match=r"more than random placement reaches \(0.38\)"):
        random_sites(100_000, a, seed=0, min_separation=0.02)
    # two sites 0.8 apart fill 0.54: more than random sequential addition of many, and found
    assert np.linalg.norm(np.diff(random_sites(2, 1.0, seed=0, min_separation=0.8), axis=0)) >= 0.8
    for n in (0, -2, 1.5, "3", None):
        with pytest.raises(ValueError, match="n must be a positive integer"):
            random_sites(n, a, seed=0)
    with pytest.raises(ValueError, match="min_separation"):
        random_sites(3, a, seed=0, min_separation=-0.1)
    for bad in (0.0, -a, np.nan):
        for layout in (sc_sites, bcc_sites, fcc_sites):
            with pytest.raises(ValueError, match="size"):
                layout(bad)
        with pytest.raises(ValueError, match="size"):
            UnitCell.random(2, M.octahedron(), bad, seed=0)
    cell = UnitCell.fcc(M.octahedron(), a)
    assert len(cell.sites) == 4 and len(cell.metrics) == 4


@pytest.mark.parametrize("metric", [M.tetrahedron(), M.icosahedron(), _dented_icosahedron()],
                         ids=["tetrahedron", "icosahedron", "dented"])
def test_gauge_maximum_over_a_box_is_exact(metric):
    rng = np.random.default_rng(1)
    lo = rng.uniform(-1, 0.3, (6, 3))
    hi = lo + rng.uniform(0.1, 1.0, (6, 3))
    exact = max_distance_over_boxes(metric, lo, hi)
    for k in range(6):
        samples = rng.uniform(lo[k], hi[k], (20000, 3))
        sampled = metric.distance(samples).max()
        assert sampled <= exact[k] * (1 + 1e-12)
        assert sampled >= exact[k] * 0.97
    # attained at one of the candidate points: grid search on the box boundary cannot beat it
    g = np.linspace(0, 1, 41)
    faces = []
    for axis in range(3):
        for side in (0, 1):
            u, v = np.meshgrid(g, g)
            pts = np.empty((u.size, 3))
            others = [j for j in range(3) if j != axis]
            pts[:, axis] = (lo[0] if side == 0 else hi[0])[axis]
            pts[:, others[0]] = lo[0, others[0]] + u.ravel() * (hi[0] - lo[0])[others[0]]
            pts[:, others[1]] = lo[0, others[1]] + v.ravel() * (hi[0] - lo[0])[others[1]]
            faces.append(pts)
    assert metric.distance(np.vstack(faces)).max() <= exact[0] * (1 + 1e-12)


def test_copies_are_sound_and_ordered():
    cell = UnitCell.random(3, [M.tetrahedron(), M.icosahedron(), _dented_icosahedron()], 1.0, seed=4)
    shifts, base = cell.copies
    assert set(base.tolist()) == {0, 1, 2}
    keys = np.column_stack([shifts, base])
    assert np.array_equal(keys, keys[np.lexsort(keys.T[::-1])])  # lexicographic (shift, site)
    assert len(np.unique(keys, axis=0)) == len(keys)
    # the base copies are always there
    for i in range(3):
        assert np.any(np.all(shifts == 0, axis=1) & (base == i))
    # every point of the cell is owned by a selected copy: brute force over a 5x5x5 block
    rng = np.random.default_rng(2)
    p = rng.uniform(-0.5, 0.5, (3000, 3))
    block = np.array([[x, y, z] for x in range(-2, 3) for y in range(-2, 3) for z in range(-2, 3)])

    def nearest(shift_list, base_list):
        best = np.full(len(p), np.inf)
        for s, b in zip(shift_list, base_list):
            best = np.minimum(best, cell.metrics[b].distance(p - cell.sites[b] - s))
        return best

    everything = nearest(np.repeat(block, 3, axis=0), np.tile([0, 1, 2], len(block)))
    selected = nearest(shifts, base)
    assert np.allclose(selected, everything, rtol=0, atol=1e-12)


def test_cell_repr_and_diagram_cached():
    cell = UnitCell.bcc(M.octahedron(), 1.0)
    assert "2 sites" in repr(cell)
    assert cell.periodic_diagram is cell.periodic_diagram
    sites, metrics = cell.copy_sites()
    assert len(sites) == len(metrics) == len(cell.copies[0])
