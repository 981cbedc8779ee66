"""From a design to measured mechanics and their exact derivatives with respect to the design parameters.

One evaluation: design ``p`` -> :class:`UnitCell` -> shell mesh (rebuilt every time: the combinatorics may
change between designs) -> :class:`Homogenization` -> the stretch tests an objective asks for -> energies
``U_k`` and deformation gradients ``F_k`` and, by the chain rule (paper Eq. 12),

    dU_k/dp = (dX/dp)^T dU_k/dX,   dF_k/dp = (dX/dp)^T dF_k/dX,

with ``dX/dp`` the shell's :meth:`~starvoronoi.ShellMesh.parameter_jacobian` (Voronoi vertices -> sites,
angles, radii) and ``dU/dX``, ``dF/dX`` through equilibrium: the envelope theorem for an energy (``dU/dq = 0``
at equilibrium for every free dof, so ``dU/dX`` is the partial derivative at fixed dofs: no solve) and the
adjoint solves of :meth:`Homogenization.sensitivities` for ``F``.

Every measurement also holds the design's relative density and its gradient (:mod:`.density`), and with
``tensor=True`` the elasticity tensor ``C`` and ``dC/dp`` (the same ``dC/dX`` chained with ``dX/dp``).

The derivatives of the energies, ``F`` and ``C`` with respect to the rest positions and the thickness are in
:mod:`.rest_derivatives`.
"""

from dataclasses import dataclass, replace

import numpy as np

from starvoronoi.design.density import hybrid_density, rod_density, shell_density, strut_density
from starvoronoi.mechanics import FrameHomogenization, Homogenization, HybridHomogenization, NewtonOptions
from starvoronoi.design.rest_derivatives import (F_thickness_derivative, doubled_energy,
                                                 elasticity_rest_gradient, elasticity_thickness_derivative,
                                                 energy_rest_gradient, energy_thickness_derivative)
from starvoronoi.design.strength import strength as strength_proxy
from starvoronoi.mechanics.hybrid import struts_on_shell
from starvoronoi.mechanics.tensors import uniaxial_compliance
from starvoronoi.specs import MeshSpec

class EvaluationError(RuntimeError):
    """A design whose mechanics cannot be evaluated (no valid shell, a mechanism, a failed stretch test)."""


@dataclass(frozen=True)
class MeshSettings:
    """How each design's shell is built (:meth:`UnitCell.shell_mesh`).

    Attributes
    ----------
    exclude_self : bool
    target_edge_length : float or None
        Refinement edge length relative to the cell size (None: the coarse shell).
    merge_tolerance : float or None
    """

    exclude_self: bool = True
    target_edge_length: float = None
    merge_tolerance: float = None

    def build(self, cell):
        length = None if self.target_edge_length is None else self.target_edge_length * cell.size
        return cell.shell_mesh(exclude_self=self.exclude_self, target_edge_length=length,
                               merge_tolerance=self.merge_tolerance)

    def spec(self, size):
        """The :class:`~starvoronoi.specs.MeshSpec` (lengths in m) of a cell of ``size``."""
        length = None if self.target_edge_length is None else self.target_edge_length * size
        return MeshSpec(self.exclude_self, length, self.merge_tolerance)

    def homogenization(self, shell, material, options):
        return Homogenization(shell, material, options)

    def density(self, shell, material, jacobian=None):
        """Relative density ``area h / a^3`` and, given ``dX/dp``, its gradient (:mod:`.density`)."""
        return shell_density(shell, material.thickness, jacobian)

    def density_thickness_derivative(self, shell, material):
        """``drho/dh = area / a^3`` (1/m)."""
        return shell.area / shell.size**3

    def facts(self, shell, material):
        """What a design run reports about a design's shell."""
        return {"relative_density": shell.relative_density(material.thickness), "area": shell.area,
                "vertices": len(shell.vertices), "triangles": len(shell.triangles),
                "min_angle": shell.quality()["min_angle"], "connectivity": shell.connectivity["message"]}


