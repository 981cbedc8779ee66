"""The catalog job kinds (``catalog_map``, ``catalog_cell``) and ``grade`` with a [target] config given as a dict,
on the stored sample catalog (sample_files/catalog/bcc_ramp.sqlite, ten BCC cells)."""

from pathlib import Path

import numpy as np
import pytest

from starvoronoi.catalog import Catalog
from starvoronoi.specs import CellSpec
from test_jobs_kinds import load, outcome, run_job

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_files" / "catalog" / "bcc_ramp.sqlite"


def test_catalog_map_draws_the_maps_and_lists_the_designs(tmp_path):
    result = outcome("catalog_map", {"catalog": str(SAMPLE)}, out_dir=tmp_path)
    records = Catalog(SAMPLE).records()
    entries = result["summary"]["entries"]
    assert [e["id"] for e in entries] == [r["id"] for r in records]
    assert [e["E_hill"] for e in entries] == [r["E_hill"] for r in records]
    assert all(e["buildable"] for e in entries)
    for path in result["files"].values():
        assert Path(path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_catalog_cell_builds_the_stored_design_and_a_spec_that_rebuilds_it(tmp_path):
    record = Catalog(SAMPLE).records()[4]
    result = outcome("catalog_cell", {"catalog": str(SAMPLE), "id": record["id"], "tiles": 2},
                     out_dir=tmp_path)
    cell = Catalog.build(record)
    mesh = load(result["files"]["mesh"])
    np.testing.assert_array_equal(mesh["sites"], cell.sites)
    assert result["summary"]["name"] == record["name"] and result["summary"]["tiles"] == 2
    rebuilt = CellSpec.from_dict(result["summary"]["cell"]).cell()
    for a, b in zip(rebuilt.metrics, cell.metrics):
        np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=1e-15)


@pytest.mark.parametrize("params, words", [
    ({"catalog": "/nonexistent/catalog.sqlite", "id": "x"}, "params.catalog"),
    ({"catalog": str(SAMPLE), "id": "nope"}, "params.id: 'nope' is no design"),
])
def test_bad_catalog_jobs_name_the_problem(tmp_path, params, words):
    event = run_job("catalog_cell", params, out_dir=tmp_path)[-1]
    assert event["event"] == "error" and words in event["message"]


def test_grade_by_target_from_a_dict_reports_its_deviation(tmp_path):
    config = {"name": "block", "domain": {"box": {"lo": [-1.0, -0.5, -0.5], "hi": [1.0, 0.5, 0.5]}},
              "layout": {"lattice": "bcc", "cell_size": 0.5, "origin": [0.25, 0.25, 0.25]},
              "target": {"catalog": str(SAMPLE), "property": "E_x", "kind": "ranges", "axis": "x",
                         "ranges": [{"value": 1.0e7, "hi": -1.0}, {"value": 1.4e7, "lo": 1.0}],
                         "interpolation_steps": 0}}
    result = outcome("grade", {"config": config}, out_dir=tmp_path)
    sites = np.load(tmp_path / "sites.npz")
    rms = np.sqrt(np.mean((sites["target_measured"] - sites["target"]) ** 2))
    assert result["summary"]["rms_deviation"] == pytest.approx(rms, rel=1e-12)
    assert Path(result["files"]["target_plot"]).is_file()
