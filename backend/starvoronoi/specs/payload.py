"""Job payloads (plain JSON values, :mod:`starvoronoi.jobs`) read through the specs: the functions the job kinds
call. Unknown keys are refused so that a typo in a client never silently falls back to a default.

``params`` of a job hold a ``cell`` (:mod:`.cell`), a ``material`` (:mod:`.material`), metric specs
(:mod:`.metric`), a ``layout`` and a ``field`` (:mod:`.grading`).
"""

import numpy as np

from starvoronoi._checks import boolean, finite, key_path, table, vector as _vector

from .cell import CellSpec
from .material import MaterialSpec
from .metric import MetricSpec


def take(spec, name, allowed):
    """``spec`` as a dict after checking that it has no key outside ``allowed`` (None: empty)."""
    return table(spec, name, allowed)


def number(spec, key, default, name, positive=False, integer=False):
    """A finite number from ``spec[key]`` (``default`` when missing; a missing key without one is refused)."""
    return finite(spec.get(key, default), key_path(name, key), positive=positive, integer=integer)


def flag(spec, key, default, name):
    """A boolean from ``spec[key]``."""
    return boolean(spec.get(key, default), key_path(name, key))


def vector(value, length, name):
    """A float array of ``length`` finite entries."""
    return np.array(_vector(value, name, length))


def metrics_from_spec(spec, n_sites, name="metric"):
    """``n_sites`` metrics of one metric spec; random parts drawn per site (the same object repeated when
    nothing is random)."""
    return built_metrics(MetricSpec.from_dict(spec, name), n_sites, name)


def built_metrics(metric, n_sites, name="metric"):
    """``metric.build(n_sites)`` (a :class:`MetricSpec`), a ``ValueError`` prefixed by ``name``."""
    try:
        return metric.build(n_sites)
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from None


def metric_from_spec(spec, name="metric"):
    """One metric from a metric spec (random parts drawn once, seeded)."""
    return metrics_from_spec(spec, 1, name)[0]


def cell_sites(spec):
    """Site positions ``(n, 3)`` (m) and the cell size of a cell spec."""
    cell = CellSpec.from_dict(spec)
    return cell.site_positions(), cell.size


def cell_from_spec(spec):
    """The :class:`UnitCell` of a cell spec."""
    return CellSpec.from_dict(spec).cell()


def shell_from_spec(spec, tiles=1):
    """``(cell, shell)`` of a cell spec (:meth:`CellSpec.shell`)."""
    return CellSpec.from_dict(spec).shell(tiles)


def material_from_spec(spec):
    """The :class:`Material` of a material spec (defaults: the paper's)."""
    return MaterialSpec.from_dict(spec).material()
