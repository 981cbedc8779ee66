"""The bounded diagram: construction (cell kernels), assembly and the ``Diagram`` result."""

from .bounded import VERTEX_TYPES, Diagram, voronoi

__all__ = ["VERTEX_TYPES", "Diagram", "voronoi"]
