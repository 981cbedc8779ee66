"""The client side of the job protocol (``starvoronoi.jobs``); no ``bpy`` here.

A :class:`Job` runs one request either in a backend process (``python -m starvoronoi.jobs``: Blender's own
Python on the wheels the extension bundles, or the interpreter set in the add-on preferences; one
:class:`Backend` process per interpreter is kept alive and reused) or, for small jobs when ``starvoronoi``
imports in Blender's own Python, in a thread of this process. Events arrive on reader threads and wait in a queue;
:meth:`Job.poll` (called from a modal operator's timer, or in a loop in background mode) consumes them on
the caller's thread, so Blender data is only ever touched there and the UI never blocks.
"""

import collections
import itertools
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time

PROTOCOL_VERSION = 1
"""The ``starvoronoi.jobs`` protocol version this client speaks."""

CANCEL_GRACE = 5.0
"""Seconds a job may take to honour a cancel request before its backend gets SIGTERM, and again before SIGKILL."""

STARTUP_TIMEOUT = 60.0
"""Seconds a new backend process may take to report ``ready`` (importing starvoronoi and loading its
compiled kernels takes about 2 s) before it counts as hung and is killed."""

RUNNING, DONE, ERROR, CANCELLED = "running", "done", "error", "cancelled"

_ids = itertools.count(1)


