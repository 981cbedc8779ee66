"""The bounded diagram: construction (cell kernels), assembly and the ``Diagram`` result."""

from .bounded import VERTEX_TYPES, Diagram, voronoi
from .defects import DiagramDefectWarning, snap_sites

__all__ = ["VERTEX_TYPES", "Diagram", "DiagramDefectWarning", "snap_sites", "voronoi"]
