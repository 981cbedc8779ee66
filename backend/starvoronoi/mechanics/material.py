"""Shell material: Young's modulus, Poisson's ratio and thickness (paper §3.3, math.md §6)."""

from dataclasses import dataclass

from starvoronoi._checks import real_number

BENDING_MODELS = ("hinge", "kirchhoff")
"""``hinge``: the paper's hinge energy (the default, for reproduction); ``kirchhoff``: hinges weighted so that
cylindrical bending costs the Kirchhoff plate's ``D kappa^2 / 2`` per area (:attr:`Material.bending`)."""


@dataclass(frozen=True)
class Material:
    """An isotropic, linearly elastic (StVK) shell material.

    Parameters
    ----------
    youngs_modulus : float
        Young's modulus ``E`` in Pa; the paper uses 1 GPa.
    poisson_ratio : float
        Poisson's ratio ``nu``, in ``(-1, 0.5)``; the paper uses 0.45.
    thickness : float
        Shell thickness ``h`` in m; the paper uses 0.3 mm.
    bending : str
        The bending energy, one of :data:`BENDING_MODELS`. ``"hinge"`` (default) is the paper's,
        ``k_b 3 L^2 / A (theta - theta_rest)^2``: three times the Kirchhoff plate on a cylinder of an
        equilateral mesh, 3 to 5 times on irregular ones. ``"kirchhoff"`` weighs each hinge by its rest
        geometry so that a cylindrical bending, averaged over its directions, costs the plate's
        ``D kappa^2 / 2`` per area on any triangulation (exactly in every direction on an equilateral mesh);
        see ``_shell_kernels._kirchhoff_hinge_weight``. Doubly curved bending stays a hinge energy's
        (not the plate's ``nu`` dependence).

    Raises
    ------
    ValueError
        If a value is not finite, ``E <= 0``, ``h <= 0``, ``nu`` is outside ``(-1, 0.5)`` or ``bending`` is not
        one of :data:`BENDING_MODELS`.
    """

    youngs_modulus: float = 1e9
    poisson_ratio: float = 0.45
    thickness: float = 3e-4
    bending: str = "hinge"

    def __post_init__(self):
        for name in ("youngs_modulus", "poisson_ratio", "thickness"):
            object.__setattr__(self, name, real_number(getattr(self, name), name, "a finite number"))
        if self.youngs_modulus <= 0:
            raise ValueError(f"youngs_modulus must be positive, got {self.youngs_modulus}")
        if self.thickness <= 0:
            raise ValueError(f"thickness must be positive, got {self.thickness}")
        # Outside (-1, 1/2) the isotropic material has no positive-definite energy.
        if not -1.0 < self.poisson_ratio < 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {self.poisson_ratio}")
        if not isinstance(self.bending, str) or self.bending not in BENDING_MODELS:
            raise ValueError(f"bending must be one of {', '.join(map(repr, BENDING_MODELS))}, got {self.bending!r}")

    def to_dict(self):
        """The fields as a dict; ``bending`` only when it is not the paper's hinge energy (so that the tables and
        cache keys of default materials stay what they were before the option)."""
        out = {"youngs_modulus": self.youngs_modulus, "poisson_ratio": self.poisson_ratio, "thickness": self.thickness}
        if self.bending != "hinge":
            out["bending"] = self.bending
        return out

    @property
    def stretch_stiffness(self):
        """``k_s = E h / (2 (1 - nu^2))`` in N/m (paper Eq. 5)."""
        return self.youngs_modulus * self.thickness / (2.0 * (1.0 - self.poisson_ratio**2))

    @property
    def flexural_rigidity(self):
        """The Kirchhoff plate's ``D = E h^3 / (12 (1 - nu^2))`` in J (cylindrical bending: ``D kappa^2 / 2`` per area)."""
        return self.youngs_modulus * self.thickness**3 / (12.0 * (1.0 - self.poisson_ratio**2))

    @property
    def bending_stiffness(self):
        """``k_b = E h^3 / (24 (1 - nu^2)) = D / 2`` in J (paper Eq. 7), the hinge energy's coefficient.

        As the paper (and Grinspun et al. 2003, whose ``|e| / h_e`` is the ``3 L^2 / A`` weight)
        has it. The hinge sum then tends to ``k_b (12 H^2 - 8 K)`` per area on an inscribed
        equilateral mesh in any orientation: ``D (2H)^2 / 2`` on a sphere, but ``3 D kappa^2 / 2``,
        three times the plate, on a cylinder (so does a ruled grid bent across its rulings;
        ``tests/test_mechanics_bending.py``).
        Kept so that results reproduce the paper's; walls are stiffer in bending than a
        Kirchhoff plate of thickness ``h``.
        """
        return 0.5 * self.flexural_rigidity
