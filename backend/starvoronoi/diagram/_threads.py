"""Running kernels on independent ranges of sorted data, one thread per core (the kernels release the GIL)."""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np


def whole_run_ranges(sorted_keys, min_per_range):
    """Bounds ``(r + 1,)`` of up to one range per core over ``sorted_keys``, each at least about
    ``min_per_range`` long and holding whole runs of equal keys (so that ranges are independent)."""
    n = len(sorted_keys)
    n_ranges = max(1, min(os.cpu_count() or 1, n // max(1, min_per_range)))
    cuts = np.searchsorted(sorted_keys, sorted_keys[np.linspace(0, n, n_ranges + 1).astype(np.int64)[1:-1]])
    return np.unique(np.concatenate([[0], cuts, [n]])).astype(np.int64)


def item_ranges(n, min_per_range):
    """Bounds ``(r + 1,)`` of up to one range per core over ``n`` independent items, each at least about
    ``min_per_range`` long."""
    n_ranges = max(1, min(os.cpu_count() or 1, n // max(1, min_per_range)))
    return np.unique(np.linspace(0, n, n_ranges + 1).astype(np.int64))


def map_ranges(work, bounds):
    """``[work(bounds[r], bounds[r + 1]) for each range r]``, the ranges run in parallel."""
    if len(bounds) <= 2:
        return [work(bounds[0], bounds[-1])]
    with ThreadPoolExecutor(max_workers=len(bounds) - 1) as pool:
        return list(pool.map(lambda r: work(bounds[r], bounds[r + 1]), range(len(bounds) - 1)))


def map_items(work, items):
    """``[work(item) for item in items]``, one thread per core (the items independent)."""
    with ThreadPoolExecutor(max_workers=max(1, min(len(items), os.cpu_count() or 1))) as pool:
        return list(pool.map(work, items))
