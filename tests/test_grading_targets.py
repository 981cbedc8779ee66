"""Grading by target property ([target], grading/targets.py): a small catalog of BCC cells evaluated by the linear
tensor path, the choice of design per site against brute-force oracles and the catalog spacing's bound, blends
measured (not assumed), topology respected, and the configuration errors."""

import json

import numpy as np
import pytest

from starvoronoi import grading
from starvoronoi.catalog import Catalog
from starvoronoi.catalog.cells import cell_spec, evaluate_spec
from starvoronoi.design.measure import MeshSettings
from starvoronoi.geometry.metric import Metric
from starvoronoi.grading.fields import AxisRanges
from starvoronoi.grading.run import build_domain, build_layout
from starvoronoi.grading.targets import (choose_for_target, expression_values, measure_target, spacing_bound,
                                         target_values, tensor_property)
from starvoronoi.mechanics import Material, NewtonOptions
from starvoronoi.periodic import UnitCell
from starvoronoi.periodic.lattices import bcc_sites, random_sites

ALPHAS = (-0.2, 0.0, 0.2, 0.4)
"""Icosahedra stretched along x by radii 1 + alpha u_x^2: E_x 7.1, 10.0, 13.9, 21.6 MPa (increasing)."""


def stretched_icosahedron(alpha):
    m = Metric.icosahedron()
    u = m.vertices / m.radii[:, None]
    return m.with_radii(m.radii * (1 + alpha * u[:, 0] ** 2))


def add_cell(catalog, name, cell):
    """Evaluate a cell (coarse shell, linear tensor) and store its record as a sweep would."""
    material = Material()
    spec = cell_spec(cell, MeshSettings())
    catalog.add({"id": name, "kind": "shell", "name": name, "code_version": "test", "cell": spec, "parameters": {},
                 "objective": None, "material": {"youngs_modulus": material.youngs_modulus,
                                                 "poisson_ratio": material.poisson_ratio,
                                                 "thickness": material.thickness},
                 "E_solid": material.youngs_modulus, "nu_solid": material.poisson_ratio,
                 "thickness": material.thickness, "created": float(len(catalog)),
                 **evaluate_spec(spec, material, NewtonOptions())})


@pytest.fixture(scope="module")
def catalog_path(tmp_path_factory):
    """Four stretched-icosahedron BCC cells, a BCC octahedron cell (another topology, E_x 19 MPa) and a random
    3-site cell (no lattice cell: never usable)."""
    path = tmp_path_factory.mktemp("targets") / "catalog.sqlite"
    catalog = Catalog(path)
    for alpha in ALPHAS:
        metric = stretched_icosahedron(alpha)
        add_cell(catalog, f"ico{alpha:+.1f}", UnitCell(bcc_sites(0.01), [metric, metric], 0.01))
    octahedron = Metric.octahedron()
    add_cell(catalog, "octahedron", UnitCell(bcc_sites(0.01), [octahedron, octahedron], 0.01))
    add_cell(catalog, "random", UnitCell(random_sites(3, 0.01, seed=1), Metric.cube(), 0.01))
    return path


@pytest.fixture(scope="module")
def values(catalog_path):
    """E_x of each stored design, by id."""
    return {r["id"]: tensor_property(r["elasticity_tensor"], "E_x") for r in Catalog(catalog_path).records()}


def config(catalog_path, target=None, **sections):
    """A beam graded along x from 7.5 to 21 MPa; ``target`` overrides keys of [target] (a ``kind`` replaces the
    ramp)."""
    target = target or {}
    ramp = {} if "kind" in target else {"kind": "ranges", "axis": "x",
                                        "ranges": [{"value": 7.5e6, "hi": -2.0}, {"value": 2.1e7, "lo": 2.0}]}
    base = {"name": "beam", "domain": {"box": {"lo": [-2.0, -0.5, -0.5], "hi": [2.0, 0.5, 0.5]}},
            "layout": {"lattice": "bcc", "cell_size": 0.5, "origin": [0.25, 0.25, 0.25]},
            "target": {"catalog": str(catalog_path), "property": "E_x", **ramp, **target},
            "infill": {"formats": ["obj"]}}
    base.update(sections)
    return base


