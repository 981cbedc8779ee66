"""Compile time stays bounded: each kernel is compiled for few argument types.

A kernel called with varying argument types (a literal ``0`` against an ``int64``, non-contiguous or
read-only arrays, floats against jets) is compiled once per combination; such duplicates of the large
clipping and mechanics kernels made the first use take minutes. A warm process loads only the kernels
called from Python (each with its callees inside), so the specializations are counted in the on-disk
cache index of every kernel, which lists all that were ever compiled for it. The README's workflows run
in a fresh process on an empty cache of their own (``NUMBA_CACHE_DIR``): the package's cache also holds
what other tests compiled, with argument types of their own. That compiles every kernel the workflows use
(about 2 minutes of CPU), so the test is one of the slow studies.
"""

import json
import os
import subprocess
import sys

import pytest

# Jets and floats through one energy (``_hinge_energy``: floats, jet and floats, jets) give 3.
MAX_PER_KERNEL = 3

_WORKLOAD = """
import importlib, json, pkgutil
import starvoronoi
from numba.core.registry import CPUDispatcher
from starvoronoi.commands.warmup import diagram_kernels, mechanics_kernels
diagram_kernels()
mechanics_kernels()
counts = {}
for info in pkgutil.walk_packages(starvoronoi.__path__, "starvoronoi."):
    if info.name.endswith("__main__"):  # a program, not a module
        continue
    module = importlib.import_module(info.name)
    for name, obj in vars(module).items():
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == info.name:
            counts[f"{info.name}.{name}"] = len(obj._cache._cache_file._load_index())  # Numba's index (private)
print(json.dumps(counts))
"""


def _specializations(cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", _WORKLOAD], check=True, capture_output=True, text=True,
                         env=env).stdout
    return json.loads(out.splitlines()[-1])


@pytest.mark.slow
def test_kernels_are_compiled_for_few_argument_types(tmp_path):
    counts = _specializations(tmp_path)
    # the workflows compiled (or found) the clipping, face matching and shell kernels
    for kernel in ("diagram._polytope.clip", "diagram._cells._subtract", "diagram._faces._clip_polygon",
                   "mechanics._shell_kernels.element_energy", "mechanics._shell_kernels._seeded"):
        assert counts[f"starvoronoi.{kernel}"] >= 1, kernel
    many = {name: n for name, n in counts.items() if n > MAX_PER_KERNEL}
    assert not many, f"kernels compiled for more than {MAX_PER_KERNEL} argument type combinations: {many}"
    duplicated = {name for name, n in counts.items() if n > 1}
    # only the energies evaluated both on floats and on jets have more than one (the rest constants are
    # computed in NumPy, so ``_hinge_weight`` sees jets only)
    assert duplicated <= {f"starvoronoi.mechanics._shell_kernels.{name}" for name in
                          ("_hinge_energy", "_membrane_energy", "_dihedral")}, duplicated
