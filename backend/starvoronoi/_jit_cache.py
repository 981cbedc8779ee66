"""Keep Numba's on-disk kernel cache consistent with the package's sources.

``@njit(cache=True)`` keys each cached kernel on the timestamp of its own source file only. A kernel
that calls a kernel from another file keeps the callee's old machine code after that other file changes
(an upgrade that touches one module, or development). So the whole package's cache is cleared whenever
any of its sources changed since the cache was written. Only the default cache location (``__pycache__``
beside the sources) is managed; with ``NUMBA_CACHE_DIR`` set, clearing that directory is the user's call.
"""

import hashlib
import os
from pathlib import Path

_STAMP = "starvoronoi-kernels.stamp"


def _sources_fingerprint(package_dir):
    """A hash of every source file's path, size and modification time."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        stat = path.stat()
        digest.update(f"{path.relative_to(package_dir)}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()


def clear_stale_kernels(package_dir=None):
    """Delete the package's cached kernels if any source changed since they were compiled.

    Returns the number of cache files deleted. Read-only installs and a custom ``NUMBA_CACHE_DIR`` are
    left alone.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return 0
    package_dir = Path(package_dir or Path(__file__).parent)
    stamp = package_dir / "__pycache__" / _STAMP
    fingerprint = _sources_fingerprint(package_dir)
    try:
        if stamp.exists() and stamp.read_text() == fingerprint:
            return 0
        deleted = 0
        for pattern in ("*.nbi", "*.nbc"):
            for cached in package_dir.rglob(f"__pycache__/{pattern}"):
                cached.unlink()
                deleted += 1
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(fingerprint)
        return deleted
    except OSError:
        return 0
