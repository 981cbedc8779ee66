"""Stiffness per weight: the relative density of a design with its exact gradient, residual terms on the
density and the homogenized elasticity tensor (density penalty, isotropic stiffness at the Hashin-Shtrikman
bound, specific stiffness along a direction), and the figures every result reports.

Density
-------
The relative density is the thin-shell estimate ``rho = A h / a^3`` (:meth:`ShellMesh.relative_density`: shell
area ``A``, thickness ``h``, cell side ``a``), which double-counts the small overlaps where walls meet (for a
strut network, ``pi r^2 L / a^3``). Its design derivative is exact for the current combinatorics: the area
gradient of every triangle, ``dA/dx_0 = (x_1 - x_2) x n / 2`` (``n`` its unit normal; cyclically for ``x_1``,
``x_2``; for struts the unit strut directions), summed onto the vertices (images included) and multiplied by
the parameter Jacobian ``dX/dp``.

The exact solid volume fraction of the thickened walls (``cell_solid(h).volume / a^3``, the solid layer) is
reported next to it with ``output.solid_density = true`` (``run.solid_density``; about 10 s per design, so not
in every evaluation). Most of the difference is the double-counted overlap where walls meet: the solid is the
union of the walls' slabs, each ending at the junction line, and two half-slabs of half-thickness ``t = h/2``
whose directions make an angle ``phi < pi`` overlap in a cross-section of area ``t^2 cot(phi / 2)``. At a
junction of ``k`` walls at equal angles ``2 pi / k`` (``k = 3``: 120 degrees, Plateau's rule) that is
``k cot(pi / k) h^2 / 4`` per length (``sqrt(3) h^2 / 4`` for ``k = 3``), so

    rho_c = (A h - h^2 sum_e c_k(e) L_e) / a^3,   c_k = k cot(pi / k) / 4,

over the junction edges ``e`` of the mesh (edges of three or more triangles, identified periodically; length
``L_e``): :func:`corrected_density`, with its exact gradient (area and edge-length gradients). It neglects the
angles' departure from equal, the ``O(h^3)`` corners at Voronoi vertices and two-wall folds (where
``exclude_self`` dropped the wall between copies of one site); its error against the exact solid is measured
in the README. The optimizer uses ``A h / a^3``; the terms below only need a density and its gradient.

Constraints
-----------
With ``constraints = "nlopt"`` (:mod:`.objectives`) the density and isotropy requirements are inequality
constraints ``c(structure) <= 0`` (:class:`Constraint`, values in units of their tolerance), handed to nlopt's
MMA/CCSAQ steps as such (:mod:`.steps.mma`):

- density band ``|rho / rho_t - 1| <= tolerance``: ``c = [(rho / rho_t - 1) / tolerance - 1,
  (1 - rho / rho_t) / tolerance - 1]``; upper bound ``rho <= rho_t``: ``c = (rho / rho_t - 1) / tolerance``;
- isotropy: ``c = [(s_i - w) / w, (-s_i - w) / w]`` per sampled direction (``s_i``, ``w`` as for the band
  below): both smooth, and ``c <= 0`` is the band ``|s_i| <= w``.

Steps that cannot take nonlinear constraints (Gauss-Newton, Adam) and the acceptance test of every step see
the squared hinges ``(weight max(0, c_j))^2`` instead (:func:`hinge`): zero where the constraint holds, so a
feasible design is judged by the objective alone.

Terms
-----
A term is a function of a :class:`Structure` (density, elasticity tensor, solid material) returning
:class:`TermResiduals`: residuals with their partial derivatives with respect to ``rho`` and ``C``. An objective
(:mod:`.objectives`) carries terms next to its stretch-test residuals; the objective is the sum of all squares.
Constraints are penalties (squared, so they fit the Gauss-Newton steps and every optimizer of
:mod:`.optimize`, none of which takes nonlinear constraints):

- density: ``r = (rho / rho_t - 1) / tolerance``: a deviation of one tolerance costs 1.
- isotropy ``E_min / E_max >= q`` over sampled directions ``d_i``: with ``s_i = ln E(d_i) - mean_j ln E(d_j)``
  and the half band ``w = ln(1 / q) / 2``, ``r_i = weight max(0, |s_i| - w) / w`` (a squared hinge, C^1).
  Inside the band every sampled pair satisfies ``E_i / E_j >= q``.
- density upper bound (``density_bound = "upper"``): the squared hinge ``r = max(0, rho / rho_t - 1) / tolerance``.
- stiffness: ``r = E_HS(rho) / E_H`` (Hill's Young's modulus over the HS upper bound at the current density;
  ``1 / r`` is the fraction of the bound reached), or ``r = rho E_s / E(d)`` along a direction (at least 1 by
  the Voigt bound ``E(d) <= rho E_s``).
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi.mechanics.bounds import (directional_youngs_moduli, hashin_shtrikman_upper, hill_average,
                                          hill_youngs_modulus)
from starvoronoi.mechanics.directions import sphere_directions
from starvoronoi.mechanics.hybrid import strut_vertices

REPORT_DIRECTIONS = 500
"""Directions (Fibonacci sphere) over which a result's ``E_min / E_max`` is taken."""


