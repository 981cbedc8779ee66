"""Geometric inputs of a diagram: metric polyhedra and domains."""

from starvoronoi.geometry.domain import Box, Domain
from starvoronoi.geometry.metric import Metric, euler_matrix, euler_matrix_derivative
