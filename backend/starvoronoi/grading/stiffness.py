"""Pointwise homogenized stiffness along a grading (paper Fig. 1, plot).

The stiffness "at" a site is that of the periodic material made of its metric alone: the unit cell of
the layout's lattice (:mod:`starvoronoi.periodic.lattices`) with every site carrying the site's metric,
its shell (with interface exclusion when the infill uses it), and its homogenization
(:mod:`starvoronoi.mechanics`). Two numbers per metric, both along the direction ``d`` (default the
grading axis):

- ``energy`` — ``U(d, eps)``: elastic energy per unit cell (J) of the stretch test at strain ``eps``
  (paper Fig. 1 plots it at ``eps = 0.01`` along the horizontal axis);
- ``youngs_modulus`` — ``E(d)`` from the homogenized tensor, ``1/E = (d x d) : C^-1 : (d x d)`` (Pa);
  in the linear limit ``U ≈ V E(d) eps^2 / 2`` (math.md §6).

If the lattice is rotated in the part (``SiteLayout.rotation`` ``R``), the cell is built in the
lattice's own frame: the metric's vertices become ``R^T v`` and the direction ``R^T d``.

Identical metrics (same vertices and faces) are computed once: :class:`StiffnessCache` keys results by
the metric's arrays and the settings, and can persist them to a JSON file so that an interrupted run
resumes where it stopped.
"""

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from starvoronoi.geometry.metric import Metric
from starvoronoi.mechanics import Homogenization, Material
from starvoronoi.periodic import UnitCell, lattices

from .fields import metric_key
from .layouts import LATTICE_BASES


@dataclass(frozen=True)
class StiffnessSettings:
    """How the periodic cell of one metric is built and tested.

    Attributes
    ----------
    lattice : {"sc", "bcc", "fcc"}
        Lattice of the unit cell (the layout's).
    cell_size : float
        Side of the homogenized cube cell, m (the paper's cells: 1 cm). Only the shell thickness sets a
        length scale, so this, with ``material.thickness``, fixes the relative density.
    strain : float
        Stretch-test strain ``eps``.
    direction : tuple of 3 float
        Stretch direction in the part's frame (normalized).
    rotation : tuple of 9 float
        The lattice axes in the part's frame, row-major ``(3, 3)`` (``SiteLayout.rotation``).
    material : Material
    refinement : float or None
        Shell refinement: longest edge ``refinement * cell_size``; None keeps the coarse Voronoi
        triangulation.
    exclude_self : bool
        Drop the faces between a site and its own periodic copies, as the infill's exclusion does
        (False for an infill without exclusion; an SC cell has no face left with it).
    """

    lattice: str = "bcc"
    cell_size: float = 0.01
    strain: float = 0.01
    direction: tuple = (1.0, 0.0, 0.0)
    rotation: tuple = tuple(np.eye(3).ravel())
    material: Material = field(default_factory=Material)
    refinement: float | None = 0.125
    exclude_self: bool = True

    def __post_init__(self):
        if self.lattice not in LATTICE_BASES:
            raise ValueError(f"lattice must be one of {sorted(LATTICE_BASES)}, got {self.lattice!r}")
        for name in ("cell_size", "strain"):
            value = getattr(self, name)
            if isinstance(value, bool) or not np.isscalar(value) or not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.refinement is not None and not (np.isscalar(self.refinement) and 0 < self.refinement <= 1):
            raise ValueError(f"refinement must be in (0, 1] (x cell_size) or None, got {self.refinement!r}")
        direction = np.array(self.direction, dtype=float)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.linalg.norm(direction) > 0:
            raise ValueError(f"direction must be a non-zero 3-vector, got {self.direction!r}")
        rotation = np.array(self.rotation, dtype=float).reshape(-1)
        if rotation.shape != (9,) or not np.allclose(rotation.reshape(3, 3).T @ rotation.reshape(3, 3),
                                                      np.eye(3), atol=1e-9):
            raise ValueError("rotation must be 9 numbers of an orthonormal matrix")
        if not isinstance(self.exclude_self, bool):
            raise ValueError(f"exclude_self must be True or False, got {self.exclude_self!r}")
        if not isinstance(self.material, Material):
            raise ValueError(f"material must be a Material, got {type(self.material).__name__}")
        object.__setattr__(self, "direction", tuple((direction / np.linalg.norm(direction)).tolist()))
        object.__setattr__(self, "rotation", tuple(rotation.tolist()))

    @property
    def rotation_matrix(self):
        """(3, 3) float array."""
        return np.array(self.rotation).reshape(3, 3)

    def as_dict(self):
        """Plain JSON-ready values."""
        values = asdict(self)
        values["material"] = self.material.to_dict()
        return values


