"""The speed-into-the-target summary the benchmarks print (solvers.bench.into_target). No Blender."""

from __future__ import annotations

import pytest

from solvers.bench.into_target import into_target_summary, into_target_text
from solvers.quality.report import IMPACT_SPEED_MIN


def test_blows_that_never_touch_are_counted_but_not_in_the_median() -> None:
    s = into_target_summary([12.0, None, 2.0, IMPACT_SPEED_MIN], ["side_swing", "overhead", "overhead", "side_swing"])
    assert (s["blows"], s["touching_the_target"], s["speed_into_target_at_least_min"]) == (4, 3, 2)
    assert s["speed_into_target_median"] == pytest.approx(IMPACT_SPEED_MIN)
    side, over = s["by_kind"]["side_swing"], s["by_kind"]["overhead"]
    assert side["speed_into_target_median"] == pytest.approx(0.5 * (12.0 + IMPACT_SPEED_MIN))
    assert (over["blows"], over["touching_the_target"], over["speed_into_target_at_least_min"]) == (2, 1, 0)
    text = into_target_text(s)
    assert text.startswith("3 of 4 touch it, at a median of 8.0 m/s")
    assert "side swings: 2 of 2 touch it" in text and "overheads: 1 of 2 touch it, at a median of 2.0" in text


def test_no_touch_at_all_says_so() -> None:
    s = into_target_summary([None, None])
    assert s["speed_into_target_median"] is None and "by_kind" not in s
    assert into_target_text(s) == "none of 2 touches it"
