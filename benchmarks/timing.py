"""Timing helper shared by the benchmarks."""

from __future__ import annotations

import time

import numpy as np


def best_time(fn, repeats: int):
    """Best wall time (s) of ``repeats`` calls of ``fn`` and the last call's result."""
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out
