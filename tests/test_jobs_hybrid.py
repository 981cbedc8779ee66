"""The jobs' ``structure = "hybrid"`` (issue 24): a unit cell is its shell and the strut solid of the struts on
it, a stretch test is :class:`HybridHomogenization`'s, and bad settings are named errors."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading, specs
from starvoronoi.mechanics.hybrid import strut_vertices
from starvoronoi.periodic.tiling import tiling
from test_jobs_kinds import box_domain, load, outcome, run_job  # noqa: F401  (box_domain: a fixture)

CELL = {"lattice": "bcc", "size": 0.01, "metric": {"shape": "octahedron"}}
RADIUS = 4e-4  # m: 0.04 a, below half the Kelvin cell's struts (a / 2 sqrt 2)


def kelvin():
    cell = sv.UnitCell.bcc(sv.Metric.octahedron(), 0.01)
    return cell.shell_mesh(exclude_self=True), cell.strut_network(exclude_self=True)


def test_hybrid_unit_cell_is_the_shell_then_the_strut_solid():
    result = outcome("unit_cell", {"cell": CELL, "tiles": 2, "structure": "hybrid", "strut_radius": RADIUS})
    mesh = load(result["files"]["mesh"])
    shell, network = kelvin()
    vertices, triangles, _, _, labels, _ = tiling(shell, 2)
    solid = network.solid(RADIUS, k=2)  # every Kelvin strut lies on the shell's edges
    nv, nt = int(mesh["shell_vertices"]), int(mesh["shell_triangles"])
    assert (nv, nt) == (len(vertices), len(triangles))
    np.testing.assert_allclose(mesh["vertices"][:nv], vertices, atol=1e-15)
    np.testing.assert_array_equal(mesh["triangles"][:nt], triangles)
    np.testing.assert_array_equal(mesh["labels"][:nt], labels)
    np.testing.assert_allclose(mesh["vertices"][nv:], solid.vertices, atol=1e-15)
    np.testing.assert_array_equal(mesh["triangles"][nt:], solid.triangles + nv)
    assert np.all(mesh["labels"][nt:] == -1) and len(mesh["cells"]) == len(mesh["triangles"])
    summary = result["summary"]
    assert summary["struts"] == len(network.edges) == 24 and summary["dropped_struts"] == 0
    assert summary["strut_density"] == pytest.approx(solid.relative_density, rel=1e-12)


def test_hybrid_stretch_is_the_hybrid_homogenizations():
    strains = [0.05, 0.1]
    params = {"cell": CELL, "tiles": 2, "structure": "hybrid", "strut_radius": RADIUS, "strains": strains}
    deformation = load(outcome("stretch", params)["files"]["deformation"])
    shell, network = kelvin()
    simulation = sv.HybridHomogenization(shell, network, specs.material_from_spec(None), radius=RADIUS)
    previous = None
    for step, strain in enumerate(strains):
        result = simulation.stretch([1.0, 0.0, 0.0], strain, initial=None if previous is None else previous.dofs)
        assert result.converged
        assert deformation["energy"][step] == pytest.approx(result.energy, rel=1e-10)
        np.testing.assert_allclose(deformation["F"][step], result.F, atol=1e-12)
        previous = result
    # the shell's block vertices are the equilibrium's, tiled with F
    rest, _, sources, shifts, _, _ = tiling(shell, 2)
    moved = deformation["positions"][-1]
    np.testing.assert_allclose(moved[:len(rest)], result.x[sources] + shell.size * shifts @ result.F.T, atol=1e-12)
    # the strut solid's ball at a strut node goes with the shell vertex that node is (its offset turned by F)
    struts = deformation["rest"][len(rest):]
    moved_struts = moved[len(rest):]
    vertex, shift = strut_vertices(shell, network)
    free = np.flatnonzero(network.periodic_source == np.arange(len(network.nodes)))
    checked = 0
    for node, v, s in zip(network.nodes[free], vertex, shift):
        offset = struts - node
        at_node = np.linalg.norm(offset, axis=1) < 1.15 * RADIUS
        target = result.x[v] + shell.size * s @ result.F.T
        np.testing.assert_allclose(moved_struts[at_node] - offset[at_node] @ result.F.T,
                                   np.broadcast_to(target, (at_node.sum(), 3)), atol=4e-5)
        checked += np.count_nonzero(at_node)
    assert checked > 50
    assert np.ptp(moved[:, 0]) == pytest.approx(1.1 * np.ptp(deformation["rest"][:, 0]), rel=2e-3)


@pytest.mark.parametrize("extra, words", [
    ({}, "params.strut_radius (m) is required with structure 'hybrid'"),
    ({"strut_radius": 0.0}, "params.strut_radius: must be positive"),
    ({"strut_radius": -1e-4}, "params.strut_radius: must be positive"),
    ({"strut_radius": 3e-3}, "larger than half the shortest strut"),
])
@pytest.mark.parametrize("kind", ["unit_cell", "stretch"])
def test_hybrid_radius_errors_are_named(kind, extra, words):
    event = run_job(kind, {"cell": CELL, "structure": "hybrid", **extra})[-1]
    assert event["event"] == "error" and event["type"] == "ValueError" and words in event["message"], event


def test_hybrid_refined_cell_is_refused_by_name():
    refined = {**CELL, "target_edge_length": 1e-3}
    event = run_job("unit_cell", {"cell": refined, "structure": "hybrid", "strut_radius": RADIUS})[-1]
    assert event["event"] == "error" and "a hybrid's shell is not refined" in event["message"], event


def test_hybrid_infill_is_the_shell_then_the_strut_solid_of_its_edges(box_domain):
    box, path = box_domain
    params = {"layout": {"kind": "lattice", "lattice": "bcc", "cell_size": 0.4}, "exclusion": "none"}
    walls = load(outcome("infill", params, inputs={"domain": path})["files"]["infill"])
    result = outcome("infill", {**params, "structure": "hybrid", "strut_radius": 0.01}, inputs={"domain": path})
    mesh = load(result["files"]["infill"])
    nv, nt = int(mesh["shell_vertices"]), int(mesh["shell_triangles"])
    np.testing.assert_array_equal(mesh["vertices"][:nv], walls["vertices"])
    np.testing.assert_array_equal(mesh["triangles"][:nt], walls["triangles"])
    np.testing.assert_array_equal(mesh["cells"][:nt], walls["cells"])
    layout = grading.lattice_layout(sv.Domain(box.vertices, box.faces), "bcc", cell_size=0.4)
    struts = grading.graded_infill(sv.Domain(box.vertices, box.faces), layout, sv.Metric.icosahedron(),
                                   exclusion="none").struts().solid(0.01, skin=False)
    np.testing.assert_allclose(mesh["vertices"][nv:], struts.vertices, atol=1e-15)
    np.testing.assert_array_equal(mesh["triangles"][nt:], struts.triangles + nv)
    assert len(struts.triangles) > 0 and np.all(mesh["cells"][nt:] == -1)
    assert result["summary"]["structure"] == "hybrid"
    assert result["summary"]["strut_density"] == pytest.approx(struts.relative_density, rel=1e-12)
