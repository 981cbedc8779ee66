"""A design problem: design space, objective, material and mesh settings; ``evaluate(z)`` for the optimizer.

The total derivative (paper Eq. 12) is assembled here: residual partials (:mod:`.objectives`) times the
measured quantities' design derivatives (:mod:`.measure`) times the unit-box scale
(:class:`~starvoronoi.design.parameters.DesignSpace`).
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi.design.density import Structure, hinge
from starvoronoi.design.measure import MeshSettings, measure
from starvoronoi.design.optimize import ConstrainedParts, Evaluation
from starvoronoi.mechanics import Material, NewtonOptions


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """What to optimize.

    Attributes
    ----------
    space : DesignSpace
    objective : Objective
    material : Material
    mesh : MeshSettings
    options : NewtonOptions
    """

    space: object
    objective: object
    material: Material = Material()
    mesh: MeshSettings = MeshSettings()
    options: NewtonOptions = NewtonOptions()

    def measure(self, design, gradients=True, linear=None):
        """:func:`measure` of the objective's stretch tests at a design (``linear`` overrides the objective's path)."""
        objective = self.objective
        linear = objective.linear if linear is None else linear
        return measure(self.space, design, objective.curves, self.material, self.mesh, linear=linear,
                       needs_F=objective.needs_F and gradients, gradients=gradients, options=self.options,
                       tensor=objective.needs_tensor, strength=objective.strength)

    def residual_jacobian(self, residuals, measurements):
        """``dr/dp (m, n_p)`` (chain rule through the measured energies and deformation gradients)."""
        jacobian = residuals.dr_dU @ measurements.dU_dp
        if residuals.dr_dF is not None:
            jacobian = jacobian + np.einsum("mkab,kabp->mp", residuals.dr_dF, measurements.dF_dp)
        return jacobian

    def structure(self, measurements):
        """What the terms see of the measured design (:class:`~.density.Structure`)."""
        strength = None if measurements.strength is None else measurements.strength.value
        return Structure(measurements.density, measurements.C, self.material, strength)

    @staticmethod
    def term_jacobian(term_residuals, measurements):
        """``dr/dp (m, n_p)`` of a term through the density and the elasticity tensor."""
        m = measurements
        block = np.outer(term_residuals.dr_drho, m.density_dp)
        if m.dC_dp is not None:
            block = block + np.einsum("mij,ijp->mp", term_residuals.dr_dC, m.dC_dp)
        if term_residuals.dr_dstrength is not None:
            block = block + np.outer(term_residuals.dr_dstrength, m.strength_dp)
        return block

    def residuals(self, measurements, constraint_hinges=True):
        """``(r, dr/dp)``: the stretch tests' residuals, then the objective's terms' (:mod:`.density`), then
        (unless ``constraint_hinges`` is False) its constraints' squared hinges; the Jacobian is None for
        measurements without gradients."""
        m = measurements
        own = self.objective.residuals(m.energies, m.F)
        structure = self.structure(m)
        terms = list(self.objective.terms)
        if constraint_hinges:
            terms += [hinge(c) for c in self.objective.constraints]
        terms = [term(structure) for term in terms]
        r = np.concatenate([own.r] + [t.r for t in terms])
        if m.dU_dp is None:
            return r, None
        return r, np.vstack([self.residual_jacobian(own, m)] + [self.term_jacobian(t, m) for t in terms])

    def constraint_values(self, measurements):
        """``(c, dc/dp)`` of the objective's constraints (``c <= 0`` where they hold; Jacobian None without
        gradients)."""
        m = measurements
        values = [c.values(self.structure(m)) for c in self.objective.constraints]
        c = np.concatenate([v.r for v in values])
        if m.dU_dp is None:
            return c, None
        return c, np.vstack([self.term_jacobian(v, m) for v in values])

    def evaluate(self, z):
        """:class:`Evaluation` (objective, ``dL/dz``, residuals, ``dr/dz``) at unit-box variables ``z``.

        Raises
        ------
        EvaluationError
            When the design's mechanics cannot be evaluated.
        """
        design = self.space.from_unit(z)
        measurements = self.measure(design)
        r, dr_dp = self.residuals(measurements)
        jacobian = self.space.unit_gradient(dr_dp, design)
        constrained = None
        if self.objective.constraints:
            own, own_dp = self.residuals(measurements, constraint_hinges=False)
            c, dc_dp = self.constraint_values(measurements)
            constrained = ConstrainedParts(float(own @ own), 2.0 * own @ self.space.unit_gradient(own_dp, design),
                                           c, self.space.unit_gradient(dc_dp, design))
        return Evaluation(objective=float(r @ r), gradient=2.0 * r @ jacobian, residuals=r, jacobian=jacobian,
                          data=measurements, constrained=constrained)
