"""Background jobs: one small protocol between a client (the Blender add-on) and the backend.

Start ``python -m starvoronoi.jobs``; it prints ``{"event": "ready", "protocol": 1, "pid": ...}`` and
then reads requests, one JSON object per line, from stdin::

    {"request": "run", "job": "j1", "kind": "unit_cell", "params": {...}, "inputs": {...}, "out_dir": "/tmp/x"}
    {"request": "cancel", "job": "j1"}
    {"request": "shutdown"}     # finish the queued jobs, then exit (EOF without it: stop at once)

and writes events, one JSON object per line, to stdout (nothing else is ever written there)::

    {"event": "started",   "job": "j1", "kind": "unit_cell", "out_dir": "/tmp/x"}
    {"event": "progress",  "job": "j1", "fraction": 0.4, "message": "...", ...}   # fraction may be null
    {"event": "result",    "job": "j1", "files": {"mesh": "/tmp/x/mesh.npz"}, "summary": {...}}
    {"event": "error",     "job": "j1", "type": "ValueError", "message": "..."}   # + "traceback" for bugs
    {"event": "cancelled", "job": "j1"}

Each run ends with exactly one of ``result``, ``error``, ``cancelled``; it has ``"warnings": ["...", ...]``
when the job warned (e.g. a diagram with open cells: ``DiagramDefectWarning``). Arrays travel in ``.npz`` files:
``inputs`` name archives the client wrote, ``files`` name archives the job wrote into ``out_dir`` (a fresh
temporary directory when omitted). ``params`` are JSON values: the specs of :mod:`starvoronoi.specs` and the
parameters listed on each job function in :mod:`.kinds` (unknown keys are errors). Jobs run one at a
time; a cancel request, EOF on stdin or SIGTERM makes the running job stop at its next check and report
``cancelled``. Lengths are in metres, energies in J, stresses in Pa.

Job kinds (:data:`JOB_KINDS` of :mod:`.registry`, parameters on each function of :mod:`.kinds`):
``unit_cell`` (periodic cell shell, tiled), ``stretch`` (deformed positions per strain step), ``profile``
(stiffness profile over directions), ``infill`` (bounded or graded diagram of a mesh domain), ``grade`` (a
grading configuration, a file or a dict, :mod:`starvoronoi.grading`), ``optimize`` (a design run,
:mod:`starvoronoi.design`; its ``cancelled`` event carries the best design so far and the run resumes with
``resume``), ``catalog_map`` (a catalog's property maps and designs), ``catalog_cell`` (one catalog design's
cell, :mod:`starvoronoi.catalog`). Progress events
come from :class:`JobContext`, the job's :class:`starvoronoi.progress.Progress`.
"""

from .context import JobCancelled, JobContext
from .protocol import PROTOCOL_VERSION, run, serve
from .registry import JOB_KINDS

__all__ = ["JOB_KINDS", "PROTOCOL_VERSION", "JobCancelled", "JobContext", "run", "serve"]
