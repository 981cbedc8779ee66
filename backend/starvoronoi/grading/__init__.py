"""Graded metamaterials and infills of arbitrary parts (paper §4.4, Fig. 1; math.md §8).

    import starvoronoi as sv
    from starvoronoi import grading

    part = sv.Box([-6, -1, -1], [6, 1, 1])
    layout = grading.lattice_layout(part, "bcc", cell_size=0.5, origin=(0.25, 0.25, 0.25))
    m1 = sv.Metric.icosahedron()
    m2 = m1.with_radii(m1.radii * np.random.default_rng(1).uniform(0.4, 1.6, 12))
    field = grading.AxisRanges([m1, m2], [[-np.inf, -4], [4, np.inf]], axis="x")   # Eq. 20
    infill = grading.graded_infill(part, layout, field)            # bounded diagram + interface exclusion
    infill.save_cells("cells.obj"); infill.shell(skin=True).save("shell.stl")
    stiffness = grading.pointwise_stiffness(infill.distinct, grading.StiffnessSettings(lattice="bcc"))

    summary = grading.run_grading("sample_files/grading/fig1_beam.toml", "out/")   # the CLI's `grade`

Modules: :mod:`.layouts` (sites filling a part), :mod:`.fields` (metric fields), :mod:`.infill` (the
diagram, exclusion, shell), :mod:`.stiffness` (pointwise homogenized stiffness, plot), :mod:`.settings`
(TOML configuration), :mod:`.run` (the whole run), :mod:`.targets` (grading by target property from a catalog:
``[target]`` in a configuration).
"""

from .settings import build_metric, load_config
from .fields import AxisRanges, CallableField, ControlPlanes, ControlPoints, blend_metrics, shepard_weights
from .infill import (EXCLUSION_MODES, GradedInfill, ShellSurface, distinct_metrics, excluded_interfaces,
                     graded_infill)
from .layouts import LATTICE_BASES, SiteLayout, lattice_layout, random_layout
from .run import run_grading
from .stiffness import (CellStiffness, StiffnessCache, StiffnessSettings, cell_stiffness, plot_stiffness,
                        pointwise_stiffness)

__all__ = [
    "EXCLUSION_MODES",
    "LATTICE_BASES",
    "AxisRanges",
    "CallableField",
    "CellStiffness",
    "ControlPlanes",
    "ControlPoints",
    "GradedInfill",
    "ShellSurface",
    "SiteLayout",
    "StiffnessCache",
    "StiffnessSettings",
    "blend_metrics",
    "build_metric",
    "cell_stiffness",
    "distinct_metrics",
    "excluded_interfaces",
    "graded_infill",
    "lattice_layout",
    "load_config",
    "plot_stiffness",
    "pointwise_stiffness",
    "random_layout",
    "run_grading",
    "shepard_weights",
]
