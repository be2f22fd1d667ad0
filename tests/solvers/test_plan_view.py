"""What the live preview draws: paths split at the current frame, meeting there; the impact; the label."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from solvers.scene.plan_view import plan_view
from solvers.strike import impact_index


def _strike(frames: int = 12, impact: int = 8, impact_frame: int | None = None, chain: bool = True):
    hand = np.column_stack([np.arange(frames), np.zeros(frames), np.ones(frames)]).astype(float)
    positions = np.stack([hand, hand + [0.0, -1.0, 0.0]], axis=1)  # anchor and head
    return SimpleNamespace(
        hand_path=hand,
        chain=SimpleNamespace(positions=positions) if chain else None,
        phases={"impact": impact},
        impact_frame=impact_frame,
        plan=SimpleNamespace(decision="in_place", zone="front"),
    )


@given(frames=st.integers(2, 40), data=st.data())
def test_the_paths_split_at_the_current_frame_and_meet_there(frames: int, data) -> None:
    frame = data.draw(st.integers(-5, frames + 5))
    view = plan_view(_strike(frames, impact=frames - 1), frame)
    cut = min(max(frame, 0), frames - 1)
    assert len(view.hand_before) == cut + 1 and len(view.hand_after) == frames - cut
    assert np.array_equal(view.hand_before[-1], view.hand_after[0])
    assert np.array_equal(np.concatenate([view.hand_before[:-1], view.hand_after]), _strike(frames).hand_path)
    assert np.array_equal(view.head_before[:, 1], np.full(cut + 1, -1.0))


def test_the_impact_is_the_heads_at_the_chains_impact_frame_else_the_planned_one() -> None:
    assert impact_index(_strike(impact=8)) == 8
    assert impact_index(_strike(impact=8, impact_frame=6)) == 6
    assert np.array_equal(plan_view(_strike(impact=8, impact_frame=6), 0).impact, [6.0, -1.0, 1.0])
    without_chain = plan_view(_strike(impact=8, chain=False), 3)
    assert len(without_chain.head_before) == 0 and np.array_equal(without_chain.impact, [8.0, 0.0, 1.0])
    assert plan_view(_strike(), 0).label == "in place, zone front"


@pytest.mark.parametrize("frame", [0, 11])
def test_the_ends_of_the_clip(frame: int) -> None:
    view = plan_view(_strike(12), frame)
    assert len(view.hand_before) + len(view.hand_after) == 13