def triangle_area_gradient(vertices, triangles):
    """``dA/dX (nv, 3)`` of the total area of a triangle mesh (module notes)."""
    t = np.asarray(vertices, dtype=float)[triangles]
    normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    unit = normal / np.linalg.norm(normal, axis=1)[:, None]
    gradient = np.zeros((len(vertices), 3))
    for k in range(3):
        opposite = t[:, (k + 1) % 3] - t[:, (k + 2) % 3]
        np.add.at(gradient, triangles[:, k], 0.5 * np.cross(opposite, unit))
    return gradient


def strut_length_gradient(nodes, edges):
    """``dL/dX (nv, 3)`` of the total length of a strut network: ``+-`` the unit strut directions."""
    delta = nodes[edges[:, 1]] - nodes[edges[:, 0]]
    unit = delta / np.linalg.norm(delta, axis=1)[:, None]
    gradient = np.zeros((len(nodes), 3))
    np.add.at(gradient, edges[:, 1], unit)
    np.add.at(gradient, edges[:, 0], -unit)
    return gradient


def _with_gradient(rho, dX, jacobian):
    if jacobian is None:
        return rho, None
    return rho, np.asarray(jacobian.T @ dX.ravel()).ravel()


def shell_density(shell, thickness, jacobian=None):
    """``rho = A h / a^3`` of a shell and, given ``jacobian`` ``dX/dp (3 nv, n_p)``, ``drho/dp (n_p,)``."""
    scale = thickness / shell.size**3
    return _with_gradient(shell.relative_density(thickness),
                          scale * triangle_area_gradient(shell.vertices, shell.triangles), jacobian)


def strut_density(network, radius, jacobian=None):
    """``rho = pi r^2 L / a^3`` of a strut network (:meth:`StrutNetwork.relative_density`) and its gradient."""
    scale = np.pi * radius**2 / network.size**3
    return _with_gradient(network.relative_density(radius), scale * strut_length_gradient(network.nodes,
                                                                                          network.edges), jacobian)


def rod_density(lengths, radius, size):
    """``pi r^2 L / a^3``: the relative density of struts of ``lengths`` (m) and one ``radius`` in a cell of ``size``."""
    return float(np.sum(np.pi * radius**2 * lengths) / size**3)


def hybrid_density(shell, network, thickness, radius, jacobian=None):
    """``rho`` of a shell and struts on its vertices (both estimates added) and, given the shell's ``dX/dp``, its
    gradient: each strut node's length gradient goes to the shell vertex it is an image of (twins share rows)."""
    vertex, _ = strut_vertices(shell, network)
    free = np.cumsum(network.periodic_source == np.arange(len(network.nodes))) - 1
    dX = thickness / shell.size**3 * triangle_area_gradient(shell.vertices, shell.triangles)
    np.add.at(dX, vertex[free[network.periodic_source]], np.pi * radius**2 / shell.size**3
              * strut_length_gradient(network.nodes, network.edges))
    rho = shell.relative_density(thickness) + rod_density(network.lengths, radius, shell.size)
    return _with_gradient(rho, dX, jacobian)


def junction_edges(shell):
    """``(edges (m, 2), walls (m,))``: the mesh edges where three or more triangles meet, once each (identified
    periodically: ``periodic_source`` and the relative shift), as vertex pairs of ``shell.vertices``, and how
    many triangles meet there."""
    t = np.asarray(shell.triangles)
    pairs = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    source = np.asarray(shell.periodic_source)[pairs]
    shift = np.asarray(shell.periodic_shift)
    relative = shift[pairs[:, 1]] - shift[pairs[:, 0]]
    swap = source[:, 0] > source[:, 1]
    source[swap] = source[swap][:, ::-1]
    relative[swap] *= -1
    keys = np.column_stack([source, relative])
    _, first, inverse, counts = np.unique(keys, axis=0, return_index=True, return_inverse=True, return_counts=True)
    junction = counts >= 3
    return pairs[first[junction]], counts[junction]


