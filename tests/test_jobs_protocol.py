"""The job protocol end to end: ``python -m starvoronoi.jobs`` as a separate process, JSON lines both ways."""

import json
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import starvoronoi as sv
from starvoronoi.geometry.orientation import orient_pieces

TERMINAL = {"result", "error", "cancelled"}


class Server:
    """A backend process and its event stream."""

    def __init__(self):
        self.process = subprocess.Popen([sys.executable, "-m", "starvoronoi.jobs"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)
        self.events = queue.Queue()
        self.lines = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line)
            self.events.put(json.loads(line))
        self.events.put(None)

    def send(self, message):
        self.process.stdin.write((message if isinstance(message, str) else json.dumps(message)) + "\n")
        self.process.stdin.flush()

    def next(self, timeout=300):  # generous: a first run may compile Numba kernels
        return self.events.get(timeout=timeout)

    def until(self, predicate, timeout=300):
        """Events up to and including the first one matching ``predicate``."""
        seen = []
        while True:
            event = self.next(timeout)
            assert event is not None, f"the stream ended before the expected event; got {seen}"
            seen.append(event)
            if predicate(event):
                return seen

    def close(self, timeout=30):
        if self.process.poll() is None:
            self.process.stdin.close()
        code = self.process.wait(timeout=timeout)
        self.process.stdout.close()
        self.process.stderr.close()
        return code


@pytest.fixture
def server():
    s = Server()
    yield s
    if s.process.poll() is None:
        s.process.kill()
        s.process.wait()


def run_request(job, kind, params, **extra):
    return {"request": "run", "job": job, "kind": kind, "params": params, **extra}


def test_unit_cell_job_matches_the_backend(server, tmp_path):
    ready = server.next()
    assert ready["event"] == "ready" and ready["protocol"] == 1
    server.send(run_request("a", "unit_cell", {"cell": {"lattice": "bcc"}, "tiles": 2}, out_dir=str(tmp_path)))
    server.send({"request": "shutdown"})
    events = server.until(lambda e: e["event"] in TERMINAL)
    assert [e["event"] for e in events][0] == "started"
    assert all(e["event"] == "progress" for e in events[1:-1])
    result = events[-1]
    assert result["event"] == "result", result
    assert server.close() == 0
    with np.load(result["files"]["mesh"]) as mesh:
        shell = sv.UnitCell.bcc(sv.Metric.icosahedron(), 0.01).shell_mesh(exclude_self=True)
        vertices, triangles = shell.tiled(2)
        np.testing.assert_array_equal(mesh["vertices"], vertices)
        np.testing.assert_array_equal(mesh["triangles"], orient_pieces(vertices, triangles))  # one winding per piece
        np.testing.assert_array_equal(mesh["labels"], np.tile(shell.face_sites.min(axis=1), 8))
        # every block vertex is its free vertex moved by whole lattice vectors
        np.testing.assert_allclose(mesh["vertices"], shell.vertices[mesh["sources"]] + 0.01 * mesh["shifts"],
                                   atol=1e-15)
    assert result["summary"]["vertices"] == len(vertices) and result["summary"]["triangles"] == len(triangles)
    assert str(tmp_path) in result["files"]["mesh"]


def test_bad_requests_and_bad_input_are_reported_as_events(server):
    server.next()
    server.send("this is not json")
    server.send({"request": "frobnicate"})
    server.send(run_request("k", "no_such_kind", {}))
    server.send(run_request("p", "unit_cell", {"cell": {"lattice": "hex"}}))
    server.send(run_request("q", "unit_cell", {"cell": {"lattice": "bcc", "sizee": 1}}))
    server.send({"request": "shutdown"})
    events = []
    while (event := server.next()) is not None:
        events.append(event)
    assert server.close() == 0
    protocol_errors = [e for e in events if e["event"] == "error" and e["job"] is None]
    assert len(protocol_errors) == 2 and all(e["type"] == "ProtocolError" for e in protocol_errors)
    by_job = {job: [e for e in events if e.get("job") == job] for job in "kpq"}
    for job, messages in by_job.items():
        assert [e["event"] for e in messages if e["event"] in TERMINAL] == ["error"], messages
    assert "no_such_kind" in by_job["k"][-1]["message"]
    assert "cell.lattice" in by_job["p"][-1]["message"] and by_job["p"][-1]["type"] == "ValueError"
    assert "sizee" in by_job["q"][-1]["message"]
    # stdout carried nothing but events
    assert all(json.loads(line)["event"] for line in server.lines)


