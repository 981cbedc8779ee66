"""Timing shared by the benchmarks (imported as a sibling module: a script's directory is on sys.path)."""

import time

import numpy as np


def best_of(repeats, function, cpu=None):
    """``(best wall time, last result)`` of ``repeats`` calls; the best call's CPU time (all threads of
    the process) is appended to the list ``cpu`` if given (the machine is shared: wall time includes
    waiting for a core)."""
    best, best_cpu, result = np.inf, np.inf, None
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = function()
        wall = time.perf_counter() - start
        if wall < best:
            best, best_cpu = wall, time.process_time() - start_cpu
    if cpu is not None:
        cpu.append(best_cpu)
    return best, result
