"""The add-on's catalog browser and Infill > Grade by target, in headless Blender, on the stored sample catalog
(sample_files/catalog/bcc_ramp.sqlite, ten BCC cells of stretched icosahedra)."""

import json

import addon_support  # noqa: F401  (before bpy: scratch user folder, repository on sys.path)
import numpy as np
import pytest

bpy = addon_support.import_bpy()

from starvoronoi import grading  # noqa: E402
from starvoronoi.catalog import Catalog  # noqa: E402
from starvoronoi.catalog.cells import mesh_settings  # noqa: E402
from test_addon_operators import add_cube, addon, attribute, domain_of, mesh_arrays, scene  # noqa: E402,F401
from test_addon_ui import Layout  # noqa: E402

SAMPLE = addon_support.REPO / "sample_files" / "catalog" / "bcc_ramp.sqlite"


class IconLayout(Layout):
    """The UI stand-in, also taking the map previews."""

    def _child(self, *args, **kwargs):
        return IconLayout(self.log)

    row = column = box = split = _child

    def template_icon(self, icon_value=0, scale=1.0):
        assert icon_value > 0
        self.log.append(("icon", icon_value))


def draw_catalog_panels(context):
    from addon import catalog_panels

    seen = set()
    for panel in (cls for cls in catalog_panels.classes if issubclass(cls, bpy.types.Panel)):
        log = []
        panel.draw(type("P", (), {"layout": IconLayout(log)})(), context)
        seen.update(log)
    return seen


def load_catalog(scene):
    scene.starvoronoi_catalog.path = str(SAMPLE)
    assert bpy.ops.starvoronoi.catalog_load() == {"FINISHED"}
    return scene.starvoronoi_catalog


def test_catalog_settings_have_tooltips_and_the_panels_draw(scene):
    from addon import catalog_operators, catalog_properties

    rnas = [cls.bl_rna for cls in catalog_properties.classes]
    rnas += [getattr(bpy.ops.starvoronoi, cls.bl_idname.split(".")[1]).get_rna_type()
             for cls in catalog_operators.classes]
    missing = [f"{rna.identifier}.{p.identifier}" for rna in rnas for p in rna.properties
               if p.identifier not in ("rna_type", "name", "bl_idname") and not p.description.strip()]
    assert missing == []
    before = draw_catalog_panels(bpy.context)
    assert ("operator", "starvoronoi.catalog_load") in before and ("operator", "starvoronoi.grade_target") in before
    assert ("list", "entries") in before and ("label", "No map yet: Load catalog") in before
    load_catalog(scene)
    after = draw_catalog_panels(bpy.context)  # the property map (its preview icon only where a UI draws one)
    assert ("label", "Image 'SV catalog stiffness_poisson' (Image Editor for full size)") in after


def test_load_catalog_shows_the_maps_and_lists_the_designs(scene):
    settings = load_catalog(scene)
    records = Catalog(SAMPLE).records()
    assert [e.design_id for e in settings.entries] == [r["id"] for r in records]
    assert [e.E_hill for e in settings.entries] == pytest.approx([r["E_hill"] for r in records], rel=1e-6)
    for name in ("stiffness_poisson", "anisotropy_density"):
        image = bpy.data.images["SV catalog " + name]
        assert image.packed_file is not None and image.size[0] > 100  # kept in the .blend, not in a temp folder


def test_build_design_puts_the_stored_cell_into_the_scene(scene):
    settings = load_catalog(scene)
    settings.entry_index, settings.tiles = 6, 2
    assert bpy.ops.starvoronoi.catalog_cell() == {"FINISHED"}
    obj = bpy.context.active_object
    record = Catalog(SAMPLE).records()[6]
    cell = Catalog.build(record)
    vertices, triangles = mesh_settings(record["cell"]).build(cell).tiled(2)
    got_vertices, got_triangles = mesh_arrays(obj)
    np.testing.assert_allclose(got_vertices, vertices, atol=1e-9)
    assert got_triangles.shape == triangles.shape
    spec = json.loads(obj["starvoronoi_cell"])
    assert spec["sites"] == cell.sites.tolist() and obj["starvoronoi_tiles"] == 2
    assert bpy.ops.starvoronoi.stretch_test.poll()  # a cell the Mechanics panel can use


def test_grade_by_target_fills_the_part_and_reports_its_deviation(scene, tmp_path):
    cube = add_cube(location=(0.0, 0.0, 0.0), size=2.0)
    infill, settings = scene.starvoronoi.infill, scene.starvoronoi_catalog
    infill.lattice, infill.cell_size = "bcc", 0.5
    settings.path, settings.target_property, settings.axis = str(SAMPLE), "E_x", "x"
    settings.start, settings.end, settings.start_value, settings.end_value = -1.0, 1.0, 1.0e7, 2.0e7
    settings.steps, settings.out_dir = 0, str(tmp_path)
    assert bpy.ops.starvoronoi.grade_target() == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.name == f"{cube.name} target infill" and cube.display_type == "WIRE"
    layout = grading.lattice_layout(domain_of(cube), "bcc", 0.5, origin=(0.25, 0.25, 0.25))
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["counts"]["sites"] == len(layout)
    assert set(np.unique(attribute(obj, "sv_cell"))) <= set(range(len(layout)))
    vertices, _ = mesh_arrays(obj)
    assert np.all(np.abs(vertices) <= 1.0 + 1e-6)  # inside the part
    report = result["target"]
    assert report["property"] == "E_x" and report["rms_deviation"] <= report["rms_spacing_bound"]
    assert bpy.data.images["SV catalog target"].packed_file is not None


def test_grade_by_target_errors_become_reports(scene):
    add_cube(location=(0.0, 0.0, 0.0), size=2.0)
    settings = scene.starvoronoi_catalog
    settings.path = ""
    with pytest.raises(RuntimeError, match="choose a catalog file"):
        bpy.ops.starvoronoi.grade_target()
    settings.path, settings.start, settings.end = str(SAMPLE), 1.0, -1.0
    with pytest.raises(RuntimeError, match="must lie before"):
        bpy.ops.starvoronoi.grade_target()
    settings.start, settings.end, settings.start_value = -1.0, 1.0, 1.0e3
    with pytest.raises(RuntimeError, match="below the smallest E_x"):
        bpy.ops.starvoronoi.grade_target()
    assert not any(o.name.endswith("target infill") for o in scene.objects)
