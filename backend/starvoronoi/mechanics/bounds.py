"""Isotropic averages and bounds of elasticity tensors: Voigt, Reuss and Hill moduli of a homogenized tensor,
the Hashin-Shtrikman upper bound of an isotropic porous solid, and their derivatives.

Voigt-Reuss-Hill
----------------
For ``C`` in Voigt order with engineering shear strains (:meth:`Homogenization.elasticity_tensor`) and
``S = C^-1``, the isotropic averages over orientations are (Hill 1952, Proc. Phys. Soc. A 65, 349)::

    9 K_V = C11 + C22 + C33 + 2 (C12 + C13 + C23)
    15 G_V = C11 + C22 + C33 - (C12 + C13 + C23) + 3 (C44 + C55 + C66)
    1 / K_R = S11 + S22 + S33 + 2 (S12 + S13 + S23)
    15 / G_R = 4 (S11 + S22 + S33) - 4 (S12 + S13 + S23) + 3 (S44 + S55 + S66)

and Hill's estimate is the mean ``K_H = (K_V + K_R) / 2``, ``G_H = (G_V + G_R) / 2``, ``E_H = 9 K G / (3 K + G)``.
Each is linear in ``C`` (Voigt) or in ``S`` (Reuss, ``dS = -S dC S``), so the gradients are closed forms.

Hashin-Shtrikman upper bound with a void phase
----------------------------------------------
The HS upper bounds of a two-phase isotropic composite (Hashin & Shtrikman 1963, J. Mech. Phys. Solids 11,
127, Eqs. 3.37-3.38; Torquato 2002, Random Heterogeneous Materials, Eq. 21.6) with the stiffer phase (``K_s``,
``G_s``, volume fraction ``rho``) as the reference and a void as the other phase reduce to::

    K_HS = K_s rho (1 - alpha) / (1 - rho alpha),   alpha = 3 K_s / (3 K_s + 4 G_s)
    G_HS = G_s rho (1 - beta) / (1 - rho beta),     beta = 6 (K_s + 2 G_s) / (5 (3 K_s + 4 G_s))

(``K_HS = 4 rho K_s G_s / (3 K_s (1 - rho) + 4 G_s)``), and ``E_HS = 9 K G / (3 K + G)``. At ``rho = 1`` it is
the solid; at low density ``E_HS / (rho E_s)`` tends to 0.499 for ``nu_s = 0.3`` (the "about half" of Berger,
McMeeking & Wadley, Nature 543, 533, 2017) and 0.512 for ``nu_s = 0.45``.
"""

import numpy as np

from starvoronoi._checks import real_array, real_number
from starvoronoi.mechanics.tensors import uniaxial_compliance

