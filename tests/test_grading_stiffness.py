"""Pointwise homogenized stiffness: physics checks, lattice-frame rotation, the cache, the plot."""

import json

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading
from starvoronoi.geometry.metric import euler_matrix
from starvoronoi.grading import stiffness as stiffness_module

COARSE = {"lattice": "bcc", "refinement": None}


@pytest.fixture(scope="module")
def perturbed():
    m = sv.Metric.icosahedron()
    return m.with_radii(m.radii * np.random.default_rng(2).uniform(0.4, 1.6, 12))


def test_small_strain_energy_matches_the_tensor_modulus(perturbed):
    """U(d, eps) = V E(d) eps^2 / 2 + O(eps^3): the stretch test and the tensor agree (math.md §6)."""
    strain = 1e-4
    result = grading.cell_stiffness(perturbed, grading.StiffnessSettings(strain=strain, **COARSE))
    assert result.converged and result.message == "" and result.n_triangles > 0
    linear = 0.5 * 0.01**3 * result.youngs_modulus * strain**2
    assert abs(result.energy / linear - 1.0) < 10 * strain


def test_a_rotated_lattice_sees_the_same_material_in_its_own_frame(perturbed):
    """Metric R M, lattice axes R, direction R d: exactly the material of M, lattice I, direction d."""
    rotation = euler_matrix([0.3, 0.5, -0.2])
    d = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    plain = grading.cell_stiffness(perturbed, grading.StiffnessSettings(direction=tuple(d), **COARSE))
    turned_metric = sv.Metric(perturbed.vertices @ rotation.T, perturbed.faces)
    turned = grading.cell_stiffness(turned_metric, grading.StiffnessSettings(
        direction=tuple(rotation @ d), rotation=tuple(rotation.ravel()), **COARSE))
    assert turned.energy == pytest.approx(plain.energy, rel=1e-9)
    assert turned.youngs_modulus == pytest.approx(plain.youngs_modulus, rel=1e-9)
    assert turned.n_triangles == plain.n_triangles


def counting(monkeypatch):
    """Replace cell_stiffness by a cheap fake that records the metrics it is asked for."""
    calls = []

    def fake(metric, settings):
        calls.append(metric)
        return grading.CellStiffness(float(metric.radii.sum()), 1.0, True, 1, 0.0)

    monkeypatch.setattr(stiffness_module, "cell_stiffness", fake)
    return calls


def test_identical_metrics_are_computed_once(monkeypatch, perturbed):
    calls = counting(monkeypatch)
    settings = grading.StiffnessSettings(**COARSE)
    twin = sv.Metric(perturbed.vertices.copy(), perturbed.faces.copy())  # equal arrays, another object
    regular = sv.Metric.icosahedron()
    results = grading.pointwise_stiffness([regular, perturbed, twin, regular, perturbed], settings)
    assert len(calls) == 2
    assert results[1] is results[2] is results[4] and results[0] is results[3]
    assert results[1].energy == pytest.approx(perturbed.radii.sum())
    # Other settings are another key.
    grading.pointwise_stiffness([regular], grading.StiffnessSettings(strain=0.02, **COARSE))
    assert len(calls) == 3


def test_the_cache_file_resumes_without_recomputing(monkeypatch, tmp_path, perturbed):
    calls = counting(monkeypatch)
    settings = grading.StiffnessSettings(**COARSE)
    path = tmp_path / "cache.json"
    first = grading.StiffnessCache(path)
    first.get(perturbed, settings)
    assert len(calls) == 1 and json.loads(path.read_text())
    resumed = grading.StiffnessCache(path)
    assert (perturbed, settings) in resumed and len(resumed) == 1
    assert resumed.get(perturbed, settings).energy == pytest.approx(perturbed.radii.sum())
    assert len(calls) == 1
    path.write_text("{not json")
    with pytest.raises(ValueError, match="corrupt"):
        grading.StiffnessCache(path)


def test_a_failing_cell_is_recorded_not_raised():
    """An SC cell with self-exclusion has no face left: NaNs and the reason, once."""
    cache = grading.StiffnessCache()
    result = cache.get(sv.Metric.octahedron(), grading.StiffnessSettings(lattice="sc", refinement=None))
    assert np.isnan(result.energy) and np.isnan(result.youngs_modulus) and not result.converged
    assert "exclude_self" in result.message
    assert len(cache) == 1


def test_plot_is_written_with_nans_and_ranges(tmp_path):
    x = np.linspace(-6, 6, 25)
    energy = 1e-3 * (1 + 0.1 * np.sin(x))
    energy[3] = np.nan
    path = tmp_path / "plot.png"
    grading.plot_stiffness(x, energy, 1e7 * energy, path, ranges=[[-np.inf, -4], [-0.5, 0.5], [4, np.inf]])
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"lattice": "hcp"}, "lattice must be one of"),
        ({"cell_size": 0}, "cell_size must be a positive"),
        ({"strain": -0.01}, "strain must be a positive"),
        ({"direction": (0, 0, 0)}, "direction must be a non-zero"),
        ({"rotation": tuple(np.ones(9))}, "orthonormal"),
        ({"refinement": 2.0}, "refinement must be in"),
        ({"material": "steel"}, "material must be a Material"),
        ({"exclude_self": 1}, "exclude_self must be"),
    ],
)
def test_bad_settings_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        grading.StiffnessSettings(**kwargs)
