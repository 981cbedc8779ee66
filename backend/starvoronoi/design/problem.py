"""A design problem: design space, objective, material and mesh settings; ``evaluate(z)`` for the optimizer.

The total derivative (paper Eq. 12) is assembled here: residual partials (:mod:`.objectives`) times the
measured quantities' design derivatives (:mod:`.measure`) times the unit-box scale
(:class:`~starvoronoi.design.parameters.DesignSpace`).
"""

from dataclasses import dataclass

import numpy as np

from starvoronoi.design.measure import MeshSettings, measure
from starvoronoi.design.optimize import Evaluation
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
                       needs_F=objective.needs_F and gradients, gradients=gradients, options=self.options)

    def residual_jacobian(self, residuals, measurements):
        """``dr/dp (m, n_p)`` (chain rule through the measured energies and deformation gradients)."""
        jacobian = residuals.dr_dU @ measurements.dU_dp
        if residuals.dr_dF is not None:
            jacobian = jacobian + np.einsum("mkab,kabp->mp", residuals.dr_dF, measurements.dF_dp)
        return jacobian

    def evaluate(self, z):
        """:class:`Evaluation` (objective, ``dL/dz``, residuals, ``dr/dz``) at unit-box variables ``z``.

        Raises
        ------
        EvaluationError
            When the design's mechanics cannot be evaluated.
        """
        design = self.space.from_unit(z)
        measurements = self.measure(design)
        residuals = self.objective.residuals(measurements.energies, measurements.F)
        jacobian = self.space.unit_gradient(self.residual_jacobian(residuals, measurements), design)
        return Evaluation(objective=residuals.value, gradient=2.0 * residuals.r @ jacobian, residuals=residuals.r,
                          jacobian=jacobian, data=measurements)
