"""What a job function gets besides its parameters: :class:`JobContext` (progress, cancellation, output
files) and :class:`JobCancelled`. Shared by the job kinds (:mod:`.kinds`) and the transport
(:mod:`.protocol`), which import it and not each other."""

from pathlib import Path

import numpy as np

from starvoronoi.progress import Progress, Stopped


class JobCancelled(Stopped):
    """Raised by a job that stopped on a cancel request (any :class:`~starvoronoi.progress.Stopped`, e.g. from
    :meth:`JobContext.check`, ends the job as ``cancelled``; this one can carry what the job kept).

    Parameters
    ----------
    partial : dict, optional
        ``{"files": ..., "summary": ...}`` of what the job kept (e.g. the best design so far), sent along
        with the ``cancelled`` event.
    """

    def __init__(self, partial=None):
        super().__init__("cancelled")
        self.partial = partial or {}


class JobContext(Progress):
    """The :class:`~starvoronoi.progress.Progress` of a job (its reports become ``progress`` events, a cancel
    request its stop) and its output directory.

    Parameters
    ----------
    job : str
        The request's id, repeated in every event.
    out_dir : Path
        Directory for the result files (created if needed).
    emit : callable
        ``emit(event_dict)``.
    stop : threading.Event
        Set when the job should stop.
    """

    def __init__(self, job, out_dir, emit, stop):
        self.job = job
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._emit = emit
        self.stop = stop

    def report(self, fraction, message, **details):
        """A ``progress`` event: ``fraction`` in [0, 1] (or None when unknown), a short message, the details."""
        event = {"event": "progress", "job": self.job, "fraction": fraction, "message": message}
        self._emit({**event, **details})

    def should_stop(self):
        """Whether a cancel request or SIGTERM arrived."""
        return self.stop.is_set()

    def save(self, name, **arrays):
        """Write ``arrays`` to ``out_dir/name.npz`` and return the path as a string."""
        path = self.out_dir / f"{name}.npz"
        np.savez(path, **arrays)
        return str(path)
