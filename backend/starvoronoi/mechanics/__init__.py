"""Shell mechanics and periodic homogenization (paper §3.3–3.5, math.md §6).

A :class:`PeriodicShell` (or any object with its five attributes) and a
:class:`Material` make a :class:`Homogenization`, whose stretch tests, stiffness
profiles, stress–strain curves, elasticity tensor and sensitivities are its methods.
A cell solid (a thickened cell) and a :class:`Material` make a :class:`SolidHomogenization`,
the volumetric finite-element check of the shell model.
"""

from starvoronoi.mechanics.directions import sphere_directions, spherical_direction
from starvoronoi.mechanics.homogenization import Homogenization
from starvoronoi.mechanics.frame import FrameHomogenization, PeriodicFrame
from starvoronoi.mechanics.hybrid import HybridHomogenization
from starvoronoi.mechanics.material import Material
from starvoronoi.mechanics.shell_cell import PeriodicShell
from starvoronoi.mechanics.solid_fe import SolidHomogenization
from starvoronoi.mechanics.solvers import NewtonOptions
from starvoronoi.mechanics.stretch_results import (StiffnessProfile, StressStrainCurve, StretchResult,
                                                  StretchSensitivities)

__all__ = [
    "FrameHomogenization",
    "Homogenization",
    "HybridHomogenization",
    "Material",
    "NewtonOptions",
    "PeriodicFrame",
    "PeriodicShell",
    "SolidHomogenization",
    "StiffnessProfile",
    "StressStrainCurve",
    "StretchResult",
    "StretchSensitivities",
    "sphere_directions",
    "spherical_direction",
]
