"""Design parameters of metrics and their derivative: each site's metric as a base shape with per-vertex
radii, rotated by Euler angles (``base.with_radii(radii).rotated(euler)``), and the Jacobian of its vertex
coordinates with respect to the angles and radii.

The chain rule's metric factor: the diagram (``diagram.jacobian.parameter_jacobian``) and the periodic
shell multiply their derivative w.r.t. metric vertices by :func:`metric_parameter_jacobian`.
"""

import numpy as np
import scipy.sparse as sp

from starvoronoi.geometry.metric import Metric, euler_matrix, euler_matrix_derivative


def design_arguments(base_metrics, euler, radii, n_sites):
    """Validated design parameters: ``(base (list of n Metric), euler (n, 3) float, radii (list of n arrays))``.

    One base metric is repeated for every site; ``radii=None`` keeps the base radii. Raises ``ValueError``
    naming the wrong count or shape (used by :func:`design_metrics` and the periodic shell's
    ``parameter_jacobian``).
    """
    if isinstance(base_metrics, Metric):
        base = [base_metrics] * n_sites
    else:
        base = list(base_metrics)
        if len(base) != n_sites:
            raise ValueError(f"got {len(base)} base metrics for {n_sites} sites: give one, or one per site")
    euler = np.asarray(euler, dtype=float)
    if euler.shape != (n_sites, 3) or not np.all(np.isfinite(euler)):
        raise ValueError(f"euler must be a finite ({n_sites}, 3) array of angles in radians, got {euler.shape}")
    if radii is None:
        radii = [m.radii for m in base]
    else:
        radii = [np.asarray(r, dtype=float) for r in radii]
        if len(radii) != n_sites:
            raise ValueError(f"got radii for {len(radii)} sites, expected {n_sites}")
        for i, (m, r) in enumerate(zip(base, radii)):
            if r.shape != (len(m.vertices),):
                raise ValueError(f"radii[{i}] must have shape ({len(m.vertices)},), got {r.shape}")
    return base, euler, radii


def design_metrics(base_metrics, euler, radii=None):
    """The per-site metrics of design parameters: ``base_i.with_radii(radii_i).rotated(euler_i)``.

    Parameters
    ----------
    base_metrics : Metric or sequence of n Metric
        Each site's base shape (only its vertex directions and faces are used).
    euler : (n, 3) array_like
        Per-site extrinsic x-y-z Euler angles in radians (``Metric.rotated``).
    radii : sequence of n (V_i,) arrays, or None
        Per-site vertex radii (``Metric.with_radii``); None keeps the base radii.

    Returns
    -------
    list of n Metric

    Notes
    -----
    Setting radii and rotating commute exactly (vertex ``k`` becomes ``radii_k R u_k`` with ``u_k`` the base
    direction either way), so ``base.rotated(e).with_radii(r)`` is the same metric.
    """
    base, euler, radii = design_arguments(base_metrics, euler, radii, len(np.asarray(euler)))
    return [m.with_radii(r).rotated(e) for m, e, r in zip(base, euler, radii)]


def metric_parameter_jacobian(base_metrics, euler, radii=None):
    """Sparse ``(sum_i 3 V_i, 3 n + sum_i V_i)``: derivative of every site's metric vertex coordinates
    (``jacobian()``'s metric columns) w.r.t. the Euler angles (``3 n``: site 0's alpha, beta, gamma, then
    site 1's, ...) and then the radii (``sum_i V_i``: site 0's ``V_0`` radii, then site 1's, ...), for the
    metrics of :func:`design_metrics`."""
    n = len(np.asarray(euler))
    base, euler, radii = design_arguments(base_metrics, euler, radii, n)
    counts = np.array([len(m.vertices) for m in base])
    offset = np.concatenate([[0], np.cumsum(counts)])
    rows, cols, vals = [], [], []
    for i, (m, e, r) in enumerate(zip(base, euler, radii)):
        u = m.directions
        rot = euler_matrix(e)
        drot = euler_matrix_derivative(e)
        row = 3 * (offset[i] + np.arange(len(u)))[:, None] + np.arange(3)  # (V, 3)
        # d V_k / d euler_j = dR_j (r_k u_k)
        dv_de = np.einsum("jab,kb->kaj", drot, r[:, None] * u)  # (V, 3 coords, 3 angles)
        rows.append(np.repeat(row[:, :, None], 3, axis=2).ravel())
        cols.append(np.broadcast_to(3 * i + np.arange(3), dv_de.shape).ravel())
        vals.append(dv_de.ravel())
        # d V_k / d r_k = R u_k
        rows.append(row.ravel())
        cols.append(np.repeat(3 * n + offset[i] + np.arange(len(u)), 3))
        vals.append((u @ rot.T).ravel())
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(3 * offset[-1], 3 * n + offset[-1]))
