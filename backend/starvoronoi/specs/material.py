"""The material spec: ``{youngs_modulus = 1e9, poisson_ratio = 0.45, thickness = 3e-4, bending = "hinge"}``
(Pa, -, m; the paper's §3.3 values and its hinge bending energy are the defaults)."""

from dataclasses import dataclass

from starvoronoi._checks import choice, fail, finite, key_path, table
from starvoronoi.mechanics import Material
from starvoronoi.mechanics.material import BENDING_MODELS

MATERIAL_KEYS = ("youngs_modulus", "poisson_ratio", "thickness", "bending")
NUMBER_KEYS = MATERIAL_KEYS[:3]


@dataclass(frozen=True)
class MaterialSpec:
    """A shell material's values, checked where they were given."""

    youngs_modulus: float = 1e9
    poisson_ratio: float = 0.45
    thickness: float = 3e-4
    bending: str = "hinge"

    @classmethod
    def from_dict(cls, spec, path="material"):
        """The spec of a material table (None: the defaults)."""
        spec = table(spec, path, MATERIAL_KEYS)
        values = {key: finite(spec[key], key_path(path, key), positive=key != "poisson_ratio")
                  for key in NUMBER_KEYS if key in spec}
        if not -1 < values.get("poisson_ratio", 0.0) < 0.5:
            fail(key_path(path, "poisson_ratio"), f"must lie in (-1, 0.5), got {spec['poisson_ratio']!r}")
        if "bending" in spec:
            values["bending"] = choice(spec["bending"], key_path(path, "bending"), BENDING_MODELS)
        return cls(**values)

    def to_dict(self):
        """The table (``bending`` only when it is not the default: :meth:`Material.to_dict`)."""
        return self.material().to_dict()

    def material(self):
        """The :class:`~starvoronoi.mechanics.Material`."""
        return Material(self.youngs_modulus, self.poisson_ratio, self.thickness, self.bending)
