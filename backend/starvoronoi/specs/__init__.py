"""The spec layer: typed, validated, frozen descriptions of what the user asks for, read once from TOML, JSON
(job payloads) or Python and turned into the runtime objects.

- :class:`MetricSpec` (:mod:`.metric`): a shape or mesh, radii (given or random), stretch, rotation ->
  :class:`~starvoronoi.Metric` (one per site when random);
- :class:`CellSpec` and :class:`MeshSpec` (:mod:`.cell`): a periodic cell's sites, metrics, size and shell
  meshing -> :class:`~starvoronoi.UnitCell` and its shell;
- :class:`MaterialSpec` (:mod:`.material`) -> :class:`~starvoronoi.mechanics.Material`;
- :class:`LayoutSpec` and :class:`FieldSpec` (:mod:`.grading`): sites in a part and the metric field of a graded
  infill;
- :mod:`.payload`: the job kinds' readers of these from JSON values; :func:`json_schema` (:mod:`.schema`): the
  JSON schema of the job payloads, shipped to the Blender add-on.

Every bad value is a one-line ``ValueError`` starting with its key path in the file's or payload's words
(``cell.metric[1].radii[3]: must be positive, got -1.0``); the checks are those of :mod:`starvoronoi._checks`.
The layer sits above geometry, diagram, periodic and mechanics (it builds their objects; none of them imports
it) and below design, grading, catalog, jobs, commands and the add-on.
"""

from .cell import CELL_KEYS, LATTICES, MAX_TRIANGLES, REFINED_TRIANGLES_PER_AREA, CellSpec, MeshSpec, check_refined_size
from .material import MaterialSpec
from .metric import METRIC_SHAPES, RENAMED_METRIC_KEYS, MetricSpec
from .payload import (built_metrics, cell_from_spec, cell_sites, flag, material_from_spec, metric_from_spec,
                      metrics_from_spec, number, shell_from_spec, take, vector)
from .schema import json_schema
from .toml import read_toml

__all__ = ["CELL_KEYS", "LATTICES", "MAX_TRIANGLES", "METRIC_SHAPES", "REFINED_TRIANGLES_PER_AREA",
           "RENAMED_METRIC_KEYS", "CellSpec", "built_metrics", "MaterialSpec", "MeshSpec", "MetricSpec", "cell_from_spec", "cell_sites",
           "check_refined_size", "flag", "json_schema", "material_from_spec", "metric_from_spec", "metrics_from_spec", "number",
           "read_toml", "shell_from_spec", "take", "vector"]