def backend_environment(python_path=()):
    """The environment of a backend process: ours, with the folders ``python_path`` first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    env["PYTHONPATH"] = os.pathsep.join(p for p in (*python_path, env.get("PYTHONPATH")) if p)
    return env


def backend_command(python_path_setting, backend_path, bundled_site_packages, blender_python=sys.executable):
    """``(interpreter, python_path)`` of the backend process.

    With no interpreter set, the backend runs in Blender's own Python (``blender_python``) on the wheels the
    extension bundles (``bundled_site_packages``, where Blender installed them; skipped if absent). A set
    interpreter is the user's own environment: it gets only ``backend_path``, never the bundled wheels,
    which are built for Blender's Python. ``backend_path`` (a checkout's ``backend`` folder) comes first.
    """
    paths = [backend_path] if backend_path else []
    if python_path_setting:
        return python_path_setting, paths
    if bundled_site_packages and os.path.isdir(bundled_site_packages):
        paths.append(bundled_site_packages)
    return blender_python, paths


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
        if kind == "progress":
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
        """Release the worker (a running job is cancelled)."""


class Backend:
    """One backend process, ``python -m starvoronoi.jobs`` in ``python``, kept alive to run job after job.

    Starting one takes about 2 s (imports, loading the compiled kernels), a unit cell itself 0.2 s: the
    add-on starts a backend once per interpreter (:func:`backend_for`) and sends it every job. Events are
    dispatched to the jobs by id from a reader thread; the stderr tail is kept for error reports.

    Parameters
    ----------
    python : str
        The backend interpreter.
    python_path : list of str
        Folders put first on the backend's PYTHONPATH (bundled wheels, a checkout's ``backend`` folder).
    """

    def __init__(self, python, python_path=()):
        self.python = python
        self.key = (python, tuple(python_path))
        self.started = time.monotonic()
        self.ready = False
        self.error = ""  # why the backend is unusable (wrong protocol, start-up timeout)
        self.stderr = collections.deque(maxlen=40)
        self._jobs = {}
        self._lock = threading.Lock()
        # raises OSError when the interpreter cannot be started
        self.process = subprocess.Popen(
            [python, "-m", "starvoronoi.jobs"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, encoding="utf-8", bufsize=1, env=backend_environment(python_path))
        threading.Thread(target=self._read_events, daemon=True).start()
        self._stderr_thread = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr_thread.start()

    def __repr__(self):
        return f"Backend({self.python!r}, pid {self.process.pid})"

    @property
    def alive(self):
        return self.process.poll() is None and not self.error

    def submit(self, job):
        with self._lock:
            self._jobs[job.id] = job
        self.send(job.request)

    def release(self, job):
        with self._lock:
            self._jobs.pop(job.id, None)

    def send(self, message):
        try:
            self.process.stdin.write(json.dumps(message) + "\n")
            self.process.stdin.flush()
        except (OSError, ValueError):  # the process is gone; the jobs' checks report why
            pass

    def _dispatch(self, event):
        with self._lock:
            jobs = list(self._jobs.values())
        if event.get("event") == "ready":
            self.ready = True
            if event.get("protocol") != PROTOCOL_VERSION:
                self.error = (f"the backend speaks job protocol {event.get('protocol')}, this add-on "
                              f"{PROTOCOL_VERSION}: install matching versions")
            return
        target = event.get("job")
        for job in jobs:
            if target is None or job.id == target:
                job._events.put(event)

    def _read_events(self):
        for line in self.process.stdout:
            line = line.strip()
            if not line:
                continue
            try:
                event = json.loads(line)
            except ValueError:
                event = {"event": "error", "message": f"the backend wrote a line that is not JSON: {line[:200]!r}"}
            self._dispatch(event)
        self._dispatch({"event": "exit"})

    def _read_stderr(self):
        for line in self.process.stderr:
            self.stderr.append(line.rstrip("\n"))

    def timed_out(self):
        """Whether the backend failed to report ``ready`` within :data:`STARTUP_TIMEOUT` (it is then killed)."""
        if self.ready or time.monotonic() - self.started < STARTUP_TIMEOUT:
            return False
        if not self.error:
            self.error = (f"the backend ({self.python} -m starvoronoi.jobs) did not start within "
                          f"{STARTUP_TIMEOUT:g} s and was stopped: {self.stderr_tail()}")
            self.kill()
        return True

    def exit_report(self):
        """Why the process ended, for the user (it has ended)."""
        code = self.process.wait()
        self._stderr_thread.join(timeout=1.0)
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            return (f"the backend process was killed by {name} while running the job (out of memory, or "
                    "stopped from outside); the next job starts a new one")
        return (f"the backend process ({self.python} -m starvoronoi.jobs) ended with exit code {code} before "
                f"finishing the job: {self.stderr_tail()}. Check the interpreter and backend path in the "
                "StarVoronoi add-on preferences (it needs the starvoronoi package).")

    def stderr_tail(self, lines=6):
        return "\n".join(list(self.stderr)[-lines:]).strip() or "(no output)"

    def terminate(self):
        if self.process.poll() is None:
            self.process.terminate()

    def kill(self):
        if self.process.poll() is None:
            self.process.kill()

    def shutdown(self, timeout=CANCEL_GRACE):
        """Ask the process to finish its queued jobs and exit; kill it if it does not within ``timeout``."""
        self.send({"request": "shutdown"})
        try:
            self.process.stdin.close()
        except OSError:
            pass
        try:
            self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for stream in (self.process.stdout, self.process.stderr):
            stream.close()


_BACKENDS = {}
"""Running backends by ``(python, python_path)``."""


def backend_for(python, python_path=()):
    """The running :class:`Backend` of this interpreter and path, started if there is none (or it ended)."""
    key = (python, tuple(python_path))
    backend = _BACKENDS.get(key)
    if backend is None or not backend.alive:
        if backend is not None:
            backend.kill()
        backend = _BACKENDS[key] = Backend(python, python_path)
    return backend


def shutdown_backends():
    """Stop every backend process (on unregister)."""
    for backend in list(_BACKENDS.values()):
        backend.shutdown()
    _BACKENDS.clear()


class ProcessJob(Job):
    """A job run by a :class:`Backend` process (a running one of the same interpreter is reused).

    Parameters
    ----------
    kind, params, inputs, out_dir
        The request (see ``starvoronoi.jobs``).
    python : str
        The backend interpreter.
    python_path : list of str
        Folders put first on the backend's PYTHONPATH.
    """

    def __init__(self, kind, params, inputs=None, out_dir=None, python=None, python_path=()):
        super().__init__(kind, params, inputs, out_dir)
        self.python = python or sys.executable
        self._cancel_time = None
        self._terminated = False
        try:
            self.backend = backend_for(self.python, python_path)
        except OSError as error:
            self.backend = None
            self._fail(f"cannot start the backend interpreter {self.python!r}: {error}; set it in the "
                       "StarVoronoi add-on preferences")
            return
        self.backend.submit(self)

    def _handle(self, event):
        if event.get("event") == "exit":
            self._check_alive(final=True)
        else:
            super()._handle(event)

    def _check_alive(self, final=False):
        if self.backend is None or self.state != RUNNING:
            return
        if self.backend.error or self.backend.timed_out():
            self._fail(self.backend.error)
            return
        now = time.monotonic()
        if self._cancel_time is not None and now - self._cancel_time > CANCEL_GRACE and not self._terminated:
            self.backend.terminate()  # SIGTERM: the job stops at its next check, the process ends
            self._terminated = True
            self._cancel_time = now
        elif self._terminated and now - self._cancel_time > CANCEL_GRACE:
            self.backend.kill()
            self.message = "cancelled (killed)"
            self._end(CANCELLED)
            return
        if self.backend.process.poll() is None and not final:
            return
        if self._cancel_time is not None:
            self._end(CANCELLED)
            return
        self._fail(self.backend.exit_report())

    def _end(self, state):
        super()._end(state)
        if self.backend is not None:
            self.backend.release(self)

    def cancel(self):
        if self.state == RUNNING and self._cancel_time is None and self.backend is not None:
            self._cancel_time = time.monotonic()
            self.backend.send({"request": "cancel", "job": self.id})

    def close(self):
        """Stop waiting for this job: a running one is cancelled; the backend process stays for the next."""
        if self.state == RUNNING:
            self.cancel()
        if self.backend is not None:
            self.backend.release(self)


class ThreadJob(Job):
    """A job in a thread of this process, through ``starvoronoi.jobs.run`` (needs starvoronoi importable)."""

    def __init__(self, kind, params, inputs=None, out_dir=None, jobs_module=None):
        super().__init__(kind, params, inputs, out_dir)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=jobs_module.run, daemon=True,
                                        args=(self.request, self._events.put, self._stop, jobs_module.JOB_KINDS))
        self._thread.start()

    def _check_alive(self):
        if self.state == RUNNING and not self._thread.is_alive() and self._events.empty():
            self._fail("the in-process job ended without a result (see the console)")

    def cancel(self):
        self._stop.set()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=CANCEL_GRACE)
