"""A strength proxy of a shell cell: the largest membrane stress in its walls per unit macroscopic stress, with
its exact design gradient (the ``strength`` objective, :mod:`.objectives`).

Stress field
------------
A unit uniaxial macroscopic stress along ``d`` (Voigt dyad ``b``) strains the homogenized cell by
``eps = C^-1 b``; its linear response is ``dq = M eps`` (``M = [W; I]``, the unit-strain modes of the
fluctuations ``W``), the equilibrium of ``H dq = [0; V b]`` (``H`` the rest Hessian, gauge vertices held).
The displacement of mesh vertex ``v`` is ``du_v = dy_(free v) + a dF s_v`` (``s_v`` its periodic shift).
Each triangle's in-plane strain is the constant-strain-triangle one, ``eps_t = sym(T^T G)`` (``G`` the
displacement gradient in the triangle's rest frame ``T = [e_1, e_2]``), its plane stress
``sigma_t = E_s / (1 - nu_s^2) ((1 - nu_s) eps_t + nu_s tr(eps_t) I)`` (the linearization of the membrane
energy: ``sum_t A_t h sigma_t : eps_t / 2`` is the membrane part of ``dq^T H dq / 2``, checked in the tests),
and its von Mises stress ``s_t^2 = s_11^2 + s_22^2 - s_11 s_22 + 3 s_12^2``. Bending stresses are left out
(they vanish with ``h`` for a stretch-dominated cell; for bending-dominated ones this underestimates).

Proxy
-----
``k = (sum_t A_t s_t^p / sum_t A_t)^(1/p)`` (a p-norm, ``p = 8`` by default: a smooth maximum, at most
``max_t s_t`` and tending to it as ``p`` grows), per unit macroscopic stress: the cell fails first where the
wall stress reaches the solid's strength ``sigma_y``, at a macroscopic stress ``sigma_y / max_t s_t``. The
objective's residual is ``rho k`` (at least about 1: a cell made of walls all along ``d`` carries the
macroscopic stress with wall stress ``1 / rho``), so its minimum is the strongest cell per weight.

Gradient
--------
``k`` depends on the rest positions ``X`` explicitly (triangle frames and areas, at fixed ``dq``) and through
``dq``: with the adjoint ``lambda = -H^-1 dk/ddq`` (gauge rows held),
``dk/dX = dk/dX|_dq + lambda^T (dH/dX) dq`` (:func:`~.rest_derivatives.hessian_rest_contraction`; ``H dq = [0; V b]``,
whose right side does not depend on ``X``). The explicit partials of ``s_t`` and ``A_t`` with respect to the
nine rest and nine displacement coordinates of each triangle are complex-step derivatives (Squire & Trapp
1998): exact to rounding, no subtraction. With the thickness as a design variable,
``dk/dh = lambda^T (dH/dh) dq`` (:mod:`.rest_derivatives`).
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi.design.rest_derivatives import doubled_energy, hessian_rest_contraction
from starvoronoi.mechanics.gauge import strain_parametrization
from starvoronoi.mechanics.solvers import Factorization
from starvoronoi.mechanics.tensors import uniaxial_compliance

COMPLEX_STEP = 1e-30
"""Imaginary step of the complex-step derivatives (relative to lengths of order 1 m: far below rounding)."""


@dataclass(frozen=True)
class Strength:
    """The strength proxy of one design.

    Attributes
    ----------
    value : float
        ``k``, the p-norm of the wall stresses per unit macroscopic stress (module notes).
    maximum : float
        ``max_t s_t`` per unit macroscopic stress.
    rest_gradient : (nv, 3) float array or None
        ``dk/dX``, 1/m.
    thickness_derivative : float or None
        ``dk/dh``, 1/m (when asked for).
    """

    value: float
    maximum: float
    rest_gradient: np.ndarray = None
    thickness_derivative: float = None


def plane_strains(rest, displacement):
    """``(eps_t (nt, 2, 2), A_t (nt,))``: constant-strain-triangle in-plane strain (rest frame ``e_1`` along the
    first edge) and rest area of each triangle, from rest corners ``(nt, 3, 3)`` and corner displacements
    ``(nt, 3, 3)``; real or complex (every operation is analytic, for the complex-step derivatives)."""
    e1 = rest[:, 1] - rest[:, 0]
    e2 = rest[:, 2] - rest[:, 0]
    normal = np.cross(e1, e2)
    double_area = np.sqrt(np.sum(normal * normal, axis=1))
    t1 = e1 / np.sqrt(np.sum(e1 * e1, axis=1))[:, None]
    t2 = np.cross(normal / double_area[:, None], t1)
    T = np.stack([t1, t2], axis=2)  # (nt, 3, 2)
    P = np.einsum("tci,tcj->tij", T, np.stack([e1, e2], axis=2))  # in-plane coordinates of the two edges
    det = P[:, 0, 0] * P[:, 1, 1] - P[:, 0, 1] * P[:, 1, 0]
    inverse = np.stack([np.stack([P[:, 1, 1], -P[:, 0, 1]], axis=1),
                        np.stack([-P[:, 1, 0], P[:, 0, 0]], axis=1)], axis=1) / det[:, None, None]
    dU = np.stack([displacement[:, 1] - displacement[:, 0], displacement[:, 2] - displacement[:, 0]], axis=2)
    TG = np.einsum("tci,tcj->tij", T, np.einsum("tik,tkj->tij", dU, inverse))  # T^T G
    return 0.5 * (TG + np.transpose(TG, (0, 2, 1))), 0.5 * double_area


def plane_stresses(eps, youngs_modulus, poisson_ratio):
    """``(s_11, s_22, s_12)`` of in-plane strains ``(nt, 2, 2)`` (plane stress, module notes)."""
    scale = youngs_modulus / (1.0 - poisson_ratio**2)
    trace = eps[:, 0, 0] + eps[:, 1, 1]
    return (scale * ((1.0 - poisson_ratio) * eps[:, 0, 0] + poisson_ratio * trace),
            scale * ((1.0 - poisson_ratio) * eps[:, 1, 1] + poisson_ratio * trace),
            scale * (1.0 - poisson_ratio) * eps[:, 0, 1])


def triangle_stresses(rest, displacement, youngs_modulus, poisson_ratio):
    """``(s_t^2 (nt,), A_t (nt,))``: squared von Mises membrane stress and rest area of each triangle."""
    eps, area = plane_strains(rest, displacement)
    s11, s22, s12 = plane_stresses(eps, youngs_modulus, poisson_ratio)
    return s11 * s11 + s22 * s22 - s11 * s22 + 3.0 * s12 * s12, area


def membrane_energy(rest, displacement, material):
    """``sum_t A_t h sigma_t : eps_t / 2`` of the constant-strain triangles (J): what the membrane energy's
    second-order part is (module notes)."""
    eps, area = plane_strains(rest, displacement)
    s11, s22, s12 = plane_stresses(eps, material.youngs_modulus, material.poisson_ratio)
    work = s11 * eps[:, 0, 0] + s22 * eps[:, 1, 1] + 2.0 * s12 * eps[:, 0, 1]
    return float(0.5 * material.thickness * np.sum(area * work))


def _local_derivatives(rest, displacement, E, nu):
    """Complex-step partials of ``(s^2, A)`` w.r.t. each triangle's 9 rest and 9 displacement coordinates:
    ``(ds_drest, dA_drest, ds_ddisp)``, each ``(nt, 3, 3)``."""
    nt = len(rest)
    ds_drest, dA_drest, ds_ddisp = (np.zeros((nt, 3, 3)) for _ in range(3))
    for k in range(3):
        for c in range(3):
            bump = np.zeros((nt, 3, 3), dtype=complex)
            bump[:, k, c] = 1j * COMPLEX_STEP
            s, A = triangle_stresses(rest + bump, displacement + 0j, E, nu)
            ds_drest[:, k, c], dA_drest[:, k, c] = s.imag / COMPLEX_STEP, A.imag / COMPLEX_STEP
            s, _ = triangle_stresses(rest + 0j, displacement + bump, E, nu)
            ds_ddisp[:, k, c] = s.imag / COMPLEX_STEP
    return ds_drest, dA_drest, ds_ddisp


def unit_stress_response(sim, direction):
    """``dq (n_dofs,)``: the linear response to a unit uniaxial macroscopic stress along ``direction``."""
    dyad, strain = uniaxial_compliance(sim.elasticity_tensor(), np.asarray(direction, dtype=float))
    return np.concatenate([sim.fluctuation_modes() @ strain, strain])


def vertex_displacements(sim, dq):
    """``(nv, 3)`` mesh-vertex displacements of a dof vector ``dq`` (module notes)."""
    top = sim.shell_energy.topology
    nf = sim.shell_energy.n_free
    dF = (strain_parametrization(np.eye(3)) @ dq[3 * nf:]).reshape(3, 3)
    return dq[:3 * nf].reshape(nf, 3)[top.vertex_free] + sim.shell.size * sim.shell.periodic_shift @ dF.T


def _dofs_gradient(sim, dk_du):
    """``dk/ddq (n_dofs,)`` of ``dk/du (nv, 3)`` (the transpose of :func:`vertex_displacements`), gauge rows 0."""
    top = sim.shell_energy.topology
    nf = sim.shell_energy.n_free
    gy = np.zeros((nf, 3))
    np.add.at(gy, top.vertex_free, dk_du)
    moment = sim.shell.size * (dk_du.T @ sim.shell.periodic_shift)
    g = np.concatenate([gy.ravel(), strain_parametrization(np.eye(3)).T @ moment.ravel()])
    g[sim._gauge_dofs] = 0.0
    return g


def _rest_hessian(sim, energy):
    pmat = strain_parametrization(np.eye(3))
    return energy.evaluate(sim._rest_free, np.eye(3), pmat, order=2).hessian


def strength(sim, direction, p=8.0, gradients=True, thickness=False):
    """:class:`Strength` of a shell cell (module notes) under unit uniaxial macroscopic stress along unit
    ``direction``.

    Raises
    ------
    numpy.linalg.LinAlgError
        A mechanism (singular rest Hessian).
    """
    material = sim.material
    E, nu = material.youngs_modulus, material.poisson_ratio
    triangles = np.asarray(sim.shell.triangles)
    X = sim.shell.rest_vertices
    dq = unit_stress_response(sim, direction)
    u = vertex_displacements(sim, dq)
    rest, disp = X[triangles], u[triangles]
    s2, area = triangle_stresses(rest, disp, E, nu)
    total = area.sum()
    power = np.sum(area * s2 ** (p / 2)) / total
    k = power ** (1.0 / p)
    maximum = float(np.sqrt(s2.max()))
    if not gradients:
        return Strength(float(k), maximum)
    dk_ds2 = k ** (1 - p) * area * s2 ** (p / 2 - 1) / (2 * total)
    dk_dA = k ** (1 - p) / p * (s2 ** (p / 2) - power) / total
    ds_drest, dA_drest, ds_ddisp = _local_derivatives(rest, disp, E, nu)
    explicit = np.zeros(X.shape)
    np.add.at(explicit, triangles, dk_ds2[:, None, None] * ds_drest + dk_dA[:, None, None] * dA_drest)
    dk_du = np.zeros(X.shape)
    np.add.at(dk_du, triangles, dk_ds2[:, None, None] * ds_ddisp)
    hessian, _ = sim._mask(_rest_hessian(sim, sim.shell_energy).tocsr(), sim._gauge_dofs)
    factorization = Factorization(hessian)
    if not factorization.positive_definite:
        raise np.linalg.LinAlgError("the rest Hessian is not positive definite")
    adjoint = -np.asarray(factorization.solve(_dofs_gradient(sim, dk_du))).ravel()
    adjoint[sim._gauge_dofs] = 0.0
    scale = np.abs(dq[-6:]).max()  # (the difference along dq is taken at unit strain, far above rounding)
    through = scale * hessian_rest_contraction(sim, dq / scale, adjoint[:, None])[:, 0].reshape(X.shape)
    dk_dh = None
    if thickness:  # dH/dh = (H(h) + H(2 h)) / (3 h)
        dH_dq = _rest_hessian(sim, sim.shell_energy) @ dq + _rest_hessian(sim, doubled_energy(sim)) @ dq
        dk_dh = float(adjoint @ dH_dq) / (3.0 * material.thickness)
    return Strength(float(k), maximum, explicit + through, dk_dh)
