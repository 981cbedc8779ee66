"""``sv.Solid``: a closed, outward-oriented triangle mesh of a printable part, its files and its report."""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from manifold3d import Manifold

from starvoronoi._checks import positive_number

from . import export
from .mesh import checked, from_manifold, shells, signed_volume, to_manifold

FACING = np.cos(np.radians(30))
"""A ray from the surface counts for the smallest channel only if it meets a face turned towards it
within 30 degrees (the opposite wall of a channel), not a wall at a corner it starts next to."""

MAX_RAYS = 4000
"""Most triangles (evenly spread over the list) whose rays measure walls and channels in the report."""


@dataclass
class Solid:
    """A printable solid (api.md, "Printable solids").

    Attributes
    ----------
    vertices : (nv, 3) float64
        m.
    triangles : (nt, 3) int64
        Outward oriented; one closed 2-manifold.
    cell_size : float or None
        ``a`` for a cell solid (the cube ``[-a/2, a/2]^3``), None for blocks and infills.
    thickness, chamfer : float
        Wall thickness and chamfer leg it was built with (m).
    region_volume : float
        Volume of the cell, block or part (the relative density's denominator), m^3.
    density_estimate : float or None
        The thin-shell estimate ``area x thickness / region volume`` the report compares with.
    bounds : ((3,), (3,))
        The box the solid was cut to (its cut faces lie on its sides).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    cell_size: float | None
    thickness: float
    chamfer: float
    region_volume: float
    density_estimate: float | None = None
    bounds: tuple = field(default=None, repr=False)

    def __repr__(self):
        return (f"Solid({len(self.vertices)} vertices, {len(self.triangles)} triangles, volume "
                f"{self.volume:.6g} m^3, cell_size {self.cell_size})")

    @cached_property
    def volume(self):
        """Enclosed volume, m^3 (exact for the mesh: divergence theorem)."""
        return signed_volume(self.vertices, self.triangles)

    @property
    def relative_density(self):
        """Solid volume / region volume."""
        return self.volume / self.region_volume

    def save(self, path, unit="mm"):
        """Write ``.stl`` (binary), ``.3mf`` (unit declared), ``.obj`` or ``.ply`` with coordinates in
        ``unit`` (``"mm"`` by default, what slicers assume for STL; also ``"m"``, ``"cm"``, ``"um"``, ``"in"``)."""
        export.save(path, self.vertices, self.triangles, unit)

    @cached_property
    def _shells(self):
        return shells(self.vertices, self.triangles)

    def report(self):
        """What a printer person checks first (like Blender's 3D-Print Toolbox).

        Returns
        -------
        dict
            ``volume`` (m^3), ``relative_density`` (exact volume / cell, block or part volume),
            ``relative_density_estimate`` (the thin-shell ``area x h`` estimate) and
            ``estimate_difference`` (estimate / exact - 1), ``thickness``, ``thinnest_wall`` and
            ``smallest_channel`` (m, measured by rays from the triangles, module notes of
            :mod:`starvoronoi.solid`), ``bodies``, ``trapped_voids`` (closed cavities: resin or powder
            stays inside) with ``void_volumes``, ``watertight`` (True: checked when built),
            ``vertices``, ``triangles``, ``size`` (bounding box, m) and ``message`` (the same in words).
        """
        labels, volumes = self._shells
        voids = volumes[volumes < 0]
        wall, channel = self._ray_measures()
        report = {
            "volume": self.volume,
            "relative_density": self.relative_density,
            "relative_density_estimate": self.density_estimate,
            "estimate_difference": (None if self.density_estimate is None
                                    else self.density_estimate / self.relative_density - 1),
            "thickness": self.thickness,
            "chamfer": self.chamfer,
            "thinnest_wall": wall,
            "smallest_channel": channel,
            "bodies": int(np.sum(volumes > 0)),
            "trapped_voids": len(voids),
            "void_volumes": sorted((-voids).tolist()),
            "watertight": True,
            "vertices": len(self.vertices),
            "triangles": len(self.triangles),
            "size": (self.vertices.max(axis=0) - self.vertices.min(axis=0)).tolist(),
        }
        report["message"] = _message(report)
        return report

    def _ray_measures(self):
        """``(thinnest wall, smallest channel)``: the shortest inward ray from a triangle's centroid to
        the surface, and the shortest outward one that meets a face turned towards it (module notes);
        triangles on the sides of :attr:`bounds` (cut faces) are left out."""
        body = to_manifold(self.vertices, self.triangles)
        t = self.vertices[self.triangles]
        normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        area = np.linalg.norm(normal, axis=1)
        centre = t.mean(axis=1)
        candidates = area > 1e-6 * np.max(area)
        if self.bounds is not None:
            tol = 1e-9 * np.max(self.bounds[1] - self.bounds[0])
            cut = np.any(np.all(np.abs(t - self.bounds[0]) <= tol, axis=1)
                         | np.all(np.abs(t - self.bounds[1]) <= tol, axis=1), axis=1)
            candidates &= ~cut
        which = np.flatnonzero(candidates)
        which = which[np.linspace(0, len(which) - 1, min(MAX_RAYS, len(which))).astype(int)]
        reach = float(np.max(self.vertices.max(axis=0) - self.vertices.min(axis=0)))
        start = 1e-7 * self.thickness
        wall, channel = np.inf, np.inf
        for i in which:
            n = normal[i] / area[i]
            hits = body.ray_cast(centre[i] - start * n, centre[i] - reach * n)
            if hits:
                wall = min(wall, hits[0].distance * reach + start)
            hits = body.ray_cast(centre[i] + start * n, centre[i] + reach * n)
            if hits and np.dot(hits[0].normal, n) <= -FACING:
                channel = min(channel, hits[0].distance * reach + start)
        return (None if wall == np.inf else float(wall)), (None if channel == np.inf else float(channel))

    def with_drain_holes(self, diameter, direction=(0.0, 0.0, -1.0)):
        """A copy with a straight hole of ``diameter`` (m) drilled from every trapped void out of the part
        along ``direction`` (down by default: the resin or powder runs out). The hole also opens every
        void it passes; voids it misses get their own. ``ValueError`` for a bad diameter or direction."""
        d = positive_number(diameter, "drain hole diameter (m)")
        direction = np.asarray(direction, dtype=float)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.any(direction):
            raise ValueError(f"direction must be a nonzero 3-vector, got {direction!r}")
        direction = direction / np.linalg.norm(direction)
        body = to_manifold(self.vertices, self.triangles)
        length = 2 * float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))
        for _ in range(len(self.triangles)):  # each pass opens at least one void
            labels, volumes = shells(*from_manifold(body))
            v, t = from_manifold(body)
            void_ids = np.flatnonzero(volumes < 0)
            if len(void_ids) == 0:
                break
            centre = v[np.unique(t[labels == void_ids[0]])].mean(axis=0)
            body = body - _drill(centre, direction, d, length)
        v, t = checked(*from_manifold(body))
        return Solid(v, t, self.cell_size, self.thickness, self.chamfer, self.region_volume,
                     self.density_estimate, self.bounds)


def _drill(start, direction, diameter, length):
    """A 16-sided cylinder from ``start`` along ``direction`` over ``length``."""
    rod = Manifold.cylinder(length, diameter / 2, diameter / 2, 16)  # along +z from the origin
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = np.linalg.norm(axis), float(z @ direction)
    if s < 1e-12:
        rotation = np.diag([1.0, 1.0, 1.0]) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = axis / s
        cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rotation = np.eye(3) + s * cross + (1 - c) * cross @ cross
    matrix = np.hstack([rotation, start[:, None]])
    return rod.transform(matrix)


def _message(r):
    mm = 1e3
    lines = [f"relative density {r['relative_density']:.4f} (exact solid volume {r['volume'] * mm**3:.4g} mm^3)"]
    if r["relative_density_estimate"] is not None:
        lines.append(f"thin-shell estimate area x h: {r['relative_density_estimate']:.4f} "
                     f"({100 * r['estimate_difference']:+.2f} % against the exact volume)")
    if r["thinnest_wall"] is not None:
        lines.append(f"thinnest wall {r['thinnest_wall'] * mm:.3g} mm (walls built {r['thickness'] * mm:.3g} mm)")
    lines.append("smallest hole or channel " + ("none found" if r["smallest_channel"] is None
                                                 else f"{r['smallest_channel'] * mm:.3g} mm"))
    lines.append(f"{r['bodies']} bod{'y' if r['bodies'] == 1 else 'ies'}"
                 + ("" if r["bodies"] == 1 else ": the part falls apart into separate pieces"))
    if r["trapped_voids"]:
        lines.append(f"{r['trapped_voids']} trapped voids (closed cells): resin or powder stays inside; "
                     "use drain_holes=DIAMETER (Solid.with_drain_holes) or print with interface exclusion")
    else:
        lines.append("no trapped voids")
    return "\n".join(lines)
