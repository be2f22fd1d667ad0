"""The benchmarks' clock: ways of doing one thing timed in turn, so a slow spell falls on all alike."""

from __future__ import annotations

from solvers.bench.clock import timed_side_by_side


def test_side_by_side_warms_each_up_then_calls_them_in_turn_every_repeat() -> None:
    calls: list[str] = []
    figures = timed_side_by_side([lambda: calls.append("a"), lambda: calls.append("b")], repeats=3)
    assert calls == ["a", "b"] * 4  # one warm-up each, then three rounds in turn
    assert [f["repeats"] for f in figures] == [3, 3]
    assert all(f["min"] <= f["median"] <= f["max"] for f in figures)