@dataclass
class CellStiffness:
    """Homogenized stiffness of one metric's periodic cell.

    Attributes
    ----------
    energy : float
        ``U(d, eps)`` per unit cell, J (NaN if the computation failed).
    youngs_modulus : float
        ``E(d)``, Pa (NaN if the cell is a mechanism or the computation failed).
    converged : bool
        The stretch test's Newton solve converged.
    n_triangles : int
        Triangles of the cell's shell mesh.
    seconds : float
        Wall time of the computation.
    message : str
        Empty, or why a value is NaN.
    """

    energy: float
    youngs_modulus: float
    converged: bool
    n_triangles: int
    seconds: float
    message: str = ""


def cell_stiffness(metric, settings):
    """The stiffness of the periodic material made of one metric (module notes).

    Parameters
    ----------
    metric : Metric
        In the part's frame.
    settings : StiffnessSettings

    Returns
    -------
    CellStiffness
        ``youngs_modulus`` is NaN (with a message) when the rest Hessian is singular (a mechanism).

    Raises
    ------
    ValueError, RuntimeError
        From the unit cell or its shell (e.g. nothing left after exclusion).
    """
    start = time.perf_counter()
    rotation = settings.rotation_matrix
    local_metric = Metric(metric.vertices @ rotation, metric.faces)  # rows R^T v
    direction = rotation.T @ np.array(settings.direction)
    a = settings.cell_size
    sites = getattr(lattices, f"{settings.lattice}_sites")(a)
    cell = UnitCell(sites, local_metric, a)
    target = None if settings.refinement is None else settings.refinement * a
    shell = cell.shell_mesh(exclude_self=settings.exclude_self, target_edge_length=target)
    simulation = Homogenization(shell, settings.material)
    result = simulation.stretch(direction, settings.strain)
    message = "" if result.converged else f"stretch test did not converge: {result.message}"
    try:
        modulus = float(simulation.youngs_modulus(direction))
    except np.linalg.LinAlgError as error:
        modulus, message = float("nan"), f"no elasticity tensor: {error}"
    return CellStiffness(float(result.energy), modulus, bool(result.converged), len(shell.triangles),
                         time.perf_counter() - start, message)


class StiffnessCache:
    """Stiffness results keyed by metric and settings, optionally persisted to a JSON file.

    Parameters
    ----------
    path : str or Path, optional
        JSON file read at creation (if it exists) and rewritten after every new result, atomically
        (temporary file + rename), so an interrupted run loses at most the result being computed.
    """

    def __init__(self, path=None):
        self.path = None if path is None else Path(path)
        self._results = {}
        if self.path is not None and self.path.exists():
            try:
                stored = json.loads(self.path.read_text())
                self._results = {key: CellStiffness(**value) for key, value in stored.items()}
            except (ValueError, TypeError) as error:
                raise ValueError(f"stiffness cache {str(self.path)!r} is corrupt ({error}); delete it") from None

    def __len__(self):
        return len(self._results)

    @staticmethod
    def key(metric, settings):
        """Hex digest of the metric's arrays and the settings."""
        digest = hashlib.sha256(metric_key(metric))
        digest.update(json.dumps(settings.as_dict(), sort_keys=True).encode())
        return digest.hexdigest()

    def __contains__(self, item):
        metric, settings = item
        return self.key(metric, settings) in self._results

    def get(self, metric, settings):
        """The stiffness of ``metric``, computed (and stored) only if not known yet.

        A failed computation (``ValueError``, ``RuntimeError``) is stored as NaNs with the error as
        message rather than raised, so one bad metric does not lose the others.
        """
        key = self.key(metric, settings)
        if key not in self._results:
            start = time.perf_counter()
            try:
                self._results[key] = cell_stiffness(metric, settings)
            except (ValueError, RuntimeError) as error:
                self._results[key] = CellStiffness(float("nan"), float("nan"), False, 0,
                                                   time.perf_counter() - start, f"{type(error).__name__}: {error}")
            self._save()
        return self._results[key]

    def _save(self):
        if self.path is None:
            return
        temporary = self.path.with_name(self.path.name + ".tmp")
        temporary.write_text(json.dumps({k: asdict(v) for k, v in self._results.items()}, indent=1))
        os.replace(temporary, self.path)