@dataclass(frozen=True)
class StrutSettings:
    """Each design as a strut frame instead (:meth:`UnitCell.strut_network`, :class:`FrameHomogenization`).

    Attributes
    ----------
    radius : float
        Strut radius relative to the cell size.
    exclude_self : bool
    merge_tolerance : float or None
    """

    radius: float = 0.01
    exclude_self: bool = True
    merge_tolerance: float = None

    def build(self, cell):
        return cell.strut_network(exclude_self=self.exclude_self, merge_tolerance=self.merge_tolerance)

    def spec(self, size):
        """The :class:`~starvoronoi.specs.MeshSpec` of the cell's shell (the struts' cell, unrefined)."""
        return MeshSpec(self.exclude_self, None, self.merge_tolerance)

    def homogenization(self, network, material, options):
        return FrameHomogenization(network, material, self.radius * network.size, options)

    def density(self, network, material, jacobian=None):
        """Relative density ``pi r^2 L / a^3`` and, given ``dX/dp``, its gradient (:mod:`.density`)."""
        return strut_density(network, self.radius * network.size, jacobian)

    def density_thickness_derivative(self, network, material):
        raise ValueError("the shell thickness is no design variable of a strut frame (its radius is "
                         "mesh.strut_radius)")

    def facts(self, network, material):
        """What a design run reports about a design's strut network."""
        return {"relative_density": network.relative_density(self.radius * network.size),
                "strut_radius": self.radius * network.size, "nodes": int(np.sum(network.degrees > 0)),
                "struts": len(network.edges), "shortest_strut": float(network.lengths.min()),
                "connectivity": network.connectivity["message"]}


class HybridStructure:
    """A design's shell and the struts on its edges (``cell.kind = "hybrid"``): ``shell``, ``network`` (a
    ``PeriodicFrame`` of the Voronoi edges whose ends are shell vertices), ``dropped`` (struts left out: not on
    the shell), and every attribute of the shell (the design derivatives are taken on its vertices; files are
    its mesh)."""

    def __init__(self, shell, network, dropped):
        self.shell = shell
        self.network = network
        self.dropped = dropped

    def __getattr__(self, name):
        if name in ("shell", "network", "dropped"):  # not set yet (e.g. while unpickling)
            raise AttributeError(name)
        return getattr(self.shell, name)


@dataclass(frozen=True)
class HybridSettings(StrutSettings):
    """Each design as its shell with struts on its Voronoi edges, simulated together
    (:class:`HybridHomogenization`); the shell unrefined, with ``exclude_self`` for both. Attributes and
    :meth:`spec` as :class:`StrutSettings`."""

    def _shell_settings(self):
        return MeshSettings(self.exclude_self, None, self.merge_tolerance)

    def build(self, cell):
        shell = self._shell_settings().build(cell)
        frame, keep = struts_on_shell(shell, super().build(cell))
        return HybridStructure(shell, frame, int(np.sum(~keep)))

    def homogenization(self, structure, material, options):
        return HybridHomogenization(structure.shell, structure.network, material, self.radius * structure.size,
                                    options)

    def density(self, structure, material, jacobian=None):
        """Shell ``area h / a^3`` plus struts ``pi r^2 L / a^3`` and, given ``dX/dp``, its gradient."""
        return hybrid_density(structure.shell, structure.network, material.thickness, self.radius * structure.size,
                              jacobian)

    def density_thickness_derivative(self, structure, material):
        raise ValueError("the shell thickness is no design variable of a hybrid (parameters.thickness needs "
                         'cell.kind = "shell")')

    def facts(self, structure, material):
        """What a design run reports: the shell's facts, the struts', and the total relative density."""
        out = self._shell_settings().facts(structure.shell, material)
        radius = self.radius * structure.size
        lengths = structure.network.lengths
        out["shell_density"] = out["relative_density"]
        out["strut_density"] = rod_density(lengths, radius, structure.size)
        out["relative_density"] = out["shell_density"] + out["strut_density"]
        out.update({"strut_radius": radius, "struts": len(lengths), "struts_off_shell": structure.dropped,
                    "shortest_strut": float(lengths.min())})
        return out


@dataclass(frozen=True)
class Curve:
    """Stretch tests along one direction: one strain, or several solved by continuation.

    Attributes
    ----------
    direction : (3,) float array
        Unit stretch direction.
    strains : tuple of float
        Strictly increasing strains.
    """

    direction: np.ndarray
    strains: tuple


