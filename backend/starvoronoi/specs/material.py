"""The material spec: ``{youngs_modulus = 1e9, poisson_ratio = 0.45, thickness = 3e-4}`` (Pa, -, m; the
paper's §3.3 values are the defaults)."""

from dataclasses import asdict, dataclass

from starvoronoi._checks import fail, finite, key_path, table
from starvoronoi.mechanics import Material

MATERIAL_KEYS = ("youngs_modulus", "poisson_ratio", "thickness")


@dataclass(frozen=True)
class MaterialSpec:
    """A shell material's values, checked where they were given."""

    youngs_modulus: float = 1e9
    poisson_ratio: float = 0.45
    thickness: float = 3e-4

    @classmethod
    def from_dict(cls, spec, path="material"):
        """The spec of a material table (None: the defaults)."""
        spec = table(spec, path, MATERIAL_KEYS)
        values = {key: finite(spec[key], key_path(path, key), positive=key != "poisson_ratio") for key in spec}
        if not -1 < values.get("poisson_ratio", 0.0) < 0.5:
            fail(key_path(path, "poisson_ratio"), f"must lie in (-1, 0.5), got {spec['poisson_ratio']!r}")
        return cls(**values)

    def to_dict(self):
        return asdict(self)

    def material(self):
        """The :class:`~starvoronoi.mechanics.Material`."""
        return Material(self.youngs_modulus, self.poisson_ratio, self.thickness)
