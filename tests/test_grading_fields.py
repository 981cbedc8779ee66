"""Metric fields (paper Eq. 20): exact at range ends, vertex-wise linear in between, blends checked."""

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi import grading

EQ20_RANGES = [[-np.inf, -4.0], [-0.5, 0.5], [4.0, np.inf]]


def perturbed_icosahedra(seed=2):
    """The paper's M1 (regular icosahedron) and two icosahedra with radii x random factors in [0.4, 1.6]."""
    m1 = sv.Metric.icosahedron()
    rng = np.random.default_rng(seed)
    return [m1] + [m1.with_radii(m1.radii * rng.uniform(0.4, 1.6, 12)) for _ in range(2)]


def points_along_x(xs):
    xs = np.asarray(xs, dtype=float)
    return np.column_stack([xs, np.full_like(xs, 0.3), np.full_like(xs, -0.2)])


def test_range_ends_and_interiors_are_exactly_the_metrics():
    metrics = perturbed_icosahedra()
    field = grading.AxisRanges(metrics, EQ20_RANGES, axis="x")
    xs = [-100.0, -7.0, -4.0, -0.5, 0.0, 0.5, 4.0, 5.5, 1e6]
    expected = [0, 0, 0, 1, 1, 1, 2, 2, 2]
    got = field.metrics_at(points_along_x(xs))
    for x, k, m in zip(xs, expected, got):
        assert m is metrics[k], f"x = {x} should give M{k + 1} itself"
        np.testing.assert_array_equal(m.vertices, metrics[k].vertices)


def test_between_ranges_the_vertices_are_piecewise_linear_in_x():
    metrics = perturbed_icosahedra(seed=5)
    field = grading.AxisRanges(metrics, EQ20_RANGES, axis="x")
    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.uniform(-6, 6, 40), [-3.999, -0.501, 0.501, 3.999]])
    got = field.metrics_at(points_along_x(xs))
    # Independent: np.interp of every vertex coordinate over the knots of Eq. 20 (clamped outside).
    knots = [-4.0, -0.5, 0.5, 4.0]
    stacked = np.stack([m.vertices for m in metrics])  # (3, V, 3)
    values = stacked[[0, 1, 1, 2]]  # value of each vertex coordinate at each knot
    for x, m in zip(xs, got):
        expected = np.array([[np.interp(x, knots, values[:, v, c]) for c in range(3)]
                             for v in range(stacked.shape[1])])
        np.testing.assert_allclose(m.vertices, expected, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(m.faces, metrics[0].faces)


def test_axis_may_be_any_direction_and_sites_with_equal_weights_share_one_metric():
    metrics = perturbed_icosahedra()[:2]
    direction = np.array([1.0, 2.0, -2.0])
    field = grading.AxisRanges(metrics, [[-np.inf, 0.0], [1.0, np.inf]], axis=direction)
    unit = direction / 3.0
    # Two points with the same coordinate 0.25 along the axis, one at 0 (M1) and one at 2 (M2).
    offset = np.array([2.0, -1.0, 0.0])  # orthogonal to the axis
    points = np.array([0.25 * unit, 0.25 * unit + offset, 0.0 * unit, 2.0 * unit])
    got = field.metrics_at(points)
    assert got[0] is got[1]
    np.testing.assert_allclose(got[0].vertices, 0.75 * metrics[0].vertices + 0.25 * metrics[1].vertices,
                               atol=1e-14)
    assert got[2] is metrics[0] and got[3] is metrics[1]


def test_a_blend_that_is_not_star_shaped_names_the_site_and_position():
    m = sv.Metric.icosahedron()
    turned = m.rotated([0.0, 0.0, np.pi])  # (x, y, z) -> (-x, -y, z): the midpoint flattens onto the z axis
    field = grading.AxisRanges([m, turned], [[-np.inf, 0.0], [1.0, np.inf]])
    points = points_along_x([-1.0, 0.5, 2.0])
    with pytest.raises(ValueError, match=r"site 1 at \[0\.5, 0\.3, -0\.2\].*star-shaped"):
        field.metrics_at(points)
    # The same metrics are fine where no blend is needed.
    assert field.metrics_at(points_along_x([-1.0, 2.0])) == [m, turned]


def test_blends_of_a_metric_and_its_rotation_fail_only_where_a_face_folds():
    """A small rotation keeps every blend star-shaped; the check is not a blanket refusal."""
    m = sv.Metric.icosahedron()
    field = grading.AxisRanges([m, m.rotated([0.1, 0.2, 0.0])], [[-np.inf, 0.0], [1.0, np.inf]])
    blends = field.metrics_at(points_along_x(np.linspace(0, 1, 11)))
    assert len({id(b) for b in blends}) == 11


def test_control_points_are_exact_at_the_controls_and_shepard_weighted_elsewhere():
    metrics = perturbed_icosahedra(seed=9)
    controls = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 1.0]])
    field = grading.ControlPoints(controls, metrics, power=2.0)
    got = field.metrics_at(controls)
    assert all(g is m for g, m in zip(got, metrics))
    point = np.array([[0.4, 0.7, 0.1]])
    inverse = np.array([1.0 / np.sum((point[0] - c) ** 2) for c in controls])
    weights = inverse / inverse.sum()
    expected = sum(w * m.vertices for w, m in zip(weights, metrics))
    np.testing.assert_allclose(field.metrics_at(point)[0].vertices, expected, atol=1e-14)


