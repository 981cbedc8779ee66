"""The package's Numba cache is cleared when any source changes (callers cache their callees' code)."""

import os

from starvoronoi._jit_cache import clear_stale_kernels


def _fake_package(root):
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "caller.py").write_text("x = 1\n")
    (root / "sub" / "callee.py").write_text("y = 2\n")
    for name in ("__pycache__/caller.kernel-1.py311.nbi", "sub/__pycache__/callee.kernel-1.py311.nbc"):
        (root / name).write_bytes(b"cached")


def test_cache_kept_while_sources_unchanged_and_cleared_after_a_change(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    _fake_package(tmp_path)
    clear_stale_kernels(tmp_path)  # first run: no stamp yet, whatever is cached is of unknown age
    (tmp_path / "__pycache__" / "caller.kernel-1.py311.nbi").write_bytes(b"cached")
    assert clear_stale_kernels(tmp_path) == 0
    assert (tmp_path / "__pycache__" / "caller.kernel-1.py311.nbi").exists()

    callee = tmp_path / "sub" / "callee.py"
    callee.write_text("y = 3\n")
    os.utime(callee, ns=(callee.stat().st_atime_ns, callee.stat().st_mtime_ns + 10**9))
    assert clear_stale_kernels(tmp_path) == 1  # the caller's cache, though caller.py did not change
    assert not (tmp_path / "__pycache__" / "caller.kernel-1.py311.nbi").exists()
    assert clear_stale_kernels(tmp_path) == 0


def test_custom_cache_dir_left_alone(tmp_path, monkeypatch):
    _fake_package(tmp_path)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert clear_stale_kernels(tmp_path) == 0
    assert (tmp_path / "sub" / "__pycache__" / "callee.kernel-1.py311.nbc").exists()
