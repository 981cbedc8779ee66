"""Engineering constants of a homogenized tensor ``C (6, 6)`` (Voigt order xx, yy, zz, yz, xz, xy; engineering
shear strains), shared by the shell, frame and solid homogenizations (paper §4.3): plain functions of ``C``, and
:class:`TensorMeasures`, the methods each homogenization offers through them."""

import numpy as np

from starvoronoi.mechanics.directions import unit_vector, unit_vectors

VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
"""Index pairs of the Voigt components."""


def voigt_dyad(direction):
    """``d (x) d`` in Voigt order ``(d1^2, d2^2, d3^2, d2 d3, d1 d3, d1 d2)``; ``(n, 3) -> (n, 6)`` too."""
    d = np.asarray(direction, dtype=np.float64)
    return np.stack([d[..., i] * d[..., j] for i, j in VOIGT], axis=-1)


def directional_youngs_modulus(C, directions):
    """``E(d) = 1 / ((d (x) d) : C^-1 : (d (x) d))`` for unit ``directions (3,)`` or ``(n, 3)``, in the units of ``C``.

    A uniaxial stress ``sigma d (x) d`` is the Voigt stress ``sigma voigt_dyad(d)``; its strain along ``d``
    is ``voigt_dyad(d) . C^-1 voigt_dyad(d) sigma`` (engineering shears make the dot product the contraction).
    """
    dyad, compliance = uniaxial_compliance(C, directions)
    return 1.0 / np.sum(dyad * compliance, axis=-1)


def uniaxial_compliance(C, directions):
    """``(b, C^-1 b)`` for the dyads ``b = voigt_dyad(d)`` of unit ``directions (3,)`` or ``(n, 3)``: the strain under
    a unit uniaxial stress along each ``d`` (what :func:`directional_youngs_modulus` and its gradient need)."""
    dyad = voigt_dyad(directions)
    return dyad, np.linalg.solve(C, dyad.reshape(-1, 6).T).T.reshape(dyad.shape)


def poisson_ratio(C, load, transverse):
    """``nu(d, n) = -strain along n / strain along d`` under uniaxial stress along unit ``load = d``.

    ``transverse = n`` is a unit vector perpendicular to ``load``.
    """
    along = voigt_dyad(load)
    strain = np.linalg.solve(C, along)
    return -float(voigt_dyad(transverse) @ strain) / float(along @ strain)


class TensorMeasures:
    """:meth:`youngs_modulus` and :meth:`poisson_ratio` of a homogenization's ``elasticity_tensor()``."""

    def youngs_modulus(self, directions):
        """Directional Young's modulus ``E(d)``, ``1 / E = (d (x) d) : C^-1 : (d (x) d)`` (paper §4.3), Pa.

        Parameters
        ----------
        directions : (3,) or (n, 3) array_like
            Directions (normalized here).

        Returns
        -------
        float or (n,) float array
        """
        return directional_youngs_modulus(self.elasticity_tensor(), unit_vectors(directions))

    def poisson_ratio(self, load, transverse):
        """Linear Poisson's ratio ``-strain along transverse / strain along load`` under uniaxial stress along
        ``load`` (both normalized here; e.g. ``nu_xy`` for ``load = x``, ``transverse = y``)."""
        return poisson_ratio(self.elasticity_tensor(), unit_vector(load, "load"), unit_vector(transverse, "transverse"))