@dataclass(frozen=True, eq=False)
class Measurements:
    """The mechanics of one design.

    Attributes
    ----------
    energies : (K,) float array
        Energy of every stretch test (curves in order, strains in order), J.
    F : (K, 3, 3) float array or None
        Their deformation gradients (None on the linear path).
    dU_dp : (K, n_p) float array or None
        ``dU_k/dp`` (J per unit of each parameter), None without gradients.
    dF_dp : (K, 3, 3, n_p) float array or None
        ``dF_k/dp``, when asked for.
    shell : ShellMesh
    homogenization : Homogenization
    results : tuple of StretchResult
        Empty on the linear path.
    density : float
        Relative density ``area * h / a^3``.
    density_dp : (n_p,) float array or None
        ``drho/dp``, None without gradients.
    C : (6, 6) float array or None
        Elasticity tensor, Pa (with ``tensor=True``).
    dC_dp : (6, 6, n_p) float array or None
        ``dC/dp``, Pa per unit of each parameter (with ``tensor=True`` and gradients).
    strength : Strength or None
        The strength proxy (:mod:`.strength`; with ``strength``).
    strength_dp : (n_p,) float array or None
        ``dk/dp`` (with ``strength`` and gradients).
    """

    energies: np.ndarray
    F: np.ndarray
    dU_dp: np.ndarray
    dF_dp: np.ndarray
    shell: object
    homogenization: Homogenization
    results: tuple
    density: float = None
    density_dp: np.ndarray = None
    C: np.ndarray = None
    dC_dp: np.ndarray = None
    strength: object = None
    strength_dp: np.ndarray = None


def build_shell(space, design, mesh):
    """The checked shell (or strut network, with :class:`StrutSettings`) of a design; ``EvaluationError`` if
    there is none that carries load."""
    try:
        shell = mesh.build(space.cell(design))
    except (ValueError, RuntimeError) as error:
        raise EvaluationError(f"no shell for this design: {error}") from error
    if not shell.connectivity["spanning"]:
        raise EvaluationError(shell.connectivity["message"])
    return shell


def design_material(material, design):
    """The material of a design: ``material`` with the design's thickness, if it has one."""
    return material if design.thickness is None else replace(material, thickness=design.thickness)


def measure(space, design, curves, material, mesh=MeshSettings(), linear=False, needs_F=False, gradients=True,
            options=NewtonOptions(), tensor=False, strength=None):
    """Energies (and deformation gradients) of a design's stretch tests, with their design derivatives.

    Parameters
    ----------
    space : DesignSpace
    design : Design
    curves : sequence of Curve
    material : Material
    mesh : MeshSettings or StrutSettings
    linear : bool
        Small-strain energies from the elasticity tensor (module notes); no ``F``.
    needs_F : bool
        Also return ``dF/dp`` (adjoint solves).
    gradients : bool
        Compute derivatives at all.
    options : NewtonOptions
    tensor : bool
        Also the elasticity tensor and (with gradients) its design derivative.
    strength : (direction, p) or None
        Also the strength proxy under unit stress along ``direction`` with p-norm ``p`` (:mod:`.strength`).

    Returns
    -------
    Measurements

    Raises
    ------
    EvaluationError
        No load-carrying shell, a mechanism, or a stretch test that did not converge.
    """
    if linear and needs_F:
        raise ValueError("the linear path gives energies only; objectives on F need the nonlinear stretch tests")
    shell = build_shell(space, design, mesh)
    material = design_material(material, design)
    try:
        sim = mesh.homogenization(shell, material, options)
    except ValueError as error:  # struts too thin for this design's radius
        raise EvaluationError(f"no frame for this design: {error}") from error
    nv = shell.rest_vertices.shape[0]
    dU_dp = dF_dp = C = dC_dX = dC_dp = jp = None
    try:
        if linear:
            energies, dU_dX, F, results = _linear(sim, curves, gradients)
        else:
            energies, dU_dX, F, results = _nonlinear(sim, curves, gradients)
        if gradients and needs_F:
            dF_dX = np.array([sim.sensitivities(r).F for r in results]).reshape(len(results) * 9, 3 * nv)
        if tensor:
            C = sim.elasticity_tensor()
            dC_dX = elasticity_rest_gradient(sim).reshape(36, 3 * nv) if gradients else None
        by_thickness = thickness_derivatives(sim, curves, results, linear, needs_F, tensor) \
            if gradients and design.thickness is not None else None
        proxy = None if strength is None else strength_proxy(sim, *strength, gradients=gradients,
                                                              thickness=design.thickness is not None)
    except np.linalg.LinAlgError as error:  # a mechanism at rest, or an equilibrium that is not a minimum
        raise EvaluationError(f"no stable equilibrium to differentiate: {error}") from error
    if gradients:
        jp = shell.parameter_jacobian(list(space.base_metrics), design.euler, list(design.radii)).tocsc()
        dU_dp = np.asarray((jp.T @ dU_dX.reshape(len(energies), 3 * nv).T).T)
        if needs_F:
            dF_dp = np.asarray((jp.T @ dF_dX.T).T).reshape(len(results), 3, 3, -1)
        if tensor:
            dC_dp = np.asarray((jp.T @ dC_dX.T).T).reshape(6, 6, -1)
    density, density_dp = mesh.density(shell, material, jp)
    strength_dp = None
    if proxy is not None and gradients:
        strength_dp = np.asarray(jp.T @ proxy.rest_gradient.ravel()).ravel()
        if design.thickness is not None:
            strength_dp = np.append(strength_dp, proxy.thickness_derivative)
    if by_thickness is not None:  # the last column: d/dh (module notes)
        dU_dp = np.concatenate([dU_dp, by_thickness["U"][:, None]], axis=1)
        if needs_F:
            dF_dp = np.concatenate([dF_dp, by_thickness["F"][..., None]], axis=-1)
        if tensor:
            dC_dp = np.concatenate([dC_dp, by_thickness["C"][..., None]], axis=-1)
        density_dp = np.append(density_dp, mesh.density_thickness_derivative(shell, material))
    return Measurements(energies, F, dU_dp, dF_dp, shell, sim, tuple(results), density, density_dp, C, dC_dp,
                        proxy, strength_dp)


