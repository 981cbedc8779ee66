"""Metric fields: a metric polyhedron for every position (paper §4.4, Eq. 20; math.md §8).

A field maps points to metrics. The interpolating fields blend ``K`` metrics of the same connectivity
(identical ``faces``) **vertex by vertex**: at a point with weights ``w`` (``w_k >= 0``, ``sum w = 1``)
the metric has vertices ``sum_k w_k V_k`` and the common faces. Where one weight is 1 the field returns
that metric object itself, so a range end gives ``M_k`` exactly. A blend of star-shaped metrics need
not be star-shaped (e.g. a metric and a rotated copy of it); such a blend raises ``ValueError`` naming
the site and its position.

- :class:`AxisRanges` — the paper's Eq. 20: metric ``M_k`` on the closed range ``[lo_k, hi_k]`` of a
  coordinate, linear in the coordinate between consecutive ranges, ``M_1`` before the first range and
  ``M_K`` after the last.
- :class:`ControlPoints`, :class:`ControlPlanes` — metrics attached to points or planes, blended by
  inverse-distance (Shepard) weights ``w_k ∝ 1 / dist_k^power``: exactly ``M_k`` on its point/plane,
  a smooth blend dominated by the nearest control elsewhere.
- :class:`CallableField` — any Python function ``point -> Metric``.

Every field has ``metrics_at(points) -> list of Metric``; sites given the same weights share one
``Metric`` object (the diagram then builds that metric's tables once).
"""

import numpy as np

from starvoronoi.geometry.metric import Metric

AXES = {"x": 0, "y": 1, "z": 2}


def _points(points):
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise ValueError(f"points must be a finite (n, 3) array, got shape {points.shape}")
    return points


def _same_connectivity(metrics):
    """The metrics as a list, checked to be ``Metric`` objects sharing one face array."""
    metrics = list(metrics)
    if not metrics:
        raise ValueError("a metric field needs at least one metric")
    for k, m in enumerate(metrics):
        if not isinstance(m, Metric):
            raise ValueError(f"metrics[{k}] is a {type(m).__name__}, not a starvoronoi.Metric")
        if not np.array_equal(m.faces, metrics[0].faces):
            raise ValueError(
                f"metrics[{k}] has other faces than metrics[0]: vertex-by-vertex interpolation needs metrics "
                "of the same connectivity (same vertex count and face array)"
            )
    return metrics


def blend_metrics(metrics, weights, points):
    """One metric per point: the vertex-by-vertex blend of ``metrics`` with each point's weights.

    Parameters
    ----------
    metrics : sequence of K Metric
        Same connectivity (identical faces).
    weights : (n, K) array_like
        Non-negative, each row summing to 1.
    points : (n, 3) array_like
        The points the weights belong to (for error messages).

    Returns
    -------
    list of n Metric
        ``metrics[k]`` itself where row ``i`` is the unit vector ``e_k``; points with identical weight
        rows share one object.

    Raises
    ------
    ValueError
        Different connectivity, bad weights, or a blend that is not star-shaped (the message names the
        first such point's index, position and weights, and the reason).
    """
    metrics = _same_connectivity(metrics)
    points = _points(points)
    weights = np.asarray(weights, dtype=np.float64)
    if weights.shape != (len(points), len(metrics)):
        raise ValueError(f"weights must have shape ({len(points)}, {len(metrics)}), got {weights.shape}")
    if not np.all(np.isfinite(weights) & (weights >= 0)) or not np.allclose(weights.sum(axis=1), 1.0):
        raise ValueError("weights must be non-negative and sum to 1 for every point")
    stacked = np.stack([m.vertices for m in metrics])  # (K, V, 3)
    rows, row_of_point = np.unique(weights, axis=0, return_inverse=True)
    row_of_point = row_of_point.ravel()
    blended = []
    for r, w in enumerate(rows):
        one = np.flatnonzero(w == 1.0)
        if one.size:
            blended.append(metrics[int(one[0])])
            continue
        try:
            blended.append(Metric(np.einsum("k,kvc->vc", w, stacked), metrics[0].faces))
        except ValueError as error:
            i = int(np.flatnonzero(row_of_point == r)[0])
            raise ValueError(
                f"the metric blended for site {i} at {points[i].tolist()} (weights {np.round(w, 6).tolist()}) "
                f"is not a valid star-shaped metric: {error}"
            ) from None
    return [blended[r] for r in row_of_point]