def choices_of(cfg):
    cfg = grading.load_config(cfg)
    layout = build_layout(cfg["layout"], build_domain(cfg["domain"]))
    target = choose_for_target(cfg["target"], layout, cfg["infill"]["exclusion"])
    list(measure_target(target))
    return target, layout


def test_nearest_designs_track_a_ramp_within_half_the_catalog_spacing(catalog_path, values):
    target, layout = choices_of(config(catalog_path, {"interpolation_steps": 0}))
    usable = {k: v for k, v in values.items() if k != "random"}
    assert sorted(d.id for d in target.designs) == sorted(usable)
    achieved = np.array([target.measured[c][0] for c in target.choice_of_site])
    # oracle: the design whose E_x is nearest to each site's target, by brute force
    oracle = np.array([min(usable.values(), key=lambda v: abs(v - t)) for t in target.targets])
    np.testing.assert_array_equal(achieved, oracle)
    # the bound the catalog's spacing allows: half the gap between the stored values around each target
    levels = np.sort(list(usable.values()))
    gap = np.array([np.diff(levels)[np.searchsorted(levels, t) - 1] for t in target.targets])
    np.testing.assert_allclose(spacing_bound(target.targets, target.designs), gap / 2, rtol=0, atol=0)
    assert np.all(np.abs(achieved - target.targets) <= gap / 2)
    assert np.sqrt(np.mean((achieved - target.targets) ** 2)) <= np.sqrt(np.mean((gap / 2) ** 2))
    order = np.argsort(layout.sites[:, 0], kind="stable")
    assert np.all(np.diff(achieved[order]) >= 0)  # monotone along the ramp
    assert np.ptp(achieved) > 0.5 * np.ptp(target.targets)  # and it does rise


