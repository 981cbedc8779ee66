"""The add-on's job client: one backend process reused across jobs, a start-up timeout, a backend killed by a
signal reported as such, and the backend's interpreter and paths in both modes (bundled, own environment)."""

import os
import signal
import sys

import addon_support  # noqa: F401  (before bpy)
import pytest

addon_support.import_bpy()
from addon import client  # noqa: E402

CELL = {"lattice": "sc", "metric": {"shape": "octahedron"}, "exclude_self": False}


@pytest.fixture(autouse=True)
def fresh_backends():
    client.shutdown_backends()
    yield
    client.shutdown_backends()


def run_job(kind="unit_cell", params=None, **keywords):
    job = client.ProcessJob(kind, params or {"cell": CELL}, python=sys.executable, **keywords)
    job.wait(timeout=300)
    job.close()
    return job


def test_one_backend_process_serves_job_after_job(tmp_path):
    first = run_job(out_dir=str(tmp_path / "a"))
    second = run_job(out_dir=str(tmp_path / "b"))
    assert first.state == second.state == client.DONE, (first.error, second.error)
    assert first.backend is second.backend and second.backend.process.poll() is None
    assert second.result["summary"]["triangles"] == first.result["summary"]["triangles"] > 0
    client.shutdown_backends()
    assert first.backend.process.poll() == 0  # shut down cleanly


def test_a_hung_backend_is_stopped_after_the_start_up_timeout(tmp_path, monkeypatch):
    package = tmp_path / "hung" / "starvoronoi" / "jobs"
    package.mkdir(parents=True)
    (package.parent / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / "__main__.py").write_text("import time\ntime.sleep(600)\n")  # never says ready
    monkeypatch.setattr(client, "STARTUP_TIMEOUT", 1.0)
    job = run_job(python_path=[str(tmp_path / "hung")])
    assert job.state == client.ERROR and "did not start within 1 s" in job.error
    assert job.backend.process.wait(timeout=10) == -signal.SIGKILL


def test_a_backend_killed_by_a_signal_is_reported_as_such(tmp_path):
    job = client.ProcessJob("stretch", {"cell": CELL, "max_strain": 0.2, "steps": 400}, python=sys.executable,
                            out_dir=str(tmp_path / "a"))
    while job.poll() == client.RUNNING and job.extra.get("step", 0) < 1:
        job.wait(timeout=0.05)
    os.kill(job.backend.process.pid, signal.SIGKILL)
    assert job.wait(timeout=60) == client.ERROR
    assert "killed by SIGKILL" in job.error and "Check the interpreter" not in job.error
    job.close()
    after = run_job(out_dir=str(tmp_path / "b"))  # the next job starts a new backend
    assert after.state == client.DONE and after.backend is not job.backend


def test_backend_command_in_both_modes(tmp_path):
    bundled = tmp_path / "extensions" / ".local" / "lib" / "python3.11" / "site-packages"
    checkout = str(tmp_path / "checkout" / "backend")
    # Blender's own Python on the bundled wheels (when they are installed), a checkout first if given
    assert client.backend_command("", "", str(bundled), blender_python="/blender/python") == ("/blender/python", [])
    bundled.mkdir(parents=True)
    assert client.backend_command("", "", str(bundled), blender_python="/blender/python") == (
        "/blender/python", [str(bundled)])
    assert client.backend_command("", checkout, str(bundled), blender_python="/blender/python") == (
        "/blender/python", [checkout, str(bundled)])
    # the user's own environment: never the bundled wheels (built for Blender's Python)
    assert client.backend_command("/env/bin/python", "", str(bundled)) == ("/env/bin/python", [])
    assert client.backend_command("/env/bin/python", checkout, str(bundled)) == ("/env/bin/python", [checkout])
    env = client.backend_environment([checkout, str(bundled)])
    assert env["PYTHONPATH"].split(os.pathsep)[:2] == [checkout, str(bundled)]


def test_the_repository_add_on_does_not_look_for_bundled_wheels():
    from addon import preferences

    # (the installed extension's path is checked in test_addon_build, from the extension itself)
    assert preferences.__package__ == "addon" and preferences.bundled_site_packages() == ""
