"""Derivatives of a shell cell's measured mechanics with respect to its rest positions ``X`` and its thickness
``h`` (the parts of :mod:`.measure`'s chain rule below the Voronoi vertices).

Energies: the envelope theorem (``dU/dq = 0`` at equilibrium for every free dof, so ``dU/dX`` is the partial
derivative at fixed dofs: no solve).

The linear path
---------------
With ``linear=True`` the energies are the small-strain ones, ``U_k = V E(d_k) eps_k^2 / 2`` from the
homogenized elasticity tensor ``C`` (one factorization for all directions). Their derivative needs
``dC/dX``: with ``V C = min_y`` of the rest Hessian ``H`` over the fluctuations (a Schur complement), the
envelope theorem gives ``V dC_ij/dX = m_i^T (dH/dX) m_j`` for the unit-strain modes ``m_j = [W e_j, e_j]``
(``W`` the fluctuation modes). ``dH/dX`` is the total derivative of the rest Hessian (the rest configuration
moves with ``X``), a third derivative of the energy; it is contracted with ``m_i`` by a central difference of
the exact second derivatives along ``m_i``, Richardson-extrapolated (steps ``s`` and ``2 s``): that is exact
to rounding for the membrane energy (a polynomial of degree 4 in the positions, so its second derivatives are
cubic) and leaves an ``O(s^4)`` (~1e-12 relative) error in the bending part.

Thickness
---------
When the design has a thickness ``h`` (a design variable, :mod:`.parameters`), the last column of every
derivative is ``d/dh``, from the energy: the membrane stiffness is ``~ h`` and the hinge stiffness ``~ h^3``,
so ``U(q; h) = U_m(q) + U_b(q)`` at ``h`` scales as ``(h'/h) U_m + (h'/h)^3 U_b`` at ``h'``, and

    h dU/dh = U_m + 3 U_b,   h dg/dh = (g(h) + g(2 h)) / 3,   h dH/dh = (H(h) + H(2 h)) / 3

for its gradient ``g`` and Hessian ``H`` in ``q`` (exact: the two evaluations at ``h`` and ``2 h`` separate the
two powers). With these, ``dU_k/dh`` is the partial at the equilibrium (envelope theorem), ``dF_k/dh`` comes
from ``dq/dh = -H^-1 dg/dh`` (one solve per stretch test, fixed dofs held) and ``V dC_ij/dh = m_i^T (dH/dh)
m_j`` (envelope theorem, unit-strain modes ``m``), and ``drho/dh = A / a^3``.
"""

from dataclasses import replace

import numpy as np

from starvoronoi.mechanics.energy import ShellEnergy
from starvoronoi.mechanics.gauge import strain_parametrization
from starvoronoi.mechanics.solvers import Factorization

LINEAR_STEP = 1e-3
"""Strain step of the Richardson-extrapolated difference along each unit-strain mode (linear path)."""


def energy_rest_gradient(homogenization, result):
    """``dU/dX (nv, 3)`` of a converged exact-constraint stretch result (envelope theorem: no solve)."""
    energy = homogenization.shell_energy
    top = energy.topology
    pmat = strain_parametrization(result.basis)
    y, F = homogenization._split(result.dofs, pmat)
    gradient, _ = energy.rest_derivatives(y, F, pmat, top.gauge)
    return gradient


def elasticity_rest_gradient(homogenization, step=LINEAR_STEP):
    """``dC/dX (6, 6, nv, 3)``, Pa/m: derivative of the elasticity tensor w.r.t. the rest positions (module notes).

    Raises
    ------
    numpy.linalg.LinAlgError
        If the rest Hessian is singular (a mechanism).
    """
    W = homogenization.fluctuation_modes()  # (3 nf, 6)
    nv = homogenization.shell.rest_vertices.shape[0]
    modes = np.vstack([W, np.eye(6)])  # (n_dofs, 6) unit-strain modes m_j

    dC = np.zeros((6, 6, 3 * nv))
    for i in range(6):
        dC[i] = hessian_rest_contraction(homogenization, modes[:, i], modes, step).T
    dC = 0.5 * (dC + dC.transpose(1, 0, 2)) / homogenization.volume
    return dC.reshape(6, 6, nv, 3)


