"""The job protocol: JSON lines in, JSON lines out (see the package docstring for the messages).

:func:`run` executes one request and reports it through an ``emit`` callable; :func:`serve` is the
process around it (``python -m starvoronoi.jobs``): requests from stdin, events on stdout, cancel
requests and SIGTERM handled while a job runs. Clients that import the backend directly (e.g. Blender
with ``starvoronoi`` importable) can call :func:`run` in a thread with their own ``emit``. Both take the
job kinds they dispatch on (:data:`~.registry.JOB_KINDS`): the transport owns no registry.
"""

import json
import os
import queue
import signal
import sys
import tempfile
import threading
import traceback
import warnings
from pathlib import Path

import numpy as np

from starvoronoi.progress import Stopped

from .context import JobContext

PROTOCOL_VERSION = 1

USER_ERRORS = (ValueError, FileNotFoundError, np.linalg.LinAlgError)
"""Exceptions reported by their message alone: bad input or a structure that cannot be solved."""


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def dumps(event):
    """One protocol line (no newline); NumPy scalars and arrays become JSON numbers and lists."""
    return json.dumps(event, default=_json_default, allow_nan=True)


def run(request, emit, stop, kinds):
    """Execute one ``run`` request, reporting ``started``, ``progress``, then ``result``, ``error`` or
    ``cancelled`` through ``emit``. Never raises for a failing job. If the job warned (``UserWarning``s, such
    as a diagram's ``DiagramDefectWarning``), the last event lists the distinct messages under ``warnings``.

    Parameters
    ----------
    request : dict
        ``{"job": id, "kind": ..., "params": {...}, "inputs": {...}, "out_dir": path or None}``.
    emit : callable
        ``emit(event_dict)``, called from this thread.
    stop : threading.Event
        Set it to cancel the job.
    kinds : mapping
        Job kind -> job function (:data:`~.registry.JOB_KINDS`).
    """
    job = request.get("job")
    # what the job warned about (e.g. a diagram with defects) goes to the client with its last event
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        try:
            kind = request.get("kind")
            if kind not in kinds:
                raise ValueError(f"unknown job kind {kind!r}; known: {sorted(kinds)}")
            out_dir = request.get("out_dir") or tempfile.mkdtemp(prefix=f"starvoronoi-{kind}-")
            context = JobContext(job, out_dir, emit, stop)
            emit({"event": "started", "job": job, "kind": kind, "out_dir": str(context.out_dir)})
            result = kinds[kind](request.get("params") or {}, request.get("inputs") or {}, context)
            last = {"event": "result", "job": job, **result}
        except Stopped as stopped:  # a JobCancelled carries what the job kept
            last = {"event": "cancelled", "job": job, **getattr(stopped, "partial", {})}
        except USER_ERRORS as error:
            last = {"event": "error", "job": job, "type": type(error).__name__, "message": str(error)}
        except Exception as error:  # a bug: the client shows the message, the traceback goes along
            text = traceback.format_exc()
            print(text, file=sys.stderr)
            last = {"event": "error", "job": job, "type": type(error).__name__,
                    "message": f"{type(error).__name__}: {error}", "traceback": text}
    notes = _warning_messages(caught)
    emit({**last, "warnings": notes} if notes else last)


def _warning_messages(caught, limit=10):
    """The distinct messages of the recorded user warnings (at most ``limit``); the others are printed to
    stderr as they would have been."""
    messages = []
    for record in caught:
        if not issubclass(record.category, UserWarning):
            print(warnings.formatwarning(record.message, record.category, record.filename, record.lineno),
                  file=sys.stderr, end="")
            continue
        text = f"{record.category.__name__}: {record.message}"
        if text not in messages and len(messages) < limit:
            messages.append(text)
    return messages


class _Server:
    """State of :func:`serve`: the job kinds, the request queue, the running job's stop flag, the event stream."""

    def __init__(self, out, kinds):
        self.out = out
        self.kinds = kinds
        self.lock = threading.Lock()
        self.requests = queue.Queue()
        self.cancelled = set()  # ids cancelled before they started
        self.current = None  # (job id, stop event) of the running job
        self.draining = threading.Event()  # shutdown: finish the queued jobs, then exit
        self.terminate = threading.Event()  # EOF or SIGTERM: stop now

    def emit(self, event):
        line = dumps(event)
        with self.lock:
            self.out.write(line + "\n")
            self.out.flush()

    def stop_current(self):
        with self.lock:
            if self.current is not None:
                self.current[1].set()

    def read(self, stream):
        """Reader thread: parse requests; cancel and shutdown act at once, runs are queued."""
        for raw in stream:
            raw = raw.strip()
            if not raw:
                continue
            try:
                request = json.loads(raw)
                if not isinstance(request, dict):
                    raise ValueError("a request must be a JSON object")
                action = request.get("request")
                if action == "run":
                    self.requests.put(request)
                elif action == "cancel":
                    with self.lock:
                        running = self.current is not None and self.current[0] == request.get("job")
                        if running:
                            self.current[1].set()
                        else:
                            self.cancelled.add(request.get("job"))
                elif action == "shutdown":
                    self.draining.set()
                else:
                    raise ValueError(f"unknown request {action!r}; use run, cancel or shutdown")
            except ValueError as error:  # json.JSONDecodeError is a ValueError
                self.emit({"event": "error", "job": None, "type": "ProtocolError",
                           "message": f"bad request {raw[:200]!r}: {error}"})
        if not self.draining.is_set():  # the client went away without a shutdown: nobody reads the results
            self.terminate.set()
            self.stop_current()

    def loop(self):
        while True:
            try:
                request = self.requests.get(timeout=0.1)
            except queue.Empty:
                if self.terminate.is_set() or self.draining.is_set():
                    return
                continue
            stop = threading.Event()
            with self.lock:
                if request.get("job") in self.cancelled or self.terminate.is_set():
                    stop.set()
                self.current = (request.get("job"), stop)
            if stop.is_set():
                self.emit({"event": "cancelled", "job": request.get("job")})
            else:
                run(request, self.emit, stop, self.kinds)
            with self.lock:
                self.current = None


def serve(kinds, stdin=None):
    """Run the protocol for the job ``kinds`` (kind -> function, :data:`~.registry.JOB_KINDS`) on this
    process's stdin and stdout until shutdown, EOF or SIGTERM.

    Anything else that writes to stdout (prints, C libraries) is sent to stderr instead, so the event
    stream stays clean. SIGTERM stops the running job at its next check (``cancelled`` event) and
    ends the process.

    Returns
    -------
    int
        Exit code 0.
    """
    out = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    server = _Server(out, kinds)

    def on_sigterm(signum, frame):
        server.terminate.set()
        if server.current is not None:
            server.current[1].set()

    signal.signal(signal.SIGTERM, on_sigterm)
    server.emit({"event": "ready", "protocol": PROTOCOL_VERSION, "pid": os.getpid()})
    stream = stdin if stdin is not None else sys.stdin
    threading.Thread(target=server.read, args=(stream,), daemon=True).start()
    server.loop()
    return 0