def axis_direction(axis):
    """Unit vector of ``axis``: ``"x"``, ``"y"``, ``"z"`` or a 3-vector."""
    if isinstance(axis, str):
        if axis not in AXES:
            raise ValueError(f"axis must be 'x', 'y', 'z' or a 3-vector, got {axis!r}")
        return np.eye(3)[AXES[axis]]
    direction = np.array(axis, dtype=np.float64)
    if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.linalg.norm(direction) > 0:
        raise ValueError(f"axis must be 'x', 'y', 'z' or a non-zero 3-vector, got {axis!r}")
    return direction / np.linalg.norm(direction)


class AxisRanges:
    """Eq. 20: metric ``M_k`` on the range ``[lo_k, hi_k]`` of a coordinate, linear in between.

    Parameters
    ----------
    metrics : sequence of K Metric
        ``M_1 .. M_K``, same connectivity.
    ranges : (K, 2) array_like
        ``[lo_k, hi_k]`` in length units, ``lo_k <= hi_k < lo_{k+1}``; the first ``lo`` may be ``-inf``
        and the last ``hi`` ``+inf``. The paper's Fig. 1: ``[[-inf, -4], [-0.5, 0.5], [4, inf]]``.
    axis : {"x", "y", "z"} or (3,) array_like
        The coordinate is ``s = p . u`` for the unit vector ``u`` of this axis.

    Notes
    -----
    For ``hi_k < s < lo_{k+1}`` the metric is ``(1 - t) M_k + t M_{k+1}`` with
    ``t = (s - hi_k) / (lo_{k+1} - hi_k)``; for ``s`` below ``lo_1`` it is ``M_1``, above ``hi_K``
    ``M_K``.
    """

    def __init__(self, metrics, ranges, axis="x"):
        self.metrics = _same_connectivity(metrics)
        self.ranges = ranges_array(ranges, len(self.metrics))
        self.direction = axis_direction(axis)

    def coordinate(self, points):
        """``(n,)`` coordinate ``p . u`` of each point along the axis."""
        return _points(points) @ self.direction

    def weights(self, points):
        """``(n, K)`` interpolation weights of the points (class notes)."""
        return range_weights(self.coordinate(points), self.ranges)

    def metrics_at(self, points):
        """One :class:`Metric` per point (:func:`blend_metrics`)."""
        return blend_metrics(self.metrics, self.weights(points), points)


def ranges_array(ranges, count):
    """``ranges`` of :class:`AxisRanges` as a checked ``(count, 2)`` float array."""
    ranges = np.array(ranges, dtype=np.float64)
    if ranges.shape != (count, 2):
        raise ValueError(f"ranges must have shape ({count}, 2): one [lo, hi] per metric, got {ranges.shape}")
    if np.any(np.isnan(ranges)) or np.any(np.isinf(ranges[1:, 0])) or np.any(np.isinf(ranges[:-1, 1])):
        raise ValueError("ranges must be numbers; only the first lo may be -inf and the last hi +inf")
    if np.any(ranges[:, 0] > ranges[:, 1]):
        k = int(np.flatnonzero(ranges[:, 0] > ranges[:, 1])[0])
        raise ValueError(f"range {k} has lo {ranges[k, 0]} > hi {ranges[k, 1]}")
    if np.any(ranges[1:, 0] <= ranges[:-1, 1]):
        k = int(np.flatnonzero(ranges[1:, 0] <= ranges[:-1, 1])[0])
        raise ValueError(f"range {k + 1} starts at {ranges[k + 1, 0]}, not after range {k} ends at "
                         f"{ranges[k, 1]}: ranges must be increasing and disjoint")
    return ranges