def hessian_rest_contraction(homogenization, q, vectors, step=LINEAR_STEP):
    """``(3 nv, k)``: ``v^T (dH/dX) q`` for each column ``v`` of ``vectors (n_dofs, k)``, ``H`` the rest Hessian
    (its total derivative: the rest configuration moves with ``X``), by the Richardson-extrapolated central
    difference along ``q`` of the exact mixed second derivatives (module notes)."""
    energy = homogenization.shell_energy
    nf = energy.n_free
    rest = homogenization._rest_free  # free positions (and for a frame its node rotations, zero at rest)
    pmat = strain_parametrization(np.eye(3))
    free_rows = (3 * energy.topology.free[:, None] + np.arange(3)).ravel()
    t_rest = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])

    def contracted(q):
        """``(3 nv, k)``: total ``d^2 U / dX dq`` at ``rest + q`` applied to every vector."""
        y = rest + q[:3 * nf].reshape(nf, 3)
        F = (pmat @ (t_rest + q[3 * nf:])).reshape(3, 3)
        _, mixed = energy.rest_derivatives(y, F, pmat, ())
        out = mixed.T @ vectors
        hessian = energy.evaluate(y, F, pmat, order=2).hessian.tocsr()
        out[free_rows] += (hessian @ vectors)[:len(free_rows)]  # the rest positions y = X move with X
        return out

    first = (contracted(step * q) - contracted(-step * q)) / (2 * step)
    second = (contracted(2 * step * q) - contracted(-2 * step * q)) / (4 * step)
    return (4.0 * first - second) / 3.0


def doubled_energy(sim):
    """The cell's :class:`ShellEnergy` at twice the thickness (module notes)."""
    return ShellEnergy(sim.shell_energy.shell, replace(sim.material, thickness=2.0 * sim.material.thickness))


def energy_thickness_derivative(sim, result):
    """``dU/dh`` (J/m) of a converged stretch result: ``(U_m + 3 U_b) / h`` (envelope theorem)."""
    pmat, _ = sim._state(result)
    y, F = sim._split(result.dofs, pmat)
    parts = sim.shell_energy.evaluate(y, F, pmat, order=0)
    return (parts.stretch + 3.0 * parts.bend) / sim.material.thickness


def F_thickness_derivative(sim, result, doubled):
    """``dF/dh (3, 3)`` (1/m) of a converged stretch result: ``dq/dh = -H^-1 dg/dh`` (module notes)."""
    pmat, fixed = sim._state(result)
    y, F = sim._split(result.dofs, pmat)
    h = sim.material.thickness
    dg = (sim.shell_energy.evaluate(y, F, pmat, order=1).gradient + doubled.evaluate(y, F, pmat, order=1).gradient)
    dg = dg / (3.0 * h)
    dg[fixed] = 0.0
    factorization = Factorization(sim.hessian(result))
    if not factorization.positive_definite:
        raise np.linalg.LinAlgError("the Hessian at the result is not positive definite")
    dq = -np.asarray(factorization.solve(dg)).ravel()
    return (pmat @ dq[3 * sim._nf:]).reshape(3, 3)


def elasticity_thickness_derivative(sim, doubled):
    """``dC/dh (6, 6)`` (Pa/m): ``m_i^T (H(h) + H(2 h)) m_j / (3 h V)`` over the unit-strain modes (module notes)."""
    modes = np.vstack([sim.fluctuation_modes(), np.eye(6)])
    pmat = strain_parametrization(np.eye(3))
    F = np.eye(3)
    hessians = [energy.evaluate(sim._rest_free, F, pmat, order=2).hessian for energy in (sim.shell_energy, doubled)]
    dC = sum(modes.T @ (H @ modes) for H in hessians) / (3.0 * sim.material.thickness * sim.volume)
    return 0.5 * (dC + dC.T)
