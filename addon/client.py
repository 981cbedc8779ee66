"""The client side of the job protocol (``starvoronoi.jobs``); no ``bpy`` here.

A :class:`Job` runs one request either in a separate backend process (``python -m starvoronoi.jobs`` in
the interpreter configured in the add-on preferences) or, for small jobs when ``starvoronoi`` imports in
Blender's own Python, in a thread of this process. Events arrive on reader threads and wait in a queue;
:meth:`Job.poll` (called from a modal operator's timer, or in a loop in background mode) consumes them on
the caller's thread, so Blender data is only ever touched there and the UI never blocks.
"""

import collections
import itertools
import json
import os
import queue
import subprocess
import sys
import threading
import time

PROTOCOL_VERSION = 1
"""The ``starvoronoi.jobs`` protocol version this client speaks."""

CANCEL_GRACE = 5.0
"""Seconds a job may take to honour a cancel request before it gets SIGTERM, and again before SIGKILL."""

RUNNING, DONE, ERROR, CANCELLED = "running", "done", "error", "cancelled"

_ids = itertools.count(1)


def backend_environment(backend_path):
    """The environment of a backend process: ours, with ``backend_path`` (if any) first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    if backend_path:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (backend_path, env.get("PYTHONPATH")) if p)
    return env


def in_process_backend(backend_path=""):
    """The ``starvoronoi.jobs`` module if it imports in this interpreter (after adding ``backend_path``), else None."""
    if backend_path and backend_path not in sys.path:
        sys.path.insert(0, backend_path)
    try:
        import starvoronoi.jobs as jobs
    except ImportError:
        return None
    return jobs


class Job:
    """One job: its state, progress, and result, updated by :meth:`poll`.

    Attributes
    ----------
    kind : str
    state : str
        ``"running"``, ``"done"``, ``"error"`` or ``"cancelled"``.
    fraction : float or None
        Last reported progress in [0, 1].
    message : str
        Last progress message.
    result : dict
        ``{"files": {...}, "summary": {...}}`` once done (a cancelled job may carry a partial one).
    error : str
        What went wrong, for the user.
    warnings : list of str
        What the backend warned about while the job ran (e.g. a diagram with open cells).
    """

    def __init__(self, kind, params, inputs=None, out_dir=None):
        self.id = f"job{next(_ids)}"
        self.kind = kind
        self.request = {"request": "run", "job": self.id, "kind": kind, "params": params,
                        "inputs": inputs or {}, "out_dir": out_dir}
        self.state = RUNNING
        self.fraction = None
        self.message = "starting"
        self.result = {}
        self.error = ""
        self.warnings = []
        self.extra = {}  # the last progress event's other fields (e.g. iteration, objective)
        self._events = queue.Queue()

    # ------------------------------------------------------------------ events

    def poll(self):
        """Consume the events that arrived; return the state."""
        while self.state == RUNNING:
            try:
                event = self._events.get_nowait()
            except queue.Empty:
                self._check_alive()
                break
            self._handle(event)
        return self.state

    def wait(self, timeout=None, interval=0.05):
        """Poll until the job ends (or ``timeout`` seconds pass); return the state."""
        start = time.monotonic()
        while self.poll() == RUNNING and (timeout is None or time.monotonic() - start < timeout):
            time.sleep(interval)
        return self.state

    def _handle(self, event):
        kind = event.get("event")
        if event.get("job") not in (self.id, None):
            return
        self.warnings.extend(event.get("warnings", []))
        if kind == "ready":
            if event.get("protocol") != PROTOCOL_VERSION:
                self._fail(f"the backend speaks job protocol {event.get('protocol')}, this add-on "
                           f"{PROTOCOL_VERSION}: install matching versions")
        elif kind == "progress":
            self.fraction = event.get("fraction")
            self.message = event.get("message", "")
            self.extra = {k: v for k, v in event.items() if k not in ("event", "job", "fraction", "message")}
        elif kind == "result":
            self.result = {"files": event.get("files", {}), "summary": event.get("summary", {})}
            self.fraction, self.message = 1.0, "done"
            self._end(DONE)
        elif kind == "cancelled":
            self.result = {"files": event.get("files", {}), "summary": event.get("summary", {})}
            self.message = "cancelled"
            self._end(CANCELLED)
        elif kind == "error":
            self._fail(event.get("message") or "the backend reported an error without a message")

    def _fail(self, message):
        self.error = message
        self._end(ERROR)

    def _end(self, state):
        self.state = state

    def _check_alive(self):
        """Subclasses: turn a vanished worker into an error."""

    def cancel(self):
        """Ask the job to stop; it ends as ``"cancelled"`` (see :data:`CANCEL_GRACE`)."""

    def close(self):
        """Release the worker (kill a backend process that is still running)."""


class ProcessJob(Job):
    """A job in a backend process: ``python -m starvoronoi.jobs`` in ``python``.

    Parameters
    ----------
    kind, params, inputs, out_dir
        The request (see ``starvoronoi.jobs``).
    python : str
        The backend interpreter.
    backend_path : str
        Prepended to PYTHONPATH (a source checkout's ``backend`` folder), or empty.
    """

    def __init__(self, kind, params, inputs=None, out_dir=None, python=None, backend_path=""):
        super().__init__(kind, params, inputs, out_dir)
        self.python = python or sys.executable
        self._stderr = collections.deque(maxlen=40)
        self._cancel_time = None
        self._terminated = False
        try:
            self.process = subprocess.Popen(
                [self.python, "-m", "starvoronoi.jobs"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True, encoding="utf-8", bufsize=1,
                env=backend_environment(backend_path))
        except OSError as error:
            self.process = None
            self._fail(f"cannot start the backend interpreter {self.python!r}: {error}; set it in the "
                       "starvoronoi add-on preferences")
            return
        threading.Thread(target=self._read_events, daemon=True).start()
        self._stderr_thread = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr_thread.start()
        self._send(self.request)
        self._send({"request": "shutdown"})  # exit once this job is done

    def _send(self, message):
        try:
            self.process.stdin.write(json.dumps(message) + "\n")
            self.process.stdin.flush()
        except (OSError, ValueError):  # the process is gone; _check_alive reports why
            pass

    def _read_events(self):
        for line in self.process.stdout:
            line = line.strip()
            if not line:
                continue
            try:
                self._events.put(json.loads(line))
            except ValueError:
                self._events.put({"event": "error", "message": f"the backend wrote a line that is not JSON: "
                                                                 f"{line[:200]!r}"})
        self._events.put({"event": "exit"})

    def _read_stderr(self):
        for line in self.process.stderr:
            self._stderr.append(line.rstrip("\n"))

    def _handle(self, event):
        if event.get("event") == "exit":
            self._check_alive(final=True)
        else:
            super()._handle(event)

    def _check_alive(self, final=False):
        if self.process is None or self.state != RUNNING:
            return
        now = time.monotonic()
        if self._cancel_time is not None and now - self._cancel_time > CANCEL_GRACE and not self._terminated:
            self.process.terminate()  # SIGTERM: the job stops at its next check
            self._terminated = True
            self._cancel_time = now
        elif self._terminated and now - self._cancel_time > CANCEL_GRACE:
            self.process.kill()
            self.message = "cancelled (killed)"
            self._end(CANCELLED)
            return
        code = self.process.poll()
        if code is None and not final:
            return
        if code is None:
            code = self.process.wait()
        self._stderr_thread.join(timeout=1.0)
        if self._cancel_time is not None:
            self._end(CANCELLED)
            return
        tail = "\n".join(list(self._stderr)[-6:]).strip() or "(no output)"
        self._fail(f"the backend process ({self.python} -m starvoronoi.jobs) ended with exit code {code} "
                   f"before finishing the job: {tail}. Check the interpreter and backend path in the "
                   "starvoronoi add-on preferences (it needs the starvoronoi package).")

    def _end(self, state):
        super()._end(state)
        if self.process is not None:
            try:
                self.process.stdin.close()
            except OSError:
                pass

    def cancel(self):
        if self.state == RUNNING and self._cancel_time is None:
            self._cancel_time = time.monotonic()
            self._send({"request": "cancel", "job": self.id})

    def close(self):
        if self.process is not None and self.process.poll() is None:
            if self.state == RUNNING:
                self.process.kill()
            try:
                self.process.wait(timeout=CANCEL_GRACE)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for stream in (self.process.stdout, self.process.stderr) if self.process is not None else ():
            stream.close()


class ThreadJob(Job):
    """A job in a thread of this process, through ``starvoronoi.jobs.run`` (needs starvoronoi importable)."""

    def __init__(self, kind, params, inputs=None, out_dir=None, jobs_module=None):
        super().__init__(kind, params, inputs, out_dir)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=jobs_module.run, args=(self.request, self._events.put, self._stop),
                                        daemon=True)
        self._thread.start()

    def _check_alive(self):
        if self.state == RUNNING and not self._thread.is_alive() and self._events.empty():
            self._fail("the in-process job ended without a result (see the console)")

    def cancel(self):
        self._stop.set()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=CANCEL_GRACE)
