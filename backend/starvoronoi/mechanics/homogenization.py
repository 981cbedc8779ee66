"""Periodic homogenization of one shell cell: stretch tests, stiffness profiles, elasticity tensor (paper §3.4–3.5).

:class:`Homogenization` is assembled from its parts, one module each:

- :mod:`.gauge`: the stretch-test degrees of freedom ``q = [y, t]`` and ``F = Q T Q^T`` without rotation;
- :mod:`.cell_system`: the cell's energy as ``objective(q, order)`` for Newton's method, gauge and scales;
- :mod:`.linear_response`: the condensed rest Hessian, i.e. the elasticity tensor and fluctuation modes;
- :mod:`.tensors`: moduli and Poisson's ratios of a tensor (shared with the frame and the solid);
- :mod:`.stretch_tests`: nonlinear equilibria, stiffness profiles, stress-strain curves;
- :mod:`.sensitivities`: derivatives with respect to the rest positions (adjoint);
- :mod:`.stretch_results`: the result dataclasses.
"""

from starvoronoi.mechanics.sensitivities import RestSensitivities
from starvoronoi.mechanics.stretch_tests import StretchTests


class Homogenization(StretchTests, RestSensitivities):
    """Periodic homogenization of one shell cell.

    Nonlinear: :meth:`stretch`, :meth:`stiffness_profile`, :meth:`stress_strain`.
    Linear: :meth:`elasticity_tensor`, :meth:`youngs_modulus`, :meth:`poisson_ratio`. Derivatives with
    respect to the rest positions: :meth:`sensitivities`, :meth:`rest_gradient`, :meth:`hessian`,
    :meth:`mixed_hessian`.

    Parameters
    ----------
    shell : PeriodicShell or object with its attributes
        ``rest_vertices, triangles, size, periodic_source, periodic_shift``.
    material : Material
    options : NewtonOptions
        Newton settings for every stretch test.
    """