def junction_coefficients(walls):
    """``c_k = k cot(pi / k) / 4`` (module notes): overlap per length and ``h^2`` of ``k`` walls at equal angles."""
    walls = np.asarray(walls, dtype=float)
    return walls / np.tan(np.pi / walls) / 4.0


def corrected_density(shell, thickness, jacobian=None):
    """``rho_c = (A h - h^2 sum_e c_k L_e) / a^3`` (module notes) and, given ``dX/dp``, its gradient."""
    edges, walls = junction_edges(shell)
    c = junction_coefficients(walls)
    delta = shell.vertices[edges[:, 1]] - shell.vertices[edges[:, 0]]
    length = np.linalg.norm(delta, axis=1)
    h, volume = float(thickness), shell.size**3
    rho = (shell.area * h - h * h * float(c @ length)) / volume
    if jacobian is None:
        return rho, None
    unit = c[:, None] * delta / length[:, None]
    length_gradient = np.zeros(shell.vertices.shape)
    np.add.at(length_gradient, edges[:, 1], unit)
    np.add.at(length_gradient, edges[:, 0], -unit)
    dX = (h * triangle_area_gradient(shell.vertices, shell.triangles) - h * h * length_gradient) / volume
    return _with_gradient(rho, dX, jacobian)


@dataclass(frozen=True)
class Structure:
    """What the terms see of a design.

    Attributes
    ----------
    density : float
        Relative density ``rho``.
    C : (6, 6) float array or None
        Homogenized elasticity tensor, Pa (None if no term needs it).
    material : Material
        The solid (``E_s``, ``nu_s``).
    strength : float or None
        The strength proxy ``k`` (:mod:`.strength`), when an objective asks for it.
    """

    density: float
    C: np.ndarray
    material: object
    strength: float = None


@dataclass(frozen=True)
class TermResiduals:
    """Residuals ``(m,)`` of a term and their partials ``dr/drho (m,)``, ``dr/dC (m, 6, 6)`` and (for terms of
    the strength proxy) ``dr/dk (m,)``."""

    r: np.ndarray
    dr_drho: np.ndarray
    dr_dC: np.ndarray
    dr_dstrength: np.ndarray = None


def density_term(target, tolerance):
    """``structure -> TermResiduals`` of the density penalty (module notes)."""

    def term(s):
        return TermResiduals(np.array([(s.density / target - 1.0) / tolerance]),
                             np.array([1.0 / (target * tolerance)]), np.zeros((1, 6, 6)))

    return term


def density_upper_term(target, tolerance):
    """``structure -> TermResiduals`` of the density upper bound's squared hinge (module notes)."""
    return hinge(Constraint("density", density_constraint(target, tolerance, "upper")))


@dataclass(frozen=True, eq=False)
class Constraint:
    """An inequality constraint ``values(structure).r <= 0`` (a :class:`TermResiduals` of constraint values).

    Attributes
    ----------
    name : str
        What it constrains (reported).
    values : callable
        ``structure -> TermResiduals`` of the constraint values ``c`` (in units of their tolerance).
    weight : float
        Scale of its squared hinge (:func:`hinge`) where it is a penalty.
    """

    name: str
    values: object
    weight: float = 1.0


def hinge(constraint):
    """``structure -> TermResiduals`` of ``weight max(0, c)``: the residuals of a constraint as a penalty."""

    def term(s):
        c = constraint.values(s)
        active = (c.r > 0).astype(float) * constraint.weight
        return TermResiduals(active * c.r, active * c.dr_drho, active[:, None, None] * c.dr_dC)

    return term


DENSITY_BOUNDS = ("band", "upper")
"""Density requirements: ``|rho / rho_t - 1| <= tolerance``, or ``rho <= rho_t``."""


def density_constraint(target, tolerance, bound="band"):
    """``structure -> TermResiduals`` of the density constraint values (module notes)."""
    sign = np.array([1.0, -1.0]) if bound == "band" else np.array([1.0])
    offset = 1.0 if bound == "band" else 0.0

    def values(s):
        return TermResiduals(sign * (s.density / target - 1.0) / tolerance - offset,
                             sign / (target * tolerance), np.zeros((len(sign), 6, 6)))

    return values


