"""``python -m starvoronoi.jobs``: serve the job protocol on stdin/stdout (see the package docstring)."""

from starvoronoi.jobs.protocol import serve
from starvoronoi.jobs.registry import JOB_KINDS

raise SystemExit(serve(JOB_KINDS))
