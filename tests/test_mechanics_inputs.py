"""Bad directions, strains and material values raise ValueError naming the parameter, at every mechanics entry point."""

import numpy as np
import pytest

from starvoronoi.mechanics import Homogenization, Material
from starvoronoi.mechanics.gauge import gauge_basis
from starvoronoi.mechanics.meshes import cubic_foam

STRAIN_MESSAGE = "strain must be a finite number > -1, got "


@pytest.fixture(scope="module")
def sim():
    return Homogenization(cubic_foam(0.01, 2))


BAD_STRAINS = [(-2.0, "-2.0"), (-1.0, "-1.0"), (np.nan, "nan"), (np.inf, "inf"), ("0.01", "'0.01'"),
               (None, "None"), (0.01 + 0j, r"\(0.01\+0j\)"), (True, "True"), (np.array([0.01, 0.02]), r"array\(")]


@pytest.mark.parametrize("strain, shown", BAD_STRAINS)
def test_every_strain_entry_point_rejects_a_bad_strain(sim, strain, shown):
    for call in (lambda: sim.stretch([1, 0, 0], strain),
                 lambda: sim.stiffness_profile([[1, 0, 0]], strain),
                 lambda: sim.stiffness_profile([[1, 0, 0]], strain, linear=True)):
        with pytest.raises(ValueError, match=STRAIN_MESSAGE + shown):
            call()


@pytest.mark.parametrize("strains, message", [
    ([[0.0, 0.1]], r"strains must be a non-empty 1-D sequence .*, got \[\[0.0, 0.1\]\]"),
    ([], r"strains must be a non-empty 1-D sequence .*, got \[\]"),
    (["0", "0.1"], r"strains must be a non-empty 1-D sequence .*, got \['0', '0.1'\]"),
    ([0.0, -1.5], r"strains\[1\] must be a finite number > -1, got -1.5"),
    ([0.0, np.nan], r"strains\[1\] must be a finite number > -1, got nan"),
    ([0.0, 0.1, 0.05], r"strains must be strictly monotonic, got \[0.0, 0.1, 0.05\]"),
])
def test_stress_strain_rejects_bad_strains(sim, strains, message):
    with pytest.raises(ValueError, match=message):
        sim.stress_strain([1, 0, 0], strains)


@pytest.mark.parametrize("direction, shown", [([0, 0, 0], r"\[0, 0, 0\]"), ([np.nan, 0, 0], r"\[nan, 0, 0\]"),
                                              ([np.inf, 0, 0], r"\[inf, 0, 0\]"), ([1, 0], r"\[1, 0\]"),
                                              ("x", "'x'"), ([1j, 0, 0], r"\[1j, 0, 0\]")])
def test_every_direction_entry_point_rejects_a_bad_direction(sim, direction, shown):
    one = "must be a nonzero finite 3-vector"
    for call, name in ((lambda: sim.stretch(direction, 0.01), "direction"),
                       (lambda: sim.stress_strain(direction, [0.01]), "direction"),
                       (lambda: gauge_basis(direction), "direction"),
                       (lambda: sim.youngs_modulus(direction), "directions")):
        with pytest.raises(ValueError, match=rf"{name} {one}.*, got {shown}"):
            call()


@pytest.mark.parametrize("linear", [True, False])
def test_profiles_name_the_bad_row_as_given(sim, linear):
    for rows, shown in (([[1, 0, 0], [0, 0, 0]], r"\[0, 0, 0\]"),
                        (np.array([[1, 0, 0], [np.nan, 0, 0]]), r"\[nan, 0.0, 0.0\]")):
        with pytest.raises(ValueError, match=rf"directions\[1\] must be a nonzero finite 3-vector, got {shown}$"):
            sim.stiffness_profile(rows, 0.01, linear=linear)
    with pytest.raises(ValueError, match=r"directions must be .* non-empty \(n, 3\) array of them, got"):
        sim.stiffness_profile(np.zeros((0, 3)), 0.01, linear=linear)
    with pytest.raises(ValueError, match=r"directions must be .* non-empty \(n, 3\) array of them, got"):
        sim.stiffness_profile([1, 0, 0, 0, 1, 0], 0.01, linear=linear)  # not silently two directions


def test_youngs_modulus_rejects_a_bad_row(sim):
    with pytest.raises(ValueError, match=r"directions\[2\] must be a nonzero finite 3-vector, got \[0, 0, 0\]"):
        sim.youngs_modulus([[1, 0, 0], [0, 1, 0], [0, 0, 0]])


def test_huge_and_tiny_directions_are_normalized(sim):
    expected = sim.youngs_modulus([1, 1, 0])
    assert sim.youngs_modulus([1e300, 1e300, 0]) == pytest.approx(expected, rel=1e-14)
    assert sim.youngs_modulus([[1e-300, 1e-300, 0], [5e-324, 5e-324, 0]]) == pytest.approx([expected] * 2, rel=1e-14)
    np.testing.assert_allclose(gauge_basis([1e-300, 0, 0]), np.eye(3))
    huge = sim.stretch([1e300, 1e300, 0], 0.01)
    np.testing.assert_allclose(huge.direction, [2**-0.5, 2**-0.5, 0], rtol=1e-15)
    assert huge.energy == pytest.approx(sim.stretch([1, 1, 0], 0.01).energy, rel=1e-12)
    np.testing.assert_allclose(sim.stretch([1e-300, 0, 0], 0.01).direction, [1, 0, 0])


def test_linear_profile_accepts_what_stretch_accepts(sim):
    # A single (3,) direction stays one direction; a compressive strain above -1 is allowed.
    profile = sim.stiffness_profile([2, 0, 0], -0.5, linear=True)
    assert profile.directions.shape == (1, 3) and profile.strain == -0.5
    assert profile.energy[0] == pytest.approx(0.5 * sim.volume * sim.youngs_modulus([1, 0, 0]) * 0.25)


def test_other_parameters_name_themselves(sim):
    with pytest.raises(ValueError, match="penalty must be positive, got '1'"):
        sim.stretch([1, 0, 0], 0.01, constraint="penalty", penalty="1")
    with pytest.raises(ValueError, match=r"initial must be a \(\d+,\) array, got 'x'"):
        sim.stretch([1, 0, 0], 0.01, initial="x")
    result = sim.stretch([1, 0, 0], 0.01)
    with pytest.raises(ValueError, match=r"u must be a nonzero finite 3-vector, got \[0, 0, 0\]"):
        result.strain_along([0, 0, 0])


@pytest.mark.parametrize("value, shown", [("1e9", "'1e9'"), (1e9 + 0j, r"\(1000000000\+0j\)"), (None, "None"),
                                          ([1e9], r"\[1000000000.0\]"), (True, "True"), (np.nan, "nan")])
def test_material_rejects_values_that_are_not_finite_numbers(value, shown):
    for name in ("youngs_modulus", "poisson_ratio", "thickness"):
        with pytest.raises(ValueError, match=f"{name} must be a finite number, got {shown}"):
            Material(**{name: value})
