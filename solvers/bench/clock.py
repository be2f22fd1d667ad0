"""Wall-clock timing for the benchmarks: medians of repeats on a noisy machine (scripts/timing.py,
scripts/bench_aim.py)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

__all__ = ["per_frame_ms", "timed", "timed_side_by_side"]


def timed(fn: Callable[[], object], repeats: int, warm_up: bool = True) -> dict:
    """Median, min and max wall time of ``fn()`` in seconds over ``repeats`` calls, after one warm-up call
    (unless not), and the repeats."""
    if warm_up:
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median": statistics.median(times), "min": min(times), "max": max(times), "repeats": repeats}


def timed_side_by_side(fns: list[Callable[[], object]], repeats: int) -> list[dict]:
    """:func:`timed` for several ways of doing one thing, called in turn in every repeat (each warmed up
    once first): a slow spell of the machine then falls on all of them alike, so their ratio holds."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, spent in zip(fns, times, strict=True):
            start = time.perf_counter()
            fn()
            spent.append(time.perf_counter() - start)
    return [{"median": statistics.median(t), "min": min(t), "max": max(t), "repeats": repeats} for t in times]


def per_frame_ms(t: dict, frames: int) -> dict:
    """:func:`timed`'s figures in milliseconds per frame of ``frames``."""
    return {k: (v * 1000.0 / frames if k != "repeats" else v) for k, v in t.items()}
