"""The degrees of freedom of a stretch test and their gauge (paper §3.4).

Degrees of freedom ``q = [y (nf, 3) raveled, t (6,)]``: the free vertex positions and
the deformation gradient, parametrized without its rotation as

    F = Q T Q^T,   T upper triangular,   t = (T11, T22, T33, T23, T13, T12),

for an orthonormal right-handed basis ``Q = [d, t1, t2]`` of the stretch direction
``d``. Every ``F`` is a rotation times exactly one such ``Q T Q^T`` (the QR
decomposition of ``F Q``), so this removes the rotation, and since ``F d = T11 d``
the strain constraint ``d^T F^T F d = (1 + eps)^2`` is simply ``T11 = 1 + eps``: it is
eliminated exactly. Reported ``F`` are in this gauge (the stretched fibre keeps its
direction); ``F^T F`` and every ``|F u|`` are gauge-free. One free vertex per connected
component stays at its rest position (translation). With ``Q = I``, ``t - (1,1,1,0,0,0)``
are the Voigt strains (xx, yy, zz, yz, xz, xy; engineering shear) to first order, and
the rest Hessian condensed onto ``t`` is ``V C``.
"""

import numpy as np

from starvoronoi.mechanics.directions import unit_vector
from starvoronoi.mechanics.tensors import VOIGT


def gauge_basis(direction):
    """Orthonormal right-handed ``Q (3, 3)`` with first column the unit ``direction``.

    The second column is the coordinate axis after the one ``direction`` is most aligned
    with, made orthogonal: ``x -> (x, y, z)``, ``y -> (y, z, x)``, ``z -> (z, x, y)``.
    """
    d = unit_vector(direction)
    helper = np.zeros(3)
    helper[(int(np.argmax(np.abs(d))) + 1) % 3] = 1.0
    t1 = helper - (helper @ d) * d
    t1 /= np.linalg.norm(t1)
    return np.column_stack([d, t1, np.cross(d, t1)])


def strain_parametrization(basis):
    """``pmat (9, 6)`` with ``F.ravel() = pmat @ t`` for ``F = Q T Q^T`` (see the module docstring)."""
    Q = np.asarray(basis, dtype=np.float64)
    return np.column_stack([np.outer(Q[:, i], Q[:, j]).ravel() for i, j in VOIGT])


def gauge_rotation(F, basis):
    """``(rotation, T)`` with ``F = rotation Q T Q^T``, ``T`` upper triangular with a positive diagonal
    (the QR decomposition of ``F Q``): ``rotation^T F`` is ``F`` in the gauge of ``basis = Q``."""
    Q2, T = np.linalg.qr(F @ basis)
    signs = np.where(np.diag(T) < 0, -1.0, 1.0)
    return (Q2 * signs) @ basis.T, signs[:, None] * T

