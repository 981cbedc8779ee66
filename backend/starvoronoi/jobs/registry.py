"""The job registry: kind name -> job function (:mod:`.kinds`), what ``python -m starvoronoi.jobs`` serves.

The transport (:mod:`.protocol`) owns no registry: :func:`~.protocol.run` and :func:`~.protocol.serve` take
the mapping they dispatch on. :data:`JOB_KINDS` is read-only; a client with kinds of its own passes
``{**JOB_KINDS, "mine": function}`` (a function ``(params, inputs, context) -> {"files", "summary"}``).
"""

from types import MappingProxyType

from .kinds import catalog_cell, catalog_map, grade, infill, optimize, printable, profile, stretch, unit_cell

JOB_KINDS = MappingProxyType({
    "unit_cell": unit_cell,
    "printable": printable,
    "stretch": stretch,
    "profile": profile,
    "infill": infill,
    "grade": grade,
    "optimize": optimize,
    "catalog_map": catalog_map,
    "catalog_cell": catalog_cell,
})
"""Job kind -> function (read-only)."""