def range_weights(s, ranges):
    """``(n, K)`` weights of Eq. 20 (:class:`AxisRanges`) at the coordinates ``s (n,)`` for checked ``ranges``."""
    n, K = len(s), len(ranges)
    weights = np.zeros((n, K))
    # Segment index: the last range whose hi lies below s (so s is in range k or in the gap after it).
    k = np.clip(np.searchsorted(ranges[:, 1], s, side="left") - 1, -1, K - 1)
    in_range = np.zeros(n, dtype=bool)
    for j in range(K):
        member = (s >= ranges[j, 0]) & (s <= ranges[j, 1])
        weights[member, j] = 1.0
        in_range |= member
    before, after = ~in_range & (k < 0), ~in_range & (k == K - 1)
    weights[before, 0] = 1.0
    weights[after, K - 1] = 1.0
    gap = np.flatnonzero(~in_range & (k >= 0) & (k < K - 1))
    lo_end, hi_start = ranges[k[gap], 1], ranges[k[gap] + 1, 0]
    t = (s[gap] - lo_end) / (hi_start - lo_end)
    weights[gap, k[gap]] = 1.0 - t
    weights[gap, k[gap] + 1] = t
    return weights


def shepard_weights(distances, power):
    """Inverse-distance weights ``w_k ∝ dist_k^-power``, rows summing to 1; exactly ``e_k`` at ``dist_k = 0``.

    Parameters
    ----------
    distances : (n, K) float array
        Non-negative distances of each point to each control.
    power : float
        Positive exponent (2: the classic Shepard interpolation).

    Returns
    -------
    (n, K) float array
    """
    distances = np.asarray(distances, dtype=np.float64)
    weights = np.zeros_like(distances)
    on_control = distances == 0.0
    touching = on_control.any(axis=1)
    # On a control (or several at once, e.g. crossing planes) the weight goes to the first one.
    weights[np.flatnonzero(touching), np.argmax(on_control[touching], axis=1)] = 1.0
    # Scale by the nearest distance before the power, so that tiny or huge distances do not overflow.
    free = distances[~touching]
    inverse = (free.min(axis=1, keepdims=True) / free) ** power
    weights[~touching] = inverse / inverse.sum(axis=1, keepdims=True)
    return weights


def _power(power):
    if isinstance(power, bool) or not np.isscalar(power) or not np.isfinite(power) or power <= 0:
        raise ValueError(f"power must be a positive number, got {power!r}")
    return float(power)


def _control_array(values, count, name):
    values = np.array(values, dtype=np.float64)
    if values.shape != (count, 3) or not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be a finite ({count}, 3) array, one row per metric, got {values.shape}")
    return values


class ControlPoints:
    """Metrics attached to control points, blended by inverse-distance weights (module notes).

    Parameters
    ----------
    points : (K, 3) array_like
        Control points, length units.
    metrics : sequence of K Metric
        Same connectivity; ``metrics[k]`` holds exactly at ``points[k]``.
    power : float
        Exponent of the Shepard weights ``w_k ∝ |p - c_k|^-power``.
    """

    def __init__(self, points, metrics, power=2.0):
        self.metrics = _same_connectivity(metrics)
        self.points = _control_array(points, len(self.metrics), "control points")
        self.power = _power(power)

    def weights(self, points):
        """``(n, K)`` weights of the points."""
        return point_weights(points, self.points, self.power)

    def metrics_at(self, points):
        """One :class:`Metric` per point (:func:`blend_metrics`)."""
        return blend_metrics(self.metrics, self.weights(points), points)


