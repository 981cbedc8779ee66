"""Exact 3D Voronoi diagrams with star-shaped polyhedral metrics."""

__version__ = "0.1.0"

from starvoronoi._jit_cache import clear_stale_kernels

clear_stale_kernels()  # before any kernel module is imported

from starvoronoi.geometry.domain import Box, Domain
from starvoronoi.geometry.metric import Metric
from starvoronoi.diagram import VERTEX_TYPES, Diagram, DiagramDefectError, DiagramDefectWarning, snap_sites, voronoi
from starvoronoi.mechanics import FrameHomogenization, Homogenization, HybridHomogenization, Material, PeriodicShell, SolidHomogenization
from starvoronoi.periodic import ShellMesh, UnitCell
from starvoronoi.solid import Solid