def _log_spread(C, directions):
    """``log E(d_i) - mean_j log E(d_j)`` over ``directions`` and its derivative w.r.t. ``C`` ``(n, 6, 6)``."""
    E, dE_dC = directional_youngs_moduli(C, directions)
    dlog = dE_dC / E[:, None, None]
    return np.log(E) - np.mean(np.log(E)), dlog - dlog.mean(axis=0)


def isotropy_constraint(directions, ratio):
    """``structure -> TermResiduals`` of the isotropy constraint values ``(s_i -+ w) / w`` (module notes)."""
    half = 0.5 * np.log(1.0 / ratio)

    def values(s):
        spread, dspread = _log_spread(s.C, directions)
        c = np.concatenate([spread - half, -spread - half]) / half
        return TermResiduals(c, np.zeros(len(c)), np.concatenate([dspread, -dspread]) / half)

    return values


def hill_bound_term(s):
    """``r = E_HS(rho) / E_H`` (module notes)."""
    E, dE_dC = hill_youngs_modulus(s.C)
    bound = hashin_shtrikman_upper(s.density, s.material.youngs_modulus, s.material.poisson_ratio)
    r = bound["youngs_modulus"] / E
    return TermResiduals(np.array([r]), np.array([bound["youngs_modulus_derivative"] / E]),
                         (-r / E * dE_dC)[None])


def isotropy_term(directions, ratio, weight):
    """``structure -> TermResiduals`` of the isotropy band ``E_min / E_max >= ratio`` (module notes)."""
    half = 0.5 * np.log(1.0 / ratio)

    def term(s):
        spread, dspread = _log_spread(s.C, directions)
        excess = np.abs(spread) - half
        active = excess > 0
        r = weight * np.where(active, excess, 0.0) / half
        dr_dC = (weight / half) * (active * np.sign(spread))[:, None, None] * dspread
        return TermResiduals(r, np.zeros(len(r)), dr_dC)

    return term


def specific_term(direction):
    """``structure -> TermResiduals`` of ``r = rho E_s / E(d)`` (module notes)."""
    d = np.asarray(direction, dtype=float)[None]

    def term(s):
        E, dE_dC = directional_youngs_moduli(s.C, d)
        Es = s.material.youngs_modulus
        r = s.density * Es / E[0]
        return TermResiduals(np.array([r]), np.array([Es / E[0]]), (-r / E[0] * dE_dC[0])[None])

    return term


def strength_term(s):
    """``r = rho k``: the strength proxy per weight (:mod:`.strength`)."""
    return TermResiduals(np.array([s.density * s.strength]), np.array([s.strength]), np.zeros((1, 6, 6)),
                         np.array([s.density]))


def stiffness_report(C, density, material):
    """Stiffness-per-weight figures of a design (JSON-ready): relative density, Hill's moduli, ``E_H / (rho E_s)``,
    the HS bound at ``rho`` and the ratio ``E_H / E_HS``, and ``E_min / E_max`` over :data:`REPORT_DIRECTIONS`."""
    hill = hill_average(C)
    E = directional_youngs_moduli(C, sphere_directions(REPORT_DIRECTIONS))[0]
    Es = material.youngs_modulus
    out = {"relative_density": density,
           "hill_youngs_modulus": hill["youngs_modulus"], "hill_poisson_ratio": hill["poisson_ratio"],
           "hill_bulk_modulus": hill["bulk"], "hill_shear_modulus": hill["shear"],
           "specific_modulus": hill["youngs_modulus"] / (density * Es),
           "youngs_modulus_min": float(E.min()), "youngs_modulus_max": float(E.max()),
           "e_min_over_e_max": float(E.min() / E.max()), "hs_youngs_modulus": None, "hs_specific_modulus": None,
           "ratio_to_hs": None}
    if density <= 1:  # (the thin-shell estimate exceeds 1 for walls too thick for it: no bound to compare with)
        bound = hashin_shtrikman_upper(density, Es, material.poisson_ratio)["youngs_modulus"]
        out.update(hs_youngs_modulus=bound, hs_specific_modulus=bound / (density * Es),
                   ratio_to_hs=hill["youngs_modulus"] / bound)
    return out
