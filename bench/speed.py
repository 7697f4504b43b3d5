"""Side-by-side speed measurement: best-of-k timings, interleaved so both sides see the same load."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def interleaved_best(ours: Callable[[], object], reference: Callable[[], object], repeats: int) -> tuple[float, float]:
    """(ours, reference): the best wall time of each over ``repeats`` alternating runs."""
    t_ours = t_ref = float("inf")
    for _ in range(repeats):
        t_ours = min(t_ours, best_time(ours, 1))
        t_ref = min(t_ref, best_time(reference, 1))
    return t_ours, t_ref