def pointwise_stiffness(metrics, settings, cache=None):
    """The stiffness of every given metric, each distinct metric computed once.

    Parameters
    ----------
    metrics : sequence of Metric
        E.g. ``GradedInfill.metrics`` (one per site) or ``GradedInfill.distinct``.
    settings : StiffnessSettings
    cache : StiffnessCache, optional
        Reused and filled; a fresh in-memory cache by default.

    Returns
    -------
    list of CellStiffness
        One per metric, in order (equal metrics share one result object).
    """
    cache = StiffnessCache() if cache is None else cache
    return [cache.get(m, settings) for m in metrics]


def plot_stiffness(coordinates, energies, moduli, path, ranges=None, range_labels=None, axis_label="x",
                   title=None):
    """Save the pointwise-stiffness plot (paper Fig. 1): ``U`` and ``E(d)`` against position.

    Parameters
    ----------
    coordinates : (n,) array_like
        Position of each site along the plotted axis.
    energies, moduli : (n,) array_like
        ``U`` (J) and ``E(d)`` (Pa) of each site's metric; NaNs are left out.
    path : str or Path
        Image file (``.png``, ``.pdf``, ``.svg``).
    ranges : (K, 2) array_like, optional
        Ranges where a metric holds exactly (Eq. 20), shaded and labelled; infinite ends are cut at the
        data.
    range_labels : sequence of K str, optional
        Default ``M1 .. MK``.
    axis_label : str
    title : str, optional
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    coordinates = np.asarray(coordinates, dtype=float)
    order = np.argsort(coordinates, kind="stable")
    figure, axes = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.0), constrained_layout=True)
    for ax, values, label, colour in ((axes[0], energies, "U (J per cell)", "tab:blue"),
                                      (axes[1], moduli, "E(d) (Pa)", "tab:red")):
        values = np.asarray(values, dtype=float)[order]
        points = np.unique(np.column_stack([coordinates[order], values]), axis=0)
        points = points[np.isfinite(points[:, 1])]
        # A line where each position has one value (an axis field), markers only otherwise.
        single = len(np.unique(points[:, 0])) == len(points)
        ax.plot(points[:, 0], points[:, 1], marker="o", markersize=3, color=colour,
                linestyle="-" if single else "none")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if ranges is not None and len(coordinates):
        ranges = np.clip(np.asarray(ranges, dtype=float), coordinates.min(), coordinates.max())
        labels = range_labels or [f"M{k + 1}" for k in range(len(ranges))]
        for lo, hi in ranges:
            for ax in axes:
                ax.axvspan(lo, hi, color="0.85", zorder=0)
        # The metric names as ticks of a top axis, clear of the data.
        top = axes[0].secondary_xaxis("top")
        top.set_xticks(ranges.mean(axis=1), labels=list(labels))
        top.tick_params(length=0)
    axes[1].set_xlabel(f"site position {axis_label}")
    if title:
        figure.suptitle(title)
    figure.savefig(path, dpi=150)
    plt.close(figure)
