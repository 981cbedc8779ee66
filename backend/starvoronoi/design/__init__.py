"""Inverse design of periodic metamaterial cells (paper §3.5, §4).

    from starvoronoi.design import load_config, run_optimization
    from starvoronoi.progress import PrintedLines

    config = load_config("sample_files/design/table2_isotropic.toml")     # validated, defaults filled in
    result = run_optimization(config, "out/iso", progress=PrintedLines())  # dict, also out/iso/result.json

Modules: :mod:`.parameters` (the design vector ``u``), :mod:`.measure` (design -> stretch tests with exact
design derivatives), :mod:`.objectives` (paper Eqs. 14-19, registry), :mod:`.density` (relative density
with its gradient, stiffness-per-weight terms and figures), :mod:`.optimize` (nlopt MMA alternating
with Levenberg-Marquardt), :mod:`.problem`, :mod:`.settings` (TOML configurations, :class:`DesignSettings`), :mod:`.run` (jobs: checkpoint, resume,
result files), :mod:`.plots`.
"""

from starvoronoi.design.settings import DesignSettings, build, load_config, validate_config
from starvoronoi.design.measure import Curve, EvaluationError, HybridSettings, MeshSettings, StrutSettings, measure
from starvoronoi.design.objectives import OBJECTIVES, Objective, Residuals, register_objective
from starvoronoi.design.optimize import OptimizerSettings, OptimizerState, optimize
from starvoronoi.design.parameters import Design, DesignSpace, initial_design
from starvoronoi.design.problem import DesignProblem
from starvoronoi.design.run import run_optimization

__all__ = [
    "OBJECTIVES",
    "Curve",
    "Design",
    "DesignSettings",
    "DesignProblem",
    "DesignSpace",
    "EvaluationError",
    "HybridSettings",
    "MeshSettings",
    "StrutSettings",
    "Objective",
    "OptimizerSettings",
    "OptimizerState",
    "Residuals",
    "build",
    "initial_design",
    "load_config",
    "measure",
    "optimize",
    "register_objective",
    "run_optimization",
    "validate_config",
]
