"""The degrees of freedom and energy of one periodic cell under a stretch test (see :mod:`.gauge`).

:class:`CellSystem` holds a cell's energy, its scales and gauge, and turns a stretch test into the
``objective(q, order)`` that Newton's method (:func:`~starvoronoi.mechanics.solvers.minimize`) minimizes. The
stretch tests, the linear response and the sensitivities of :class:`~starvoronoi.mechanics.Homogenization`
are built on it; :class:`~starvoronoi.mechanics.FrameHomogenization` fills the same attributes for a frame.
"""

import numpy as np

from starvoronoi.mechanics.energy import ShellEnergy
from starvoronoi.mechanics.gauge import gauge_rotation, strain_parametrization
from starvoronoi.mechanics.material import Material
from starvoronoi.mechanics.shell_cell import PeriodicShell
from starvoronoi.mechanics.solvers import NewtonOptions
from starvoronoi.mechanics.tensors import VOIGT


class CellSystem:
    """A shell cell's energy as a function of the stretch-test degrees of freedom ``q``.

    Attributes read by the parts built on it: ``shell``, ``material``, ``options``, ``shell_energy`` (with
    ``evaluate``, ``positions``, ``rest_derivatives``, ``topology``, ``n_dofs``), ``_nf`` (rows of ``y``),
    ``_rest_free (nf, 3)``, ``_energy_scale``, ``_dof_scale``, ``_gauge_dofs`` (all set by :meth:`_set_energy`).

    Parameters
    ----------
    shell : PeriodicShell or object with its attributes
        ``rest_vertices, triangles, size, periodic_source, periodic_shift``.
    material : Material
    options : NewtonOptions
        Newton settings for every stretch test.
    """

    def __init__(self, shell, material=Material(), options=NewtonOptions()):
        if not isinstance(material, Material):
            raise ValueError(f"material must be a Material, got {type(material).__name__}")
        self.shell = PeriodicShell.from_mesh(shell)
        self.material = material
        self.options = options
        energy = ShellEnergy(self.shell, material)
        a = self.shell.size
        self._set_energy(energy, self.shell.rest_vertices[energy.topology.free], material.stretch_stiffness * a**2,
                         np.concatenate([np.full(3 * energy.n_free, a), np.ones(6)]))

    def _set_energy(self, energy, rest_free, energy_scale, dof_scale):
        """The attributes the parts read (class notes) for an ``energy`` whose rows of ``y`` are at rest
        ``rest_free``; Newton's residual is scaled by ``energy_scale`` (J) and ``dof_scale`` (per dof)."""
        self.shell_energy = energy
        self._nf = len(rest_free)
        self._rest_free = rest_free
        self._energy_scale = energy_scale
        self._dof_scale = dof_scale
        self._gauge_dofs = (3 * energy.topology.gauge[:, None] + np.arange(3)).ravel()
        self._masks = {}
        self._condensation = None

    @property
    def volume(self):
        """Cell volume ``a^3``, m^3."""
        return self.shell.volume

    def _fixed_dofs(self, constraint):
        """Gauge vertex dofs, and ``T11`` when the constraint is eliminated exactly."""
        t0 = 3 * self._nf
        return np.concatenate([self._gauge_dofs, [t0]]) if constraint == "exact" else self._gauge_dofs

    def _mask(self, hessian, fixed):
        """Zero the rows and columns of ``fixed`` dofs in the CSR ``hessian`` and put their scale on the diagonal."""
        key = tuple(fixed)
        if key not in self._masks:
            is_fixed = np.zeros(hessian.shape[0], dtype=bool)
            is_fixed[fixed] = True
            row_of = np.repeat(np.arange(hessian.shape[0]), np.diff(hessian.indptr))
            zero = np.flatnonzero(is_fixed[row_of] | is_fixed[hessian.indices])
            diagonal = np.flatnonzero(is_fixed[row_of] & (row_of == hessian.indices))
            scale = self._energy_scale / self._dof_scale[row_of[diagonal]] ** 2
            self._masks[key] = (zero, diagonal, scale, is_fixed)
        zero, diagonal, scale, is_fixed = self._masks[key]
        hessian.data[zero] = 0.0
        hessian.data[diagonal] = scale
        return hessian, is_fixed

    def _split(self, q, pmat):
        """Free positions ``(nf, 3)`` and ``F`` from the dofs."""
        y = q[: 3 * self._nf].reshape(self._nf, 3)
        F = (pmat @ q[3 * self._nf :]).reshape(3, 3)
        return y, F

    def _objective(self, pmat, fixed, penalty, target):
        """``objective(q, order)`` for :func:`minimize`; ``penalty`` (J) adds ``k (T11^2 - target)^2``."""
        t0 = 3 * self._nf

        def objective(q, order):
            y, F = self._split(q, pmat)
            ev = self.shell_energy.evaluate(y, F, pmat, order)
            energy = ev.energy
            if penalty:
                c = q[t0] ** 2 - target
                energy += penalty * c * c
            if order == 0:
                return energy, None, None
            gradient = ev.gradient
            if penalty:
                gradient[t0] += 4.0 * penalty * q[t0] * c
            if order == 1:
                gradient[fixed] = 0.0
                return energy, gradient, None
            hessian = ev.hessian.tocsr()
            if penalty:
                curvature = penalty * (12.0 * q[t0] ** 2 - 4.0 * target)
                position = hessian.indptr[t0] + np.searchsorted(
                    hessian.indices[hessian.indptr[t0] : hessian.indptr[t0 + 1]], t0
                )
                hessian.data[position] += curvature
            hessian, is_fixed = self._mask(hessian, fixed)
            gradient[is_fixed] = 0.0
            return energy, gradient, hessian

        return objective

    def _regauge(self, y, F, basis):
        """The same configuration as degrees of freedom in the gauge of ``basis``: rotate, then re-anchor translations."""
        rotation, T = gauge_rotation(F, basis)
        y = y @ rotation  # each row: rotation^T y_i
        top = self.shell_energy.topology
        anchor = self._rest_free[top.gauge] - y[top.gauge]
        y = y + anchor[top.component]
        t = np.array([T[i, j] for i, j in VOIGT])
        return np.concatenate([y.ravel(), t])

    def _impose_stretch(self, q, stretch, direction):
        """``q`` with ``T11 = stretch``, every vertex following the same extra affine map ``I + delta d d^T``.

        Changing ``T11`` alone would move each periodic image by ``delta a`` relative to its
        source and tear the elements that cross the cell boundary (a short crossing edge
        by far more than the strain); an affine change of all positions keeps them intact.
        """
        t0 = 3 * self._nf
        top = self.shell_energy.topology
        delta = stretch - q[t0]
        offset = self._rest_free - self._rest_free[top.gauge][top.component]  # from the component's fixed vertex
        q = np.array(q, dtype=np.float64)
        q[:t0] += delta * np.outer(offset @ direction, direction).ravel()
        q[t0] = stretch
        return q
    def elastic_energy(self, x, F=np.eye(3)):
        """Stretching and bending energy ``(stretch, bend)`` (J) of an arbitrary configuration.

        Parameters
        ----------
        x : (nv, 3) array_like
            Positions of all mesh vertices; only the free vertices' are read, the images
            follow from ``F``.
        F : (3, 3) array_like
            Deformation gradient of the lattice vectors.
        """
        x = np.asarray(x, dtype=np.float64)
        y = x[self.shell_energy.topology.free]
        ev = self.shell_energy.evaluate(y, np.asarray(F, dtype=np.float64), strain_parametrization(np.eye(3)), order=0)
        return ev.stretch, ev.bend