def test_control_planes_are_exact_on_the_planes_and_weighted_by_plane_distance():
    metrics = perturbed_icosahedra(seed=4)[:2]
    field = grading.ControlPlanes([[0.0, 0.0, 0.0], [0.0, 0.0, 3.0]], [[0, 0, 2.0], [0, 0, -1.0]], metrics,
                                  power=1.0)
    on_planes = np.array([[5.0, -2.0, 0.0], [0.3, 0.1, 3.0]])
    got = field.metrics_at(on_planes)
    assert got[0] is metrics[0] and got[1] is metrics[1]
    # power 1 between two parallel planes: linear in the height, 1/3 of the way up.
    between = field.metrics_at(np.array([[7.0, 1.0, 1.0]]))[0]
    np.testing.assert_allclose(between.vertices, 2 / 3 * metrics[0].vertices + 1 / 3 * metrics[1].vertices,
                               atol=1e-14)


def test_shepard_weights_rows_sum_to_one_and_survive_extreme_distances():
    distances = np.array([[1e-200, 1.0, 2.0], [1e200, 1e201, 3e200], [0.0, 0.0, 1.0], [2.0, 1.0, 0.0]])
    weights = grading.shepard_weights(distances, 2.0)
    assert np.all(np.isfinite(weights))
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    np.testing.assert_array_equal(weights[2], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(weights[3], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(weights[1], np.array([1.0, 0.01, 1 / 9]) / (1 + 0.01 + 1 / 9))


def test_callable_field_shares_equal_results_and_reports_bad_returns():
    base = sv.Metric.octahedron()

    def by_height(p):
        return base.with_radii(np.full(6, 1.0 if p[2] < 0.5 else 2.0))

    field = grading.CallableField(by_height)
    got = field.metrics_at(np.array([[0, 0, 0.1], [1, 0, 0.2], [0, 0, 0.9]]))
    assert got[0] is got[1] and got[0] is not got[2]
    np.testing.assert_allclose(got[2].radii, 2.0)
    with pytest.raises(ValueError, match=r"returned a str for site 0 at \[0\.0, 0\.0, 0\.0\]"):
        grading.CallableField(lambda p: "icosahedron").metrics_at(np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"failed for site 1 at \[1\.0, 0\.0, 0\.0\].*radii"):
        grading.CallableField(lambda p: base.with_radii(np.full(6, 1.0 - p[0]))).metrics_at(
            np.array([[0.0, 0, 0], [1.0, 0, 0]]))


@pytest.mark.parametrize(
    "metrics, ranges, message",
    [
        ("two", [[-np.inf, 0.0], [0.0, np.inf]], "increasing and disjoint"),
        ("two", [[-np.inf, 1.0], [0.5, np.inf]], "increasing and disjoint"),
        ("two", [[-np.inf, 0.0], [2.0, 1.0]], "lo 2.0 > hi 1.0"),
        ("two", [[-np.inf, np.inf], [2.0, 3.0]], "only the first lo may be -inf"),
        ("two", [[-np.inf, 0.0]], "shape"),
        ("mixed", [[-np.inf, 0.0], [1.0, np.inf]], "same connectivity"),
    ],
)
def test_bad_ranges_and_connectivity_raise(metrics, ranges, message):
    chosen = {"two": [sv.Metric.icosahedron(), sv.Metric.icosahedron()],
              "mixed": [sv.Metric.icosahedron(), sv.Metric.octahedron()]}[metrics]
    with pytest.raises(ValueError, match=message):
        grading.AxisRanges(chosen, ranges)


def test_bad_axis_and_controls_raise():
    m = sv.Metric.cube()
    with pytest.raises(ValueError, match="axis"):
        grading.AxisRanges([m], [[-np.inf, np.inf]], axis="w")
    with pytest.raises(ValueError, match="axis"):
        grading.AxisRanges([m], [[-np.inf, np.inf]], axis=[0, 0, 0])
    with pytest.raises(ValueError, match="control points"):
        grading.ControlPoints([[0, 0, 0]], [m, m])
    with pytest.raises(ValueError, match="plane normal 1 is zero"):
        grading.ControlPlanes([[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [0, 0, 0]], [m, m])
    with pytest.raises(ValueError, match="power"):
        grading.ControlPoints([[0, 0, 0]], [m], power=0)
    with pytest.raises(ValueError, match="not a starvoronoi.Metric"):
        grading.ControlPoints([[0, 0, 0]], ["cube"])