def thickness_derivatives(sim, curves, results, linear, needs_F, tensor):
    """``{"U": (K,), "F": (K, 3, 3), "C": (6, 6)}``: derivatives with respect to the thickness (module notes;
    only those asked for)."""
    doubled = doubled_energy(sim)
    out = {}
    if linear or tensor:
        out["C"] = elasticity_thickness_derivative(sim, doubled)
    if linear:
        out["U"] = _linear_energy_derivative(sim, curves, sim.elasticity_tensor(), out["C"])
    else:
        out["U"] = np.array([energy_thickness_derivative(sim, r) for r in results])
    if needs_F:
        out["F"] = np.array([F_thickness_derivative(sim, r, doubled) for r in results])
    return out


def _nonlinear(sim, curves, gradients):
    results = []
    for curve in curves:
        out = sim.stress_strain(curve.direction, np.asarray(curve.strains, dtype=float))
        for r in out.results:
            if not r.converged:
                raise EvaluationError(f"stretch along {np.round(r.direction, 4).tolist()} to strain {r.strain:g} "
                                      f"did not converge: {r.message}")
        results.extend(out.results)
    energies = np.array([r.energy for r in results])
    F = np.array([r.F for r in results])
    dU_dX = np.array([energy_rest_gradient(sim, r) for r in results]) if gradients else None
    return energies, dU_dX, F, results


def _curve_points(curves):
    """``(directions (K, 3), strains (K,))`` of every stretch test of the curves, in order."""
    d = np.concatenate([np.repeat(np.asarray(c.direction, float)[None], len(c.strains), axis=0) for c in curves])
    return d, np.concatenate([np.asarray(c.strains, dtype=float) for c in curves])


def _linear_energy_derivative(sim, curves, C, dC):
    """``dU_k/d. (K, ...)`` of the linear-path energies for ``dC (6, 6, ...)``: with ``U = V eps^2 / (2 b^T C^-1 b)``,
    ``dU/dC_ij = V eps^2 E^2 g_i g_j / 2``, ``g = C^-1 b``."""
    d, eps = _curve_points(curves)
    dyad, compliance = uniaxial_compliance(C, d)
    modulus = 1.0 / np.sum(dyad * compliance, axis=1)
    g = compliance * modulus[:, None]
    weights = 0.5 * sim.volume * eps**2
    return weights.reshape((-1,) + (1,) * (dC.ndim - 2)) * np.einsum("ki,kj,ij...->k...", g, g, dC)


def _linear(sim, curves, gradients):
    d, eps = _curve_points(curves)
    C = sim.elasticity_tensor()
    dyad, compliance = uniaxial_compliance(C, d)  # (K, 6): d x d and C^-1 (d x d)
    modulus = 1.0 / np.sum(dyad * compliance, axis=1)
    energies = 0.5 * sim.volume * modulus * eps**2
    dU_dX = _linear_energy_derivative(sim, curves, C, elasticity_rest_gradient(sim)) if gradients else None
    return energies, dU_dX, None, []
