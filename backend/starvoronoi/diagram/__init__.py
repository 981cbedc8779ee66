"""The bounded diagram: construction (cell kernels), assembly and the ``Diagram`` result."""

from .bounded import voronoi
from .defects import DiagramDefectError, DiagramDefectWarning, snap_sites
from .result import Diagram
from .vertices import VERTEX_TYPES

__all__ = ["VERTEX_TYPES", "Diagram", "DiagramDefectError", "DiagramDefectWarning", "snap_sites", "voronoi"]
