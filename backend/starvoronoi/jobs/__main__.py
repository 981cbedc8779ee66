"""``python -m starvoronoi.jobs``: serve the job protocol on stdin/stdout (see the package docstring)."""

from starvoronoi.jobs.protocol import serve

raise SystemExit(serve())