def test_blends_are_measured_on_their_own_cell_and_only_within_one_topology(catalog_path, values):
    target, _ = choices_of(config(catalog_path, {"interpolation_steps": 4}))
    blends = [(k, c) for k, c in enumerate(target.choices) if c.b is not None]
    assert blends
    for k, c in blends:
        assert c.a.id.startswith("ico") and c.b.id.startswith("ico")  # the octahedron has other faces
        assert 0 < c.weight <= 0.5 and (c.weight * 4) == round(c.weight * 4)
        assert c.predicted == pytest.approx((1 - c.weight) * values[c.a.id] + c.weight * values[c.b.id], rel=1e-14)
    # one blend rebuilt independently: metrics blended vertex by vertex, its BCC cell homogenized
    k, c = blends[len(blends) // 2]
    ma, mb = (stretched_icosahedron(float(i[3:])) for i in (c.a.id, c.b.id))
    metric = Metric((1 - c.weight) * ma.vertices + c.weight * mb.vertices, ma.faces)
    C = evaluate_spec(cell_spec(UnitCell(bcc_sites(0.01), [metric, metric], 0.01), MeshSettings()), Material(),
                      NewtonOptions())["elasticity_tensor"]
    assert target.measured[k][0] == pytest.approx(tensor_property(C, "E_x"), rel=1e-9)
    # the blend lies between its ends here, but not on the straight line (Fig. 1: metrics do not blend linearly)
    assert min(values[c.a.id], values[c.b.id]) < target.measured[k][0] < max(values[c.a.id], values[c.b.id])
    assert target.measured[k][0] != pytest.approx(c.predicted, rel=1e-4)
    # with blends the deviation stays within the nearest-only bound of the spacing
    achieved = np.array([target.measured[c][0] for c in target.choice_of_site])
    bound = spacing_bound(target.targets, target.designs)
    assert np.sqrt(np.mean((achieved - target.targets) ** 2)) < np.sqrt(np.mean(bound ** 2))
    for k, c in blends:  # the weight rounded to a multiple of 1/4: the prediction within 1/8 of the pair's gap
        at = target.targets[target.choice_of_site == k]
        assert np.all(np.abs(c.predicted - at) <= abs(c.b.value - c.a.value) / 8 * (1 + 1e-12))


def test_no_blend_across_topologies(catalog_path, values):
    # 18.5 MPa: nearest is the octahedron (19.0), the only design of its faces: it stands alone
    target, _ = choices_of(config(catalog_path, {"kind": "constant", "value": 1.85e7}))
    (choice,) = target.choices
    assert choice.a.id == "octahedron" and choice.b is None and "topology" in choice.note
    assert target.measured[0][0] == values["octahedron"]
    # 15 MPa: nearest is ico+0.2 (13.9); its neighbour of the same faces above is ico+0.4 (21.7), past the
    # octahedron; w = (15 - 13.9) / (21.7 - 13.9) = 0.14, rounded to 1/4
    target, _ = choices_of(config(catalog_path, {"kind": "constant", "value": 1.5e7}))
    (choice,) = target.choices
    assert (choice.a.id, choice.b.id, choice.weight) == ("ico+0.2", "ico+0.4", 0.25)


def test_run_writes_the_target_report_and_plot(catalog_path, tmp_path):
    cfg = config(catalog_path, {"interpolation_steps": 2})
    cfg["domain"]["box"] = {"lo": [-1.0, -0.5, -0.5], "hi": [1.0, 0.5, 0.5]}
    result = grading.run_grading(cfg, tmp_path)
    assert result["status"] == "done" and result["stiffness"] == []  # [stiffness] is off with a target
    report = json.loads((tmp_path / "result.json").read_text())["target"]
    sites = np.load(tmp_path / "sites.npz")
    deviation = sites["target_measured"] - sites["target"]
    assert report["rms_deviation"] == pytest.approx(np.sqrt(np.mean(deviation ** 2)), rel=1e-12)
    assert report["rms_deviation"] < report["rms_spacing_bound"]
    assert sum(c["sites"] for c in report["choices"]) == len(sites["sites"]) == result["counts"]["sites"]
    assert (tmp_path / "target.png").stat().st_size > 10_000


def test_target_fields_weigh_values_like_the_metric_fields_weigh_metrics(catalog_path):
    points = np.random.default_rng(0).uniform(-3, 3, (50, 3))
    spec = grading.load_config(config(catalog_path, {"ranges": [{"value": 1e7, "hi": -1.0}, {"value": 2e7,
                                                                                              "lo": 1.5}]}))["target"]
    metrics = [Metric.icosahedron(), stretched_icosahedron(0.2)]
    weights = AxisRanges(metrics, [[-np.inf, -1.0], [1.5, np.inf]], "x").weights(points)
    np.testing.assert_allclose(target_values(spec, points), weights @ [1e7, 2e7], rtol=1e-15)
    np.testing.assert_allclose(expression_values("1e7 + 2e6 * x - sqrt(abs(y)) * z", points),
                               1e7 + 2e6 * points[:, 0] - np.sqrt(np.abs(points[:, 1])) * points[:, 2])


@pytest.mark.parametrize("target, sections, message", [
    ({"catalog": None}, {}, "target.catalog: is required"),
    ({"catalog": "missing.sqlite"}, {}, "target.catalog: file"),
    ({"property": "E_q"}, {}, "target.property: must be one of"),
    ({"kind": "spline"}, {}, "target.kind"),
    ({"ranges": [{"value": 5e6, "hi": -2.0}, {"value": 2.1e7, "lo": 2.0}]}, {}, "below the smallest E_x"),
    ({"ranges": [{"value": 8e6, "hi": -2.0}, {"value": 9e7, "lo": 2.0}]}, {}, "above the largest E_x"),
    ({"kind": "expression", "expression": "__import__('os')"}, {}, "target.expression"),
    ({"kind": "expression", "expression": "x.real"}, {}, "target.expression"),
    ({"kind": "expression", "expression": "1e7 + t"}, {}, "unknown name 't'"),
    ({"interpolation_steps": -1}, {}, "target.interpolation_steps"),
    ({}, {"infill": {"exclusion": "same_metric"}}, "infill.exclusion"),
    ({}, {"field": {"kind": "constant", "metric": "M1"}}, "field: give [metrics] and [field], or [target]"),
    ({}, {"layout": {"kind": "random", "count": 20}}, "layout.kind: grading by target needs a lattice"),
    ({}, {"layout": {"lattice": "bcc", "cell_size": 0.5, "rotation": [0.1, 0, 0]}}, "layout.rotation"),
])
def test_bad_target_configs_name_the_problem(catalog_path, target, sections, message):
    cfg = config(catalog_path, target, **sections)
    cfg["target"] = {k: v for k, v in cfg["target"].items() if v is not None}
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("(", r"\(")):
        choices_of(cfg)


