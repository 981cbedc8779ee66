"""Design objectives (paper Eqs. 14-19) as least-squares residuals of measured stretch tests.

Every objective is ``L = sum_j r_j^2`` for residuals ``r`` that are functions of the energies ``U_k`` and
deformation gradients ``F_k`` of the stretch tests it asks for. Writing them as residuals gives the
Gauss-Newton steps their Jacobian (``dr/dp = dr/dU dU/dp + dr/dF : dF/dp``) and the first-order
optimizer its gradient ``dL/dp = 2 r^T dr/dp``; the derivatives of ``U`` and ``F`` come from
:mod:`.measure`.

Scaled fits (profile, stress-strain)
------------------------------------
Eqs. 14 and 16 fit energies to a target known up to a scale ``w``: ``sum_i c_i (U_i - w Ubar_i)^2`` with
weights ``c_i`` (1, or ``1 / eps_i^4`` for Eq. 16). The closed-form ``w*`` of Eqs. 15/17 minimizes it; it is
applied at every evaluation (not only after each iteration), which makes the objective a function of the
design alone. The sum is divided by ``sum_i c_i U_i^2`` (independent of ``w``, so ``w*`` still minimizes
it): the objective is dimensionless, ``sin^2`` of the angle between the weighted energies and the weighted
target, and cannot be lowered by merely making the structure softer, as Eq. 14 in J^2 can. The residuals
``r_i ~ (U_i - w* Ubar_i) / |U|`` are relative deviations from the fitted target.

Auxetic (Eqs. 18-19)
--------------------
Stretch along ``x`` by ``eps``; ``L1 = (y^T F y - (1 + eps))^2`` (in the reported gauge, where ``F x`` is
along ``x`` and ``F y`` in the ``xy`` plane), ``L2 = (|F y|^2 - (1 + eps)^2)^2 + (|F z|^2 - (1 + eps)^2)^2``.
Eq. 19 as printed compares ``|F y|^2`` with ``1 + eps``, which would ask for ``eps_y = eps / 2``; the text
says the objectives encourage ``eps_y = eps_z = eps_x``, so the squared stretch is used. Residuals are
divided by ``eps`` (``2 eps`` for squared stretches), so ``L ~ (1 + nu)^2``, and the target Poisson's ratio
can be set (default -1).

Stiffness per weight
--------------------
``isotropic_stiffness`` and ``specific_stiffness`` have no stretch tests: their residuals are *terms* of the
relative density and the homogenized elasticity tensor (:mod:`.density`: ``E_HS(rho) / E_H`` with an isotropy
band, or ``rho E_s / E(d)``); ``strength`` has the term ``rho k`` of the strength proxy ``k`` (:mod:`.strength`,
measured when ``Objective.strength`` asks for it). Every objective also takes ``density`` (a target relative density in (0, 1)) and
``density_tolerance`` (relative, default 0.01): the density penalty term is then added to its residuals;
``density_bound = "upper"`` asks for ``rho <= density`` only (a squared hinge) instead of the band.

Constraints
-----------
``constraints = "penalty"`` (default) makes the density and isotropy requirements residuals as above.
``constraints = "nlopt"`` makes them inequality constraints (:class:`~.density.Constraint`, module notes of
:mod:`.density`): the objective's own residuals are then the stiffness alone, nlopt's MMA/CCSAQ steps take the
constraints as constraints, and the Gauss-Newton (or Adam) steps and every acceptance test see their squared
hinges, zero on feasible designs (the reported objective is the stiffness part plus the hinges).

Adding an objective
-------------------
Write a factory ``factory(section: dict) -> Objective`` that pops its own keys from the config's
``[objective]`` table (the caller rejects whatever is left) and returns an :class:`Objective`: its stretch
tests (``curves``), whether it needs ``F``, and ``residuals(energies, F) -> Residuals``, and any terms of the
density and elasticity tensor (``terms``, ``needs_tensor``; :mod:`.density`). Register it with
``@register_objective("name")``; ``type = "name"`` in a config then selects it.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from starvoronoi.design.density import (DENSITY_BOUNDS, Constraint, density_constraint, density_term,
                                        density_upper_term, hill_bound_term, isotropy_constraint, isotropy_term,
                                        specific_term, strength_term)
from starvoronoi.design.measure import Curve

OBJECTIVES = {}
"""Objective factories by config ``type`` (:func:`register_objective`)."""


def register_objective(name):
    """Decorator registering ``factory(section) -> Objective`` under ``name``."""

    def decorate(factory):
        OBJECTIVES[name] = factory
        return factory

    return decorate


@dataclass(frozen=True)
class Residuals:
    """Residuals of a least-squares objective and their partial derivatives.

    Attributes
    ----------
    r : (m,) float array
    dr_dU : (m, K) float array
        With respect to the K measured energies (1/J).
    dr_dF : (m, K, 3, 3) float array or None
        With respect to the measured deformation gradients.
    """

    r: np.ndarray
    dr_dU: np.ndarray
    dr_dF: np.ndarray = None

    @property
    def value(self):
        return float(self.r @ self.r)


@dataclass(frozen=True, eq=False)
class Objective:
    """A least-squares objective of stretch tests.

    Attributes
    ----------
    name : str
        Its registry name.
    curves : tuple of Curve
        The stretch tests, in the order of the measured energies.
    residuals : callable
        ``residuals(energies (K,), F (K, 3, 3) or None) -> Residuals``.
    report : callable
        ``report(energies, F) -> dict`` of human-facing figures (JSON-ready).
    needs_F : bool
        The residuals depend on ``F`` (the nonlinear path and adjoint solves are needed).
    linear : bool
        Measure energies on the linear path (:mod:`.measure`).
    settings : dict
        The parameters it was built from (for the result file).
    terms : tuple of callable
        ``term(Structure) -> TermResiduals`` (:mod:`.density`), residuals after the stretch tests'.
    constraints : tuple of Constraint
        Inequality constraints (:mod:`.density`; ``constraints = "nlopt"``), their hinges after the terms.
    strength : (direction, p) or None
        Measure the strength proxy (:mod:`.strength`) under unit stress along ``direction``, p-norm ``p``.
    needs_tensor : bool
        A term reads the elasticity tensor (measured with its design derivative).
    """

    name: str
    curves: tuple
    residuals: object
    report: object
    needs_F: bool = False
    linear: bool = False
    settings: dict = field(default_factory=dict)
    terms: tuple = ()
    needs_tensor: bool = False
    constraints: tuple = ()
    strength: tuple = None


# ------------------------------------------------------------------------------------------ scaled fits


def scaled_fit(energies, target, weights=None):
    """Residuals of ``min_w sum_i c_i (U_i - w Ubar_i)^2 / sum_i c_i U_i^2`` (module notes).

    Parameters
    ----------
    energies, target : (K,) float arrays
    weights : (K,) float array, optional
        ``c_i`` (default 1).

    Returns
    -------
    residuals : Residuals
    w : float
        The closed-form scale ``w* = sum c U Ubar / sum c Ubar^2`` (Eqs. 15, 17).
    """
    U = np.asarray(energies, dtype=float)
    c = np.ones_like(U) if weights is None else np.asarray(weights, dtype=float)
    s = np.sqrt(c)
    v, a = s * U, s * np.asarray(target, dtype=float)
    w = float(a @ v / (a @ a))
    projected = v - w * a  # (I - a a^T / a^T a) v
    norm = np.linalg.norm(v)
    r = projected / norm
    projector = np.eye(len(v)) - np.outer(a, a) / (a @ a)
    dr_dv = projector / norm - np.outer(projected, v) / norm**3
    return Residuals(r, dr_dv * s[None, :]), w


def fit_report(energies, target, weights=None):
    """``w*``, and the deviations ``U_i / (w* Ubar_i) - 1`` from the fitted target (RMS, max, per point)."""
    _, w = scaled_fit(energies, target, weights)
    deviation = np.asarray(energies) / (w * np.asarray(target)) - 1.0
    return {"scale": w, "rms_deviation": float(np.sqrt(np.mean(deviation**2))),
            "max_deviation": float(np.max(np.abs(deviation))), "deviation": deviation.tolist(),
            "energies": np.asarray(energies).tolist()}


MAX_DIRECTIONS = 1000
"""Most stretch directions of a profile objective (the paper's figures use a few dozen)."""

MAX_STRAINS = 100
"""Most strains of a stress-strain objective."""


def _take(section, key, default, kind=float):
    """Pop ``key`` from a config table with a type check (``ValueError`` names the key)."""
    value = section.pop(key, default)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise ValueError(f"objective.{key} must be a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"objective.{key} must be an integer, got {value!r}")
        return value
    if kind == "vector":
        v = np.asarray(value, dtype=float) if isinstance(value, (list, tuple)) else None
        if v is None or v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
            raise ValueError(f"objective.{key} must be a nonzero 3-vector, got {value!r}")
        return v / np.linalg.norm(v)
    if not isinstance(value, kind):
        raise ValueError(f"objective.{key} must be a {kind.__name__}, got {value!r}")
    return value


def _choice(section, key, default, options):
    value = section.pop(key, default)
    if value not in options:
        raise ValueError(f"objective.{key} must be one of {sorted(options)}, got {value!r}")
    return value


# ------------------------------------------------------------------------------------------ stiffness profile


def hemisphere_directions(n):
    """``n`` quasi-uniform unit directions with ``z > 0`` (Fibonacci lattice): a stretch along ``d`` and
    along ``-d`` are the same test, so half the sphere covers every direction."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"the number of directions must be a positive integer, got {n!r}")
    k = np.arange(n) + 0.5
    z = 1.0 - k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


PROFILE_TARGETS = {
    "isotropic": lambda d, amplitude, axis: np.ones(len(d)),
    "axial": lambda d, amplitude, axis: 1.0 + amplitude * (d @ axis) ** 2,
    "cubic": lambda d, amplitude, axis: 1.0 + amplitude * np.sum(d**4, axis=1),
}
"""Target stiffness profiles ``Ubar(d)`` (up to scale), ``d`` unit directions ``(n, 3)``:
``isotropic`` 1 (paper Table 2, top row); ``axial`` ``1 + A (d . axis)^2`` (stiffer, ``A > 0``, or softer
along one axis); ``cubic`` ``1 + A (x^4 + y^4 + z^4)`` (cubic symmetry: ``1 + A`` along the axes,
``1 + A / 3`` along the cube diagonals)."""


def profile_target(kind, directions, amplitude=1.0, axis=(0.0, 0.0, 1.0)):
    """``Ubar (n,)`` of a named target at unit directions ``(n, 3)`` (:data:`PROFILE_TARGETS`)."""
    values = PROFILE_TARGETS[kind](np.asarray(directions, dtype=float), amplitude, np.asarray(axis, dtype=float))
    if not np.all(values > 0):
        raise ValueError(f"target {kind!r} with amplitude {amplitude} is not positive in every direction")
    return values


@register_objective("profile")
def profile_objective(section):
    """Directional stiffness profile (paper Eqs. 14-15): energies of stretch tests at one strain over many
    directions against a target shape.

    Keys: ``target`` (:data:`PROFILE_TARGETS`), ``amplitude``, ``axis``, ``directions`` (count, on the
    upper hemisphere; default 30 — the paper uses more, each costs a Newton solve), ``strain`` (0.01),
    ``model`` (``"nonlinear"`` stretch tests, or ``"linear"``: ``V E(d) eps^2 / 2`` from the elasticity
    tensor, much cheaper and within ~1 % at ``eps = 0.01``).
    """
    kind = _choice(section, "target", "isotropic", PROFILE_TARGETS)
    amplitude = _take(section, "amplitude", 1.0)
    axis = _take(section, "axis", [0.0, 0.0, 1.0], "vector")
    count = _take(section, "directions", 30, int)
    strain = _take(section, "strain", 0.01)
    model = _choice(section, "model", "nonlinear", {"nonlinear", "linear"})
    if not 0 < strain < 1:
        raise ValueError(f"objective.strain must be in (0, 1), got {strain}")
    if count < 2:
        # the closed-form scale w* fits a single energy exactly: the objective would be 0 for every design
        raise ValueError(f"objective.directions must be at least 2, got {count}")
    if count > MAX_DIRECTIONS:
        raise ValueError(f"objective.directions must be at most {MAX_DIRECTIONS} (each is a stretch test in every "
                         f"evaluation), got {count}")
    directions = hemisphere_directions(count)
    target = profile_target(kind, directions, amplitude, axis)
    settings = {"target": kind, "amplitude": amplitude, "axis": axis.tolist(), "directions": count,
                "strain": strain, "model": model}

    def report(energies, F):
        out = fit_report(energies, target)
        out["directions"] = directions.tolist()
        out["target"] = target.tolist()
        return out

    return Objective(
        name="profile",
        curves=tuple(Curve(d, (strain,)) for d in directions),
        residuals=lambda energies, F: scaled_fit(energies, target)[0],
        report=report,
        linear=model == "linear",
        settings=settings,
    )


# ------------------------------------------------------------------------------------------ stress-strain


STRESS_TARGETS = {
    "linear": lambda eps, e_max, b, e_p: eps,
    "stiffening": lambda eps, e_max, b, e_p: eps * (1.0 + b * eps / e_max),
    "plateau": lambda eps, e_max, b, e_p: np.minimum(eps, e_p),
}
"""Target stress proxies ``sqrt(Ubar(eps))`` (up to scale; paper §3.5 uses ``sqrt(U)`` as stress):
``linear`` ``eps``; ``stiffening`` ``eps (1 + b eps / eps_max)`` (tangent stiffness ``1 + 2 b`` times the
initial one at ``eps_max``); ``plateau`` ``min(eps, eps_p)`` (linear, then constant: zero stiffness past
``eps_p``, paper Table 3 row 3)."""


@register_objective("stress_strain")
def stress_strain_objective(section):
    """Stress-strain curve (paper Eqs. 16-17): energies along one direction at several strains, weighted by
    ``1 / eps_i^4``, against a target shape.

    Keys: ``target`` (:data:`STRESS_TARGETS`), ``direction`` ([1, 0, 0]), ``max_strain`` (0.2),
    ``strains`` (count of equally spaced strains in ``(0, max_strain]``, default 6), ``stiffening`` (``b``,
    1.0), ``plateau_strain`` (``eps_p``, 0.08).
    """
    kind = _choice(section, "target", "linear", STRESS_TARGETS)
    direction = _take(section, "direction", [1.0, 0.0, 0.0], "vector")
    e_max = _take(section, "max_strain", 0.2)
    count = _take(section, "strains", 6, int)
    b = _take(section, "stiffening", 1.0)
    e_p = _take(section, "plateau_strain", 0.08)
    if not 0 < e_max < 1:
        raise ValueError(f"objective.max_strain must be in (0, 1), got {e_max}")
    if count < 2:
        raise ValueError(f"objective.strains must be at least 2, got {count}")
    if count > MAX_STRAINS:
        raise ValueError(f"objective.strains must be at most {MAX_STRAINS} (each is a Newton solve in every "
                         f"evaluation), got {count}")
    if kind == "plateau" and not 0 < e_p < e_max:
        raise ValueError(f"objective.plateau_strain must be in (0, max_strain), got {e_p}")
    strains = e_max * np.arange(1, count + 1) / count
    target = STRESS_TARGETS[kind](strains, e_max, b, e_p) ** 2
    if not np.all(target > 0):
        raise ValueError(f"stress-strain target {kind!r} is not positive at every strain (stiffening {b})")
    weights = strains**-4.0
    settings = {"target": kind, "direction": direction.tolist(), "max_strain": e_max, "strains": count,
                "stiffening": b, "plateau_strain": e_p}

    def report(energies, F):
        out = fit_report(energies, target, weights)
        out["strains"] = strains.tolist()
        out["target"] = target.tolist()
        return out

    return Objective(
        name="stress_strain",
        curves=(Curve(direction, tuple(strains)),),
        residuals=lambda energies, F: scaled_fit(energies, target, weights)[0],
        report=report,
        settings=settings,
    )


# ------------------------------------------------------------------------------------------ auxetic


def transverse_report(F, strain):
    """Strains ``|F u| - 1`` along ``y`` and ``z`` and Poisson's ratios ``nu_xy``, ``nu_xz`` of a stretch along x."""
    eps_y = float(np.linalg.norm(F[:, 1]) - 1.0)
    eps_z = float(np.linalg.norm(F[:, 2]) - 1.0)
    return {"strain_x": strain, "strain_y": eps_y, "strain_z": eps_z,
            "poisson_xy": -eps_y / strain, "poisson_xz": -eps_z / strain}


def _auxetic(section, name, both):
    strain = _take(section, "strain", 0.01)
    nu = _take(section, "target_poisson_ratio", -1.0)
    if not 0 < strain < 1:
        raise ValueError(f"objective.strain must be in (0, 1), got {strain}")
    stretch = 1.0 - nu * strain  # the target transverse stretch
    curves = (Curve(np.array([1.0, 0.0, 0.0]), (strain,)),)

    def residuals(energies, F):
        F = F[0]
        if both:
            # (|F e|^2 - stretch^2) / (2 eps) for e = y, z (Eq. 19)
            r = np.array([F[:, 1] @ F[:, 1], F[:, 2] @ F[:, 2]]) - stretch**2
            dr_dF = np.zeros((2, 1, 3, 3))
            dr_dF[0, 0, :, 1] = 2.0 * F[:, 1]
            dr_dF[1, 0, :, 2] = 2.0 * F[:, 2]
            scale = 2.0 * strain
        else:
            # y^T F y - stretch (Eq. 18)
            r = np.array([F[1, 1] - stretch])
            dr_dF = np.zeros((1, 1, 3, 3))
            dr_dF[0, 0, 1, 1] = 1.0
            scale = strain
        return Residuals(r / scale, np.zeros((len(r), 1)), dr_dF / scale)

    return Objective(
        name=name,
        curves=curves,
        residuals=residuals,
        report=lambda energies, F: {**transverse_report(F[0], strain), "energy": float(energies[0])},
        needs_F=True,
        settings={"strain": strain, "target_poisson_ratio": nu},
    )


@register_objective("auxetic_l1")
def auxetic_l1_objective(section):
    """Expansion along ``y`` under a stretch along ``x`` (paper Eq. 18). Keys: ``strain`` (0.01),
    ``target_poisson_ratio`` (-1)."""
    return _auxetic(section, "auxetic_l1", both=False)


@register_objective("auxetic_l2")
def auxetic_l2_objective(section):
    """Expansion along ``y`` and ``z`` under a stretch along ``x`` (paper Eq. 19, squared stretches). Keys as
    for ``auxetic_l1``."""
    return _auxetic(section, "auxetic_l2", both=True)


# ------------------------------------------------------------------------------------------ stiffness per weight


def no_stretch_tests(energies, F):
    """The (empty) stretch-test residuals of an objective made of terms only."""
    return Residuals(np.zeros(0), np.zeros((0, 0)))


def _density_target(section):
    value = _take(section, "density", None)
    if not 0 < value < 1:
        raise ValueError(f"objective.density (a target relative density) must be in (0, 1), got {value:g}")
    return value


def _tolerance(section):
    tolerance = _take(section, "density_tolerance", 0.01)
    if not 0 < tolerance < 1:
        raise ValueError(f"objective.density_tolerance (relative) must be in (0, 1), got {tolerance:g}")
    return tolerance


@register_objective("isotropic_stiffness")
def isotropic_stiffness_objective(section):
    """Stiffest isotropic cell at a target density (module notes, :mod:`.density`): maximize Hill's Young's
    modulus relative to the Hashin-Shtrikman bound at the design's density, with ``E_min / E_max >= isotropy``
    over the sampled directions and the density held at its target (penalties, or with ``constraints =
    "nlopt"`` constraints: module notes).

    Keys: ``density`` (required, in (0, 1)), ``density_tolerance`` (0.01), ``isotropy`` (0.95, in (0, 1)),
    ``isotropy_weight`` (1: an excess of one half band costs 1, as one tolerance of density does),
    ``directions`` (30, on the upper hemisphere).
    """
    if "density" not in section:
        raise ValueError("objective.density (the target relative density, in (0, 1)) is required for "
                         "isotropic_stiffness")
    target, tolerance = _density_target(section), _tolerance(section)
    ratio = _take(section, "isotropy", 0.95)
    weight = _take(section, "isotropy_weight", 1.0)
    count = _take(section, "directions", 30, int)
    if not 0 < ratio < 1:
        raise ValueError(f"objective.isotropy (the least E_min / E_max) must be in (0, 1), got {ratio:g}")
    if not weight > 0:
        raise ValueError(f"objective.isotropy_weight must be positive, got {weight:g}")
    if not 2 <= count <= MAX_DIRECTIONS:
        raise ValueError(f"objective.directions must be from 2 to {MAX_DIRECTIONS}, got {count}")
    settings = {"density": target, "density_tolerance": tolerance, "isotropy": ratio, "isotropy_weight": weight,
                "directions": count}
    directions = hemisphere_directions(count)
    objective = Objective(name="isotropic_stiffness", curves=(), residuals=no_stretch_tests,
                          report=lambda U, F: {}, settings=settings, needs_tensor=True)
    if section.get("constraints", "penalty") == "nlopt":
        objective = replace(objective, terms=(hill_bound_term,),
                            constraints=(Constraint("isotropy", isotropy_constraint(directions, ratio), weight),))
    else:
        objective = replace(objective, terms=(hill_bound_term, isotropy_term(directions, ratio, weight)))
    section["density"] = target  # (checked: the common density keys add it, as a term or a constraint)
    section["density_tolerance"] = tolerance
    return objective


@register_objective("specific_stiffness")
def specific_stiffness_objective(section):
    """Stiffest per weight along a direction: minimize ``(rho E_s / E(d))^2`` (:mod:`.density`). Keys:
    ``direction`` ([1, 0, 0]); with ``density``, at that target density."""
    direction = _take(section, "direction", [1.0, 0.0, 0.0], "vector")
    return Objective(name="specific_stiffness", curves=(), residuals=no_stretch_tests, report=lambda U, F: {},
                     settings={"direction": direction.tolist()}, needs_tensor=True,
                     terms=(specific_term(direction),))


MAX_P_NORM = 64.0
"""Largest ``objective.p_norm`` of the strength proxy (``s^p`` of stresses that differ by 10^5 stays finite)."""


@register_objective("strength")
def strength_objective(section):
    """Strongest per weight under uniaxial stress along a direction: minimize ``(rho k)^2``, ``k`` the p-norm of
    the walls' von Mises membrane stresses per unit macroscopic stress (:mod:`.strength`). Keys: ``direction``
    ([1, 0, 0]), ``p_norm`` (8, at least 2: larger is closer to the maximum and less smooth); with
    ``density``, at that target density."""
    direction = _take(section, "direction", [1.0, 0.0, 0.0], "vector")
    p = _take(section, "p_norm", 8.0)
    if not 2 <= p <= MAX_P_NORM:
        raise ValueError(f"objective.p_norm must be from 2 to {MAX_P_NORM:g}, got {p:g}")
    return Objective(name="strength", curves=(), residuals=no_stretch_tests, report=lambda U, F: {},
                     settings={"direction": direction.tolist(), "p_norm": p}, strength=(direction, p),
                     terms=(strength_term,))


CONSTRAINT_MODES = ("penalty", "nlopt")
"""How density and isotropy requirements enter (module notes)."""


def with_density_target(objective, section, mode="penalty"):
    """``objective`` with the density requirement of ``section``'s ``density``, ``density_tolerance`` and
    ``density_bound`` keys (popped) added, as a penalty term or (``mode = "nlopt"``) a constraint, if
    ``density`` is given."""
    if "density" not in section:
        for key in ("density_tolerance", "density_bound"):
            if key in section:
                raise ValueError(f"objective.{key} needs objective.density (the target relative density)")
        return objective
    target, tolerance = _density_target(section), _tolerance(section)
    bound = _choice(section, "density_bound", "band", DENSITY_BOUNDS)
    settings = {**objective.settings, "density": target, "density_tolerance": tolerance}
    if bound != "band":
        settings["density_bound"] = bound
    if mode == "nlopt":
        return replace(objective, settings=settings, constraints=objective.constraints + (
            Constraint("density", density_constraint(target, tolerance, bound)),))
    term = density_term(target, tolerance) if bound == "band" else density_upper_term(target, tolerance)
    return replace(objective, terms=objective.terms + (term,), settings=settings)


def build_objective(section):
    """The :class:`Objective` of a config's ``[objective]`` table (``type`` picks the factory).

    Raises
    ------
    ValueError
        Unknown ``type``, a bad value, or a key the objective does not use (named).
    """
    section = dict(section)
    kind = section.pop("type", None)
    if kind not in OBJECTIVES:
        raise ValueError(f"objective.type must be one of {sorted(OBJECTIVES)}, got {kind!r}")
    mode = _choice(section, "constraints", "penalty", CONSTRAINT_MODES)
    if mode == "nlopt":
        section["constraints"] = mode  # (factories with constraints of their own read it)
    objective = with_density_target(OBJECTIVES[kind](section), section, mode)
    section.pop("constraints", None)
    if mode == "nlopt":
        if not objective.constraints:
            raise ValueError(f'objective.constraints = "nlopt" needs a constraint (objective.density, or the '
                             f"isotropy of isotropic_stiffness), and {kind!r} without density has none")
        objective = replace(objective, settings={**objective.settings, "constraints": mode})
    if section:
        raise ValueError(f"unknown key objective.{sorted(section)[0]} for objective type {kind!r}")
    return objective
