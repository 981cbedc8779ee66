"""``sv.voronoi`` on plain random input at growing sizes: no defect (issue 26).

Inputs as ``benchmarks/voronoi.py`` builds them: uniform random sites in the unit box, each with a randomly
rotated icosahedron drawn from a pool of 256 metrics.
"""

import os
import sys
import warnings

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.diagram.defects import DiagramDefectWarning, surface_defects

sys.path.insert(0, os.path.dirname(__file__))
import naive  # noqa: E402


def random_case(n, seed, pool=256):
    rng = np.random.default_rng(seed)
    sites = rng.random((n, 3))
    ico = sv.Metric.icosahedron()
    distinct = [ico.rotated(rng.uniform(0.0, 2.0 * np.pi, 3)) for _ in range(min(n, pool))]
    metrics = [distinct[j] for j in rng.integers(0, len(distinct), n)]
    return sites, metrics, sv.Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])


def cell_volumes(d, n):
    """Every cell's volume from its closed surface (divergence theorem), all cells at once."""
    v = np.asarray(d.vertices)

    def tet_volumes(t):
        return np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])) / 6.0

    vol = np.zeros(n)
    it = tet_volumes(d.interfaces)
    np.add.at(vol, d.interface_sites[:, 0], it)
    np.add.at(vol, d.interface_sites[:, 1], -it)
    np.add.at(vol, d.boundary_sites, tet_volumes(d.boundary))
    return vol


def test_random_sites_sharing_a_pool_of_metrics_pass_every_oracle():
    # the input at a size the oracles can afford: 300 sites, 256 metrics, so that some sites share
    # a metric (exactly parallel cone functions between neighbours, ties broken by index)
    sites, metrics, box = random_case(300, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DiagramDefectWarning)
        d = sv.voronoi(sites, metrics, box)
    naive.check_diagram(d, sites, metrics, box, max_sample_points=5000, n_winding_points=200)


@pytest.mark.slow
@pytest.mark.parametrize("n", [2000, 8000, 16000])
def test_random_sites_give_no_defect(n):
    sites, metrics, box = random_case(n, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DiagramDefectWarning)
        d = sv.voronoi(sites, metrics, box)
    assert surface_defects(d.vertices, d.interfaces, d.interface_sites, d.boundary, d.boundary_sites) == []
    vol = cell_volumes(d, n)
    assert vol.min() > 0.0
    assert abs(vol.sum() - 1.0) < 1e-9