def test_catalogs_without_usable_designs_are_named(catalog_path, tmp_path):
    empty = tmp_path / "empty.sqlite"
    Catalog(empty)
    with pytest.raises(ValueError, match=r"target.catalog: .*empty"):
        choices_of(config(empty))
    only_random = tmp_path / "random.sqlite"
    source = Catalog(catalog_path)
    record = next(r for r in source.records() if r["id"] == "random")
    Catalog(only_random).add({**record, "elasticity_tensor": record["elasticity_tensor"].tolist()})
    with pytest.raises(ValueError, match=r"target.catalog: none of the 1 designs .* is a bcc lattice cell"):
        choices_of(config(only_random))


def test_out_of_range_says_by_how_much(catalog_path, values):
    lowest = min(v for k, v in values.items() if k != "random")
    with pytest.raises(ValueError) as error:
        choices_of(config(catalog_path, {"kind": "constant", "value": lowest - 1e6}))
    assert "by 1e+06 Pa" in str(error.value) and "E_x = " in str(error.value)


def test_the_properties_are_the_catalog_s_and_the_schema_takes_what_the_loader_takes(catalog_path):
    from starvoronoi.catalog.properties import AXIS_PAIRS
    from starvoronoi.specs import json_schema
    from starvoronoi.specs.grading import TARGET_PROPERTIES

    assert TARGET_PROPERTIES == ("E_hill", "E_x", "E_y", "E_z") + tuple(f"nu_{p}" for p in AXIS_PAIRS)
    schema = json_schema()["$defs"]["target"]
    loaded = grading.load_config(config(catalog_path))["target"]
    assert set(loaded) <= set(schema["properties"])
    assert schema["properties"]["property"]["enum"] == list(TARGET_PROPERTIES)


def test_the_command_line_names_a_target_beyond_the_catalog_on_one_line(catalog_path, tmp_path, capsys):
    from starvoronoi import cli

    path = tmp_path / "beam.toml"
    path.write_text(f"""
[domain]
box = {{ lo = [-2.0, -0.5, -0.5], hi = [2.0, 0.5, 0.5] }}
[layout]
cell_size = 0.5
origin = [0.25, 0.25, 0.25]
[target]
catalog = "{catalog_path.name}"
property = "E_hill"
kind = "constant"
value = 1e9
""")
    (tmp_path / catalog_path.name).write_bytes(catalog_path.read_bytes())
    assert cli.main(["grade", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip()
    assert "above the largest E_hill" in error and "Traceback" not in error and len(error.splitlines()) == 1


def test_nearest_among_chosen_records_takes_their_derived_properties(catalog_path, values):
    catalog = Catalog(catalog_path)
    among = [{**r, "E_x": values[r["id"]]} for r in catalog.records() if r["id"] != "random"]
    assert catalog.nearest({"E_x": 1.2e7}, among=among)["id"] == "ico+0.2"  # 13.9 MPa, nearer than 10.0
    with pytest.raises(ValueError, match="nearest: target needs properties"):
        catalog.nearest({"E_x": 1.2e7})  # not a stored column
