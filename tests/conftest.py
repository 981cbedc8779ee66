"""Shared fixtures and Hypothesis settings for the test suite."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# Numba compilation makes first calls slow, so no per-example deadline. By default every run draws the
# same derandomized examples, so that a failure reproduces on any machine; SV_HYPOTHESIS=explore draws
# new random examples (and replays the failures Hypothesis has saved locally).
settings.register_profile("explore", deadline=None, max_examples=40)
settings.register_profile(
    "ci", deadline=None, max_examples=40, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("explore" if os.environ.get("SV_HYPOTHESIS") == "explore" else "ci")

LIBRARY_SHAPES = {
    "tetrahedron": (4, 4),
    "octahedron": (6, 8),
    "cube": (8, 12),
    "icosahedron": (12, 20),
    "subdivided_octahedron": (18, 32),
}
"""Name of each library metric and its (vertex, face) counts."""


@pytest.fixture
def rng():
    """A seeded random generator, fresh for each test."""
    return np.random.default_rng(20240611)


@pytest.fixture(params=sorted(LIBRARY_SHAPES))
def library_shape(request):
    """Name of a library metric classmethod of ``Metric``."""
    return request.param