def _start_long_stretch(server, job="s"):
    server.next()
    server.send(run_request(job, "stretch", {"cell": {"lattice": "sc", "metric": {"shape": "octahedron"},
                                                      "exclude_self": False},
                                             "max_strain": 0.2, "steps": 400}))
    # wait until the strain steps are under way
    server.until(lambda e: e["event"] == "progress" and e.get("step", 0) >= 1)


def test_cancel_requests_stop_running_and_queued_jobs(server):
    _start_long_stretch(server)
    server.send(run_request("later", "unit_cell", {"cell": {"lattice": "bcc"}}))
    server.send({"request": "cancel", "job": "later"})  # queued: never starts
    server.send({"request": "cancel", "job": "s"})
    server.send({"request": "shutdown"})
    events = []
    while (event := server.next()) is not None:
        events.append(event)
    assert server.close() == 0
    assert [e["event"] for e in events if e.get("job") == "s" and e["event"] in TERMINAL] == ["cancelled"]
    assert [e["event"] for e in events if e.get("job") == "later"] == ["cancelled"]


def test_sigterm_stops_the_job_cleanly(server):
    _start_long_stretch(server)
    server.process.send_signal(signal.SIGTERM)
    events = server.until(lambda e: e["event"] in TERMINAL, timeout=300)
    assert events[-1]["event"] == "cancelled"
    assert server.close() == 0


def test_end_of_input_stops_the_job(server):
    _start_long_stretch(server)
    server.process.stdin.close()  # the client went away without a shutdown
    events = server.until(lambda e: e["event"] in TERMINAL, timeout=300)
    assert events[-1]["event"] == "cancelled"
    assert server.close() == 0


# ------------------------------------------------------------------ warnings travel with the last event


def run_in_process(kind, kinds):
    from starvoronoi.jobs.protocol import run

    events = []
    run(run_request("w1", kind, {}), events.append, threading.Event(), kinds)
    return events


def test_user_warnings_of_a_job_reach_the_client(capsys):
    import warnings

    from starvoronoi.jobs import JOB_KINDS

    def warns(params, inputs, context):
        for _ in range(3):  # repeated: reported once
            warnings.warn(sv.DiagramDefectWarning("the diagram has 6 open cell edge(s)"))
        warnings.warn("a library's deprecation", DeprecationWarning)
        return {"files": {}, "summary": {"ok": True}}

    def quiet(params, inputs, context):
        return {"files": {}, "summary": {}}

    def fails(params, inputs, context):
        warnings.warn("sites snapped")
        raise ValueError("no diagram")

    kinds = {**JOB_KINDS, "warns": warns, "quiet": quiet, "fails": fails}  # the registry passed in
    result = run_in_process("warns", kinds)[-1]
    assert result["event"] == "result" and result["summary"] == {"ok": True}
    assert result["warnings"] == ["DiagramDefectWarning: the diagram has 6 open cell edge(s)"]
    assert "DeprecationWarning" in capsys.readouterr().err  # not a user's concern, but not swallowed
    assert "warnings" not in run_in_process("quiet", kinds)[-1]
    error = run_in_process("fails", kinds)[-1]
    assert error["event"] == "error" and error["warnings"] == ["UserWarning: sites snapped"]


def test_the_add_on_client_keeps_the_warnings():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository: the add-on's package
    from addon import client

    job = client.Job("infill", {})
    job._handle({"event": "progress", "job": job.id, "fraction": 0.5, "message": "building"})
    job._handle({"event": "result", "job": job.id, "files": {}, "summary": {},
                 "warnings": ["DiagramDefectWarning: the diagram has 6 open cell edge(s)"]})
    assert job.state == client.DONE
    assert job.warnings == ["DiagramDefectWarning: the diagram has 6 open cell edge(s)"]
