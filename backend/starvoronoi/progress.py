"""One progress/cancel interface for every long run: ``report(fraction, message, **details)`` + ``should_stop()``.

Grading runs, design runs, sweeps, solids, validations and the background jobs all take a
:class:`Progress` (``progress=None``: :data:`SILENT`, which reports nothing and never stops)::

    run_grading(config, "out/", progress=Callbacks(lambda fraction, message, **details: print(message)))

- ``report(fraction, message, **details)``: ``fraction`` of the whole run done, in [0, 1] and never
  decreasing during one run (``None`` when unknown); ``message`` one short line for the user; ``details``
  JSON scalars a reader may use (``step`` and ``total`` for runs made of counted steps, ``iteration`` and
  ``objective`` for design runs). The jobs send them along in their ``progress`` events.
- ``should_stop()``: polled between steps; True asks the run to stop at the next one. A run that can stop
  cleanly returns what it kept (status ``"stopped"``, resumable where the run checkpoints); one that
  cannot hand anything back raises :class:`Stopped` (:meth:`Progress.check`).

Adapters: :class:`Callbacks` (two plain functions), :class:`PrintedLines` (the command line's progress
lines), :class:`Bar` (a ``tqdm`` bar); ``starvoronoi.jobs.JobContext`` is one too (its reports become the
protocol's ``progress`` events, its stop flag is the cancel request).
"""

import sys
from dataclasses import dataclass
from typing import Callable


class Stopped(Exception):
    """A run stopped on a ``should_stop()`` request before it had a result to return."""

    def __init__(self, message="stopped"):
        super().__init__(message)


class Progress:
    """Where a long run reports progress and learns that it should stop. This base reports nothing and never
    stops; subclasses override :meth:`report` and/or :meth:`should_stop`."""

    def report(self, fraction, message, **details):
        """``fraction`` in [0, 1] (or None) of the run done, a short ``message``, JSON-scalar ``details``."""

    def should_stop(self):
        """Whether the run should stop at its next step."""
        return False

    def check(self):
        """Raise :class:`Stopped` if the run should stop (for runs with nothing to return when stopped)."""
        if self.should_stop():
            raise Stopped()


SILENT = Progress()
"""Reports nothing, never stops: the default of every run."""


def as_progress(progress):
    """``progress``, or :data:`SILENT` for None."""
    return SILENT if progress is None else progress


@dataclass(frozen=True)
class Callbacks(Progress):
    """A :class:`Progress` from plain functions: ``on_report(fraction, message, **details)``, ``stop() -> bool``."""

    on_report: Callable | None = None
    stop: Callable | None = None

    def report(self, fraction, message, **details):
        if self.on_report is not None:
            self.on_report(fraction, message, **details)

    def should_stop(self):
        return self.stop is not None and bool(self.stop())


@dataclass(frozen=True)
class PrintedLines(Progress):
    """The command line's progress: one line per report, ``[step/total] message`` when the run counts steps
    (``message`` alone otherwise), on ``file`` (default: stderr at the time of the report)."""

    file: object = None

    def report(self, fraction, message, **details):
        counted = f"[{details['step']}/{details['total']}] " if "step" in details and "total" in details else ""
        print(counted + message, file=self.file or sys.stderr, flush=True)


class Bar(Progress):
    """A ``tqdm`` progress bar on stderr over the ``total`` steps of the reports' details (``step`` done so
    far); it closes itself at the last step."""

    def __init__(self, unit="step"):
        self.unit = unit
        self._bar = None

    def report(self, fraction, message, **details):
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(total=details["total"], unit=self.unit, file=sys.stderr)
        self._bar.update(details["step"] - self._bar.n)
        if details["step"] >= details["total"]:
            self._bar.close()
            self._bar = None