_NORMAL = np.zeros((6, 6))
_NORMAL[:3, :3] = 1.0
_SHEAR = np.diag([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
_TRACE = np.diag([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])

BULK_VOIGT = _NORMAL / 9.0
"""``K_V = sum(BULK_VOIGT * C)``."""
SHEAR_VOIGT = (1.5 * _TRACE - 0.5 * _NORMAL + 3.0 * _SHEAR) / 15.0
"""``G_V = sum(SHEAR_VOIGT * C)`` (the off-diagonal normal entries appear twice in the 6 x 6 matrix)."""
BULK_REUSS = _NORMAL
"""``1 / K_R = sum(BULK_REUSS * S)``."""
SHEAR_REUSS = (6.0 * _TRACE - 2.0 * _NORMAL + 3.0 * _SHEAR) / 15.0
"""``1 / G_R = sum(SHEAR_REUSS * S)``."""


def youngs_from_bulk_shear(K, G):
    """``E = 9 K G / (3 K + G)`` and its partials ``(dE/dK, dE/dG)``."""
    denominator = 3.0 * K + G
    return 9.0 * K * G / denominator, 9.0 * G**2 / denominator**2, 27.0 * K**2 / denominator**2


def _tensor(C):
    C = real_array(C, "elasticity tensor", "a (6, 6) array of numbers (Pa)")
    if C.shape != (6, 6) or not np.all(np.isfinite(C)):
        raise ValueError(f"elasticity tensor must be a finite (6, 6) array (Voigt order), got shape {C.shape}")
    return 0.5 * (C + C.T)


def hill_average(C):
    """Voigt, Reuss and Hill averages of an elasticity tensor (module notes).

    Parameters
    ----------
    C : (6, 6) array_like
        Voigt order, engineering shear strains, Pa.

    Returns
    -------
    dict
        ``bulk_voigt, shear_voigt, bulk_reuss, shear_reuss, bulk, shear, youngs_modulus, poisson_ratio``
        (the last four Hill's), Pa.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``C`` is singular.
    """
    C = _tensor(C)
    S = np.linalg.inv(C)
    kv, gv = float(np.sum(BULK_VOIGT * C)), float(np.sum(SHEAR_VOIGT * C))
    kr, gr = 1.0 / float(np.sum(BULK_REUSS * S)), 1.0 / float(np.sum(SHEAR_REUSS * S))
    K, G = 0.5 * (kv + kr), 0.5 * (gv + gr)
    E = youngs_from_bulk_shear(K, G)[0]
    return {"bulk_voigt": kv, "shear_voigt": gv, "bulk_reuss": kr, "shear_reuss": gr, "bulk": K, "shear": G,
            "youngs_modulus": E, "poisson_ratio": (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))}


def hill_youngs_modulus(C):
    """Hill's Young's modulus ``E_H`` of ``C`` and its gradient ``dE_H/dC (6, 6)`` (symmetric; module notes)."""
    C = _tensor(C)
    S = np.linalg.inv(C)
    kr, gr = 1.0 / np.sum(BULK_REUSS * S), 1.0 / np.sum(SHEAR_REUSS * S)
    K = 0.5 * (np.sum(BULK_VOIGT * C) + kr)
    G = 0.5 * (np.sum(SHEAR_VOIGT * C) + gr)
    E, dE_dK, dE_dG = youngs_from_bulk_shear(K, G)
    # d(1 / sum(B S)) / dC = (1 / sum(B S))^2 S B S, since dS = -S dC S
    dK = 0.5 * (BULK_VOIGT + kr**2 * S @ BULK_REUSS @ S)
    dG = 0.5 * (SHEAR_VOIGT + gr**2 * S @ SHEAR_REUSS @ S)
    return float(E), dE_dK * dK + dE_dG * dG


def directional_youngs_moduli(C, directions):
    """``E(d) (n,)`` along unit directions ``(n, 3)`` (``1 / E = b^T C^-1 b``, ``b = d (x) d``) and
    ``dE/dC (n, 6, 6)`` (``E^2 g g^T`` with ``g = C^-1 b``)."""
    dyad, g = uniaxial_compliance(_tensor(C), np.asarray(directions, dtype=float))
    E = 1.0 / np.sum(dyad * g, axis=1)
    return E, (E**2)[:, None, None] * g[:, :, None] * g[:, None, :]


def hashin_shtrikman_upper(density, youngs_modulus, poisson_ratio):
    """The Hashin-Shtrikman upper bound of an isotropic porous solid (module notes).

    Parameters
    ----------
    density : float
        Relative density (solid volume fraction) ``rho`` in ``(0, 1]``.
    youngs_modulus, poisson_ratio : float
        The solid's ``E_s`` (Pa) and ``nu_s`` in ``(-1, 0.5)``.

    Returns
    -------
    dict
        ``youngs_modulus``, ``bulk``, ``shear`` (Pa), ``poisson_ratio`` of the bound, and
        ``youngs_modulus_derivative`` ``dE_HS/drho`` (Pa).

    Raises
    ------
    ValueError
        If ``rho`` is not in ``(0, 1]``, ``E_s <= 0`` or ``nu_s`` outside ``(-1, 0.5)``.
    """
    rho = real_number(density, "relative density", "a number in (0, 1]", lambda v: 0 < v <= 1)
    Es = real_number(youngs_modulus, "solid Young's modulus", "a positive number (Pa)", lambda v: 0 < v < np.inf)
    nu = real_number(poisson_ratio, "solid Poisson's ratio", "a number in (-1, 0.5)", lambda v: -1 < v < 0.5)
    Ks, Gs = Es / (3.0 * (1.0 - 2.0 * nu)), Es / (2.0 * (1.0 + nu))
    alpha = 3.0 * Ks / (3.0 * Ks + 4.0 * Gs)
    beta = 6.0 * (Ks + 2.0 * Gs) / (5.0 * (3.0 * Ks + 4.0 * Gs))
    K, dK = Ks * rho * (1.0 - alpha) / (1.0 - rho * alpha), Ks * (1.0 - alpha) / (1.0 - rho * alpha) ** 2
    G, dG = Gs * rho * (1.0 - beta) / (1.0 - rho * beta), Gs * (1.0 - beta) / (1.0 - rho * beta) ** 2
    E, dE_dK, dE_dG = youngs_from_bulk_shear(K, G)
    return {"youngs_modulus": E, "bulk": K, "shear": G, "poisson_ratio": (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G)),
            "youngs_modulus_derivative": dE_dK * dK + dE_dG * dG}
