"""Design with shell–strut hybrids (``cell.kind = "hybrid"``, ``HybridSettings``): total design gradients
(objective -> hybrid stretch results -> shell vertices -> Voronoi vertices -> u) and the density's against
finite differences of rebuilt designs, on both paths and for an objective on ``F``; a short run; bad configs."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import starvoronoi as sv
from starvoronoi.design import DesignProblem, DesignSpace, HybridSettings, initial_design
from starvoronoi.design.objectives import build_objective
from starvoronoi.mechanics import NewtonOptions

A = 0.01
STEP = 2.5e-7
"""As in test_design_struts: small enough that the near-degenerate vertices keep their combinatorics."""


def problem(section, radius=0.002):
    base = (sv.Metric.octahedron(),) * 2
    space = DesignSpace(base, A, initial_design(base, A, seed=3), {"sites": True, "euler": True, "radii": True})
    return DesignProblem(space, build_objective(section), mesh=HybridSettings(radius=radius), options=NewtonOptions())


def same_structure(a, b):
    """Same counts, and every vertex and strut node of ``a`` next to one of ``b`` (the build's order may differ)."""
    if (a.shell.vertices.shape != b.shell.vertices.shape or a.shell.triangles.shape != b.shell.triangles.shape
            or a.network.edges.shape != b.network.edges.shape):
        return False
    return all(cKDTree(y).query(x)[0].max() < 1e-4 * A for x, y in ((a.shell.vertices, b.shell.vertices),
                                                                   (a.network.nodes, b.network.nodes)))


@pytest.mark.parametrize("section", [{"type": "profile", "target": "axial", "directions": 4},
                                     {"type": "profile", "target": "cubic", "directions": 4, "model": "linear"},
                                     {"type": "auxetic_l2", "target_poisson_ratio": -0.5}],
                         ids=["profile", "profile_linear", "auxetic_l2"])
def test_hybrid_design_gradient_matches_finite_differences(section):
    prob = problem(section)
    z = prob.space.to_unit(prob.space.initial)
    direction = np.random.default_rng(0).normal(size=prob.space.n_free)
    centre = prob.evaluate(z)
    assert isinstance(centre.data.homogenization, sv.HybridHomogenization)
    plus, minus = prob.evaluate(z + STEP * direction), prob.evaluate(z - STEP * direction)
    for side in (plus, minus):
        assert same_structure(side.data.shell, centre.data.shell), "topology changed within the step"
    fd = (plus.objective - minus.objective) / (2 * STEP)
    assert abs(fd) > 1e-3 * np.linalg.norm(centre.gradient)
    assert centre.gradient @ direction == pytest.approx(fd, rel=1e-4)
    if section["type"] == "auxetic_l2":  # the density: shell area and strut lengths
        fd_rho = (plus.data.density - minus.data.density) / (2 * STEP)
        rho_gradient = prob.space.unit_gradient(centre.data.density_dp, prob.space.from_unit(z))
        assert rho_gradient @ direction == pytest.approx(fd_rho, rel=1e-5)


def json_merge(base, change):
    out = {key: dict(value) if isinstance(value, dict) else value for key, value in base.items()}
    for key, value in change.items():
        out[key] = {**out.get(key, {}), **value}
    return out


def test_a_hybrid_design_run(tmp_path):
    from starvoronoi.design import run_optimization, validate_config

    config = {"name": "hybrid", "cell": {"sites": 2, "metric": "octahedron", "seed": 3, "kind": "hybrid"},
              "mesh": {"strut_radius": 0.002}, "objective": {"type": "auxetic_l1"},
              "optimizer": {"max_iterations": 2}, "output": {"plots": False}}
    result = run_optimization(config, tmp_path)
    assert result["status"] == "finished"
    assert result["objective"]["final"] <= result["objective"]["initial"]
    final = result["properties"]["final"]
    assert final["struts"] > 0 and final["strut_radius"] == 0.002 * A
    assert final["relative_density"] == pytest.approx(final["shell_density"] + final["strut_density"], rel=1e-12)
    assert 0 < final["strut_density"] < final["shell_density"]
    assert set(final["poisson_ratios"]) == {"xy", "xz", "yx", "yz", "zx", "zy"}
    for bad, message in [({"mesh": {"target_edge_length": 0.1}}, 'it must be 0 with cell.kind = "hybrid"'),
                         ({"objective": {"type": "strength"}}, 'needs cell.kind = "shell"'),
                         ({"parameters": {"thickness": True}}, 'needs cell.kind = "shell"')]:
        with pytest.raises(ValueError, match=message):
            validate_config(json_merge(config, bad))