class ControlPlanes:
    """Metrics attached to planes, blended by inverse-distance weights of the distances to the planes.

    Parameters
    ----------
    points : (K, 3) array_like
        A point on each plane, length units.
    normals : (K, 3) array_like
        Each plane's normal (any non-zero length).
    metrics : sequence of K Metric
        Same connectivity; ``metrics[k]`` holds exactly on plane ``k``.
    power : float
        Exponent of the Shepard weights ``w_k ∝ |n_k . (p - c_k)|^-power`` (unit ``n_k``).

    Notes
    -----
    With two parallel planes and ``power = 1`` the weights are linear between them — Eq. 20 with two
    zero-width ranges — but beyond the planes the blend tends back towards equal weights instead of
    staying at the end metric; use :class:`AxisRanges` for the clamped behaviour.
    """

    def __init__(self, points, normals, metrics, power=2.0):
        self.metrics = _same_connectivity(metrics)
        self.points = _control_array(points, len(self.metrics), "plane points")
        self.normals = unit_normals(normals, len(self.metrics))
        self.power = _power(power)

    def weights(self, points):
        """``(n, K)`` weights of the points."""
        return plane_weights(points, self.points, self.normals, self.power)

    def metrics_at(self, points):
        """One :class:`Metric` per point (:func:`blend_metrics`)."""
        return blend_metrics(self.metrics, self.weights(points), points)


def point_weights(points, controls, power):
    """``(n, K)`` Shepard weights of the points for control points ``controls (K, 3)``."""
    points = _points(points)
    return shepard_weights(np.linalg.norm(points[:, None, :] - controls[None], axis=2), power)


def plane_weights(points, plane_points, normals, power):
    """``(n, K)`` Shepard weights of the points' distances to the planes through ``plane_points`` with unit
    ``normals``."""
    points = _points(points)
    return shepard_weights(np.abs(np.einsum("nkc,kc->nk", points[:, None, :] - plane_points[None], normals)), power)


def unit_normals(normals, count):
    """``count`` plane normals, checked and made unit."""
    normals = _control_array(normals, count, "plane normals")
    length = np.linalg.norm(normals, axis=1)
    if not np.all(length > 0):
        raise ValueError(f"plane normal {int(np.argmin(length))} is zero")
    return normals / length[:, None]


class CallableField:
    """A field given by any function ``f(point) -> Metric``.

    Parameters
    ----------
    function : callable
        Called once per point with a ``(3,)`` float array; must return a :class:`Metric` (its own
        validation checks star-shapedness). Results with identical vertices and faces are shared.
    """

    def __init__(self, function):
        if not callable(function):
            raise ValueError(f"function must be callable, got {type(function).__name__}")
        self.function = function

    def metrics_at(self, points):
        """One :class:`Metric` per point.

        Raises
        ------
        ValueError
            If the function raises ``ValueError`` or returns something that is not a ``Metric`` (naming
            the site and position).
        """
        points = _points(points)
        shared, result = {}, []
        for i, p in enumerate(points):
            try:
                metric = self.function(p.copy())
            except ValueError as error:
                raise ValueError(f"the metric field failed for site {i} at {p.tolist()}: {error}") from None
            if not isinstance(metric, Metric):
                raise ValueError(f"the metric field returned a {type(metric).__name__} for site {i} at "
                                 f"{p.tolist()}, not a starvoronoi.Metric")
            result.append(shared.setdefault(metric_key(metric), metric))
        return result


def metric_key(metric):
    """Bytes that identify a metric exactly (its vertex and face arrays)."""
    return metric.vertices.tobytes() + b"|" + metric.faces.tobytes()


def as_site_metrics(field, points):
    """One metric per point from a field, a single :class:`Metric` or a sequence of ``n`` metrics.

    Raises
    ------
    ValueError
        A sequence of the wrong length or an object that is none of these.
    """
    points = _points(points)
    if isinstance(field, Metric):
        return [field] * len(points)
    if hasattr(field, "metrics_at"):
        metrics = list(field.metrics_at(points))
    elif isinstance(field, (list, tuple)):
        metrics = list(field)
    else:
        raise ValueError(f"field must be a metric field, a Metric or a list of metrics, got {type(field).__name__}")
    if len(metrics) != len(points):
        raise ValueError(f"got {len(metrics)} metrics for {len(points)} sites")
    return metrics
