"""The spec layer (starvoronoi.specs): one reader for metrics, cells, materials and layouts; round trips, named
errors, the older key names, and the JSON schema the add-on bundles."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import design, grading, specs
from starvoronoi.specs import CellSpec, MaterialSpec, MeshSpec, MetricSpec
from starvoronoi.specs.grading import FieldEntry, FieldSpec, LayoutSpec

REPO = Path(__file__).resolve().parents[1]

METRIC_TOML = """
[metric]
shape = "cube"
radii = { random = [0.5, 1.5] }
scale = [2.0, 1.0, 0.5]
euler = "random"
seed = 7
"""

CELL_TOML = """
[cell]
sites = [[0.0, 0.0, 0.0], [0.002, 0.001, -0.003]]
size = 0.01
exclude_self = false
target_edge_length = 0.002
merge_tolerance = 0.0
[[cell.metric]]
shape = "octahedron"
euler = [0.1, 0.2, 0.3]
[[cell.metric]]
shape = "icosahedron"
radii = [1.0, 1.1, 0.9, 1.0, 1.0, 1.2, 0.8, 1.0, 1.0, 1.0, 1.05, 0.95]
"""


def test_toml_metric_spec_round_trips_and_builds_what_it_says():
    table = tomllib.loads(METRIC_TOML)["metric"]
    spec = MetricSpec.from_dict(table)
    assert spec == MetricSpec(shape="cube", random_radii=(0.5, 1.5), scale=(2.0, 1.0, 0.5), euler="random", seed=7)
    assert spec.to_dict() == table and MetricSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    metrics = spec.build(3)
    # the draws, redone by hand: every site's radius factors, then every site's rotation, from one generator
    rng = np.random.default_rng(7)
    base = sv.Metric.cube()
    stretch = np.linalg.norm(base.directions * [2.0, 1.0, 0.5], axis=1)
    factors = [rng.uniform(0.5, 1.5, 8) for _ in range(3)]
    angles = [rng.uniform(0.0, 2.0 * np.pi, 3) for _ in range(3)]
    for metric, f, e in zip(metrics, factors, angles):
        np.testing.assert_array_equal(metric.vertices, base.with_radii(base.radii * stretch * f).rotated(e).vertices)


def test_toml_cell_spec_round_trips_and_builds_the_direct_shell():
    table = tomllib.loads(CELL_TOML)["cell"]
    spec = CellSpec.from_dict(table)
    assert spec.mesh == MeshSpec(exclude_self=False, target_edge_length=0.002, merge_tolerance=0.0)
    assert CellSpec.from_dict(spec.to_dict()) == spec
    assert CellSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    cell, shell = spec.shell()
    radii = tomllib.loads(CELL_TOML)["cell"]["metric"][1]["radii"]
    direct = sv.UnitCell(np.array(table["sites"]), [sv.Metric.octahedron().rotated([0.1, 0.2, 0.3]),
                                                    sv.Metric.icosahedron().with_radii(radii)], 0.01)
    expected = direct.shell_mesh(exclude_self=False, target_edge_length=0.002, merge_tolerance=0.0)
    np.testing.assert_array_equal(shell.vertices, expected.vertices)
    np.testing.assert_array_equal(shell.triangles, expected.triangles)


def test_material_and_layout_specs_round_trip():
    material = MaterialSpec.from_dict({"youngs_modulus": 2e9, "thickness": 1e-4})
    assert material.material() == sv.mechanics.Material(2e9, 0.45, 1e-4)
    assert MaterialSpec.from_dict(material.to_dict()) == material
    for table in ({"kind": "random", "count": 40, "seed": 3, "min_separation": 0.1},
                  {"kind": "lattice", "lattice": "fcc", "cell_size": 0.5, "origin": [0.1, 0.0, 0.0], "jitter": 0.1}):
        layout = LayoutSpec.from_dict(table)
        assert LayoutSpec.from_dict(layout.to_dict()) == layout
        assert {k: v for k, v in layout.to_dict().items() if k in table} == table


@pytest.mark.parametrize("table, message", [
    ({"shape": "dodecahedron"}, r"^metric\.shape: must be one of 'tetrahedron'.*got 'dodecahedron'$"),
    ({"radii": [1.0, -2.0]}, r"^metric\.radii\[1\]: must be positive, got -2\.0$"),
    ({"radii": "big"}, r"^metric\.radii: must be a list of positive numbers or \{random = \[lo, hi\]\}"),
    ({"radii": {"random": [2.0, 1.0]}}, r"^metric\.radii\.random: must be \[lo, hi\] with 0 < lo <= hi"),
    ({"radii": {"randum": [1.0, 2.0]}}, r"^metric\.radii\.randum: unknown key"),
    ({"scale": [1.0, 0.0, 1.0]}, r"^metric\.scale: must be positive, got \[1\.0, 0\.0, 1\.0\]$"),
    ({"scale": [1.0, 1.0]}, r"^metric\.scale: must be a list of 3 numbers"),
    ({"euler": "sometimes"}, r'^metric\.euler: must be 3 angles or "random"'),
    ({"euler": [0.0, float("nan"), 0.0]}, r"^metric\.euler\[1\]: must be a finite number"),
    ({"seed": -1}, r"^metric\.seed: must be at least 0, got -1$"),
    ({"seed": 1.5}, r"^metric\.seed: must be an integer, got 1\.5$"),
    ({"mesh": "ball.obj"}, r"^metric\.mesh: unknown key"),  # job payloads name no files
    ("icosahedron", r"^metric: must be a table \(dict\), got str$"),
])
def test_every_bad_metric_value_is_named(table, message):
    with pytest.raises(ValueError, match=message):
        MetricSpec.from_dict(table)


@pytest.mark.parametrize("table, message", [
    ({"size": 0}, r"^cell\.size: must be positive, got 0$"),
    ({"lattice": "hcp"}, r"^cell\.lattice: must be one of 'sc', 'bcc', 'fcc', 'random', got 'hcp'$"),
    ({"n_sites": 0}, r"^cell\.n_sites: must be positive, got 0$"),
    ({"sites": [[0, 0], [1, 1]]}, r"^cell\.sites: must be a list of \[x, y, z\] positions"),
    ({"sites": [["a", 0, 0]]}, r"^cell\.sites: must be a list of \[x, y, z\] positions"),
    ({"sites": [[0, 0, 0]], "lattice": "sc"}, r"^cell: give either lattice or sites, not both$"),
    ({"exclude_self": 1}, r"^cell\.exclude_self: must be true or false, got 1$"),
    ({"target_edge_length": -1e-3}, r"^cell\.target_edge_length: must be positive"),
    ({"metric": [{"shape": "cube"}, {"radii": [0]}]}, r"^cell\.metric\[1\]\.radii\[0\]: must be positive"),
    ({"sites": [[0, 0, 0]], "metric": [{}, {}]}, r"^cell\.metric: lists 2 metric specs for 1 sites$"),
    ({"colour": "red"}, r"^cell\.colour: unknown key \(unknown keys are refused; allowed: lattice, sites"),
])
def test_every_bad_cell_value_is_named(table, message):
    with pytest.raises(ValueError, match=message):
        CellSpec.from_dict(table)


def test_a_metric_that_does_not_fit_its_shape_is_named_when_built():
    spec = CellSpec.from_dict({"lattice": "bcc", "metric": [{"shape": "cube"}, {"radii": [1.0, 2.0]}]})
    with pytest.raises(ValueError, match=r"^cell\.metric\[1\]: radii must have shape \(12,\) \(one per vertex: "
                                         r"icosahedron has 12 vertices\), got 2 radii$"):
        spec.cell()
    with pytest.raises(ValueError, match=r"^cell\.metric: lists 2 metric specs for 1 sites$"):
        CellSpec.from_dict({"lattice": "sc", "metric": [{}, {}]}).cell()


@pytest.mark.parametrize("table, message", [
    ({"youngs_modulus": -1.0}, r"^material\.youngs_modulus: must be positive"),
    ({"poisson_ratio": 0.5}, r"^material\.poisson_ratio: must lie in \(-1, 0\.5\), got 0\.5$"),
    ({"thickness": "thin"}, r"^material\.thickness: must be a finite number, got 'thin'$"),
    ({"density": 1.0}, r"^material\.density: unknown key"),
])
def test_every_bad_material_value_is_named(table, message):
    with pytest.raises(ValueError, match=message):
        MaterialSpec.from_dict(table)


@pytest.mark.parametrize("table, message", [
    ({"kind": "grid"}, r"^layout\.kind: must be one of 'lattice', 'random'"),
    ({"kind": "random"}, r"^layout\.count: is required for a random layout$"),
    ({"kind": "random", "count": 0}, r"^layout\.count: must be at least 1"),
    ({"cell_size": 1.0, "count": 3}, r"^layout\.count: does not apply to a lattice layout$"),
    ({}, r"^layout\.cell_size: is required for a lattice layout$"),
    ({"cell_size": 1.0, "jitter": -0.1}, r"^layout\.jitter: must be at least 0\.0"),
    ({"cell_size": 1.0, "origin": [0, 0]}, r"^layout\.origin: must be a list of 3 numbers"),
])
def test_every_bad_layout_value_is_named(table, message):
    with pytest.raises(ValueError, match=message):
        LayoutSpec.from_dict(table)


def test_field_specs_round_trip_with_names_or_metric_specs():
    names = {"M1", "M2"}

    def named(value, path):
        if value not in names:
            raise ValueError(f"{path}: names no metric")
        return value

    table = {"kind": "planes", "power": 3.0, "planes": [{"metric": "M1", "point": [0.0, 0.0, 0.0],
                                                         "normal": [1.0, 0.0, 0.0]}]}
    field = FieldSpec.from_dict(table, named)
    assert field == FieldSpec("planes", entries=(FieldEntry("M1", point=(0.0, 0.0, 0.0), normal=(1.0, 0.0, 0.0)),),
                              power=3.0)
    assert field.to_dict() == table
    payload = {"kind": "ranges", "axis": [0.0, 1.0, 0.0],
               "ranges": [{"lo": None, "hi": 0.5, "metric": {"shape": "cube"}}, {"lo": 0.5, "hi": None, "metric": None}]}
    field = FieldSpec.from_dict(payload, MetricSpec.from_dict, "params.field", open_ends_only=False)
    assert [e.metric for e in field.entries] == [MetricSpec(shape="cube"), MetricSpec()]
    assert field.axis == (0.0, 1.0, 0.0) and field.entries[1].hi is None
    with pytest.raises(ValueError, match=r"^field\.ranges\[1\]\.lo: is required \(only the first range may be left open\)$"):
        FieldSpec.from_dict({"kind": "ranges", "ranges": [{"metric": "M1", "hi": 0.5}, {"metric": "M2"}]}, named)
    with pytest.raises(ValueError, match=r"^params\.field\.kind: must be one of 'constant', 'ranges', 'points'"):
        FieldSpec.from_dict({"kind": "planes"}, MetricSpec.from_dict, "params.field",
                            kinds=("constant", "ranges", "points"))
    with pytest.raises(ValueError, match=r"^field\.planes\[0\]\.normal: must not be the zero vector$"):
        FieldSpec.from_dict({"kind": "planes", "planes": [{"metric": "M1", "point": [0, 0, 0], "normal": [0, 0, 0]}]},
                            named)
    with pytest.raises(ValueError, match=r"^field\.power: does not apply to a ranges field$"):
        FieldSpec.from_dict({"kind": "ranges", "power": 2.0, "ranges": [{"metric": "M1"}]}, named)


def test_older_metric_names_are_read_from_files_and_refused_in_payloads_with_the_new_name():
    old = {"shape": "icosahedron", "rotation": [0.0, 0.0, 0.3], "radius_factors": [0.6, 1.4], "seed": 2}
    new = {"shape": "icosahedron", "euler": [0.0, 0.0, 0.3], "radii": {"random": [0.6, 1.4]}, "seed": 2}
    assert MetricSpec.from_dict(old, old_names=True) == MetricSpec.from_dict(new)
    np.testing.assert_array_equal(grading.build_metric(old).vertices, MetricSpec.from_dict(new).metric().vertices)
    with pytest.raises(ValueError, match=r"^metric\.rotation: unknown key .*; rename rotation to euler$"):
        MetricSpec.from_dict(old)
    with pytest.raises(ValueError, match=r"radius_factors: unknown key .*rename radius_factors to radii = "
                                         r"\{random = \[lo, hi\]\}$"):
        MetricSpec.from_dict({"radius_factors": [0.6, 1.4]})
    with pytest.raises(ValueError, match=r"^metrics\.M1: give at most one of 'rotation' and 'euler'$"):
        MetricSpec.from_dict({"rotation": [0, 0, 0], "euler": [0, 0, 0]}, "metrics.M1", old_names=True)


def test_a_grading_file_in_the_new_names_loads_to_the_same_configuration(tmp_path):
    sample = (REPO / "sample_files" / "grading" / "holed_box_points.toml").read_text()
    regular = '[metrics.regular]\nshape = "icosahedron"\n'
    assert regular in sample and "radius_factors = [0.6, 1.4]" in sample
    old = sample.replace(regular, regular + "rotation = [0.1, 0.0, 0.2]\n")
    new = sample.replace(regular, regular + "euler = [0.1, 0.0, 0.2]\n").replace(
        "radius_factors = [0.6, 1.4]", "radii = { random = [0.6, 1.4] }")
    (tmp_path / "meshes").symlink_to(REPO / "sample_files" / "meshes")  # the part, named relative to the file
    (tmp_path / "grading").mkdir()
    (tmp_path / "grading" / "old.toml").write_text(old)
    (tmp_path / "grading" / "new.toml").write_text(new)
    loaded_old, loaded_new = (grading.load_config(tmp_path / "grading" / name) for name in ("old.toml", "new.toml"))
    loaded_old.pop("name"), loaded_new.pop("name")
    assert loaded_new == loaded_old and loaded_old["metrics"]["regular"]["rotation"] == [0.1, 0.0, 0.2]


def test_every_sample_configuration_still_loads():
    for path in sorted((REPO / "sample_files" / "grading").glob("*.toml")):
        config = grading.load_config(path)
        assert config.get("metrics") or config["target"]["catalog"]
    for path in sorted((REPO / "sample_files" / "design").glob("*.toml")):
        assert design.DesignSettings.read(path).config == design.load_config(path)


def test_a_design_run_s_final_cell_spec_rebuilds_its_cell():
    settings = design.DesignSettings.read({"cell": {"sites": 2, "seed": 1}, "mesh": {"target_edge_length": 0.2},
                                           "objective": {"type": "profile"}})
    final = settings.space.initial
    cell = settings.space.cell(final)
    spec = settings.cell_spec(cell, final.to_dict())
    assert spec.mesh == MeshSpec(True, 0.2 * 0.01, None)
    rebuilt = CellSpec.from_dict(json.loads(json.dumps(spec.to_dict()))).cell()
    np.testing.assert_array_equal(rebuilt.sites, cell.sites)
    for a, b in zip(rebuilt.metrics, cell.metrics):
        np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=1e-15)


def test_the_schema_names_every_key_the_specs_read_and_the_addon_bundles_it_unchanged():
    from addon.payload_schema import SCHEMA

    schema = specs.json_schema()
    assert SCHEMA == schema, "addon/payload_schema.py is stale: python -m starvoronoi.specs addon/payload_schema.py"
    definitions = schema["$defs"]
    assert set(definitions["metric"]["properties"]) == set(specs.metric.METRIC_KEYS) - {"mesh"}
    assert set(definitions["cell"]["properties"]) == set(specs.CELL_KEYS)
    assert definitions["metric"]["properties"]["shape"]["enum"] == list(specs.METRIC_SHAPES)
    assert definitions["cell"]["properties"]["lattice"]["enum"] == list(specs.LATTICES)
    assert definitions["cell"]["properties"]["size"]["default"] == CellSpec().size
    assert definitions["material"]["properties"]["poisson_ratio"]["default"] == MaterialSpec().poisson_ratio


def test_the_addon_payload_check_accepts_what_the_backend_reads_and_refuses_what_it_refuses():
    from addon import properties

    good = {"lattice": "random", "n_sites": 3, "size": 0.01, "seed": 1, "exclude_self": True,
            "target_edge_length": 0.001, "metric": {"shape": "cube", "euler": "random", "seed": 2,
                                                    "radii": {"random": [0.6, 1.4]}, "scale": [1.0, 2.0, 1.0]}}
    assert properties.checked(good, "cell") is good
    CellSpec.from_dict(good)  # the backend reads it too
    for bad, words in (({**good, "lattice": "hcp"}, "cell.lattice must be one of"),
                       ({**good, "size": -1.0}, "cell.size = -1.0 breaks exclusiveMinimum 0"),
                       ({**good, "metric": {"shape": "cube", "rotation": [0, 0, 0]}}, "metric"),
                       ({**good, "colour": 1}, "cell.colour is not a key the backend reads")):
        with pytest.raises(ValueError, match=words):
            properties.checked(bad, "cell")
        with pytest.raises(ValueError):
            CellSpec.from_dict(bad)
    assert [item[0] for item in properties.SHAPES] == ["icosahedron", "octahedron", "tetrahedron", "cube",
                                                       "subdivided_octahedron"]
