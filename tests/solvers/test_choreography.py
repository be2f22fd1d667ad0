"""The blow waits for the feet (issue 16): a wind-up as long as the steps need, never a step squeezed below
the thesis's π/V, and a head that spins only over the thesis's own wind-up and strike, so the blow is as
fast after a lunge as without one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.footwork import footwork_frames, strike_footwork
from solvers.footwork_plan import FootworkRequest
from solvers.head_first import plan_head_first_strike
from solvers.head_path import MIN_SPIN_SHARE, MIN_TURN, SHORT_TURN, plan_head_path
from solvers.params import StrikeParams, Target, Weapon
from solvers.phases import phase_frames, phase_seconds
from solvers.request import StrikeRequest
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike

FIGHTER = fighter_rig()
STEPPING = {  # target (world) → the decision it gives
    "lunge": (0.0, -2.0, 0.0),
    "step_back": (0.0, -0.45, 0.0),
    "turn_behind": (0.0, 1.5, 0.0),
    "turn_and_lunge": (0.6, 1.9, 0.0),
}


@settings(max_examples=40, deadline=None)
@given(approach=st.integers(0, 400), back=st.integers(0, 400), fps=st.sampled_from([24.0, 30.0, 60.0]))
def test_the_wind_up_and_the_recovery_take_what_the_feet_need(approach, back, fps):
    params = StrikeParams(fps=fps)
    thesis, timed = phase_frames(params), phase_frames(params, approach, back)
    assert timed.impact >= approach and timed.recovery_end - timed.follow_end >= back
    assert timed.impact - timed.strike_start == thesis.impact - thesis.strike_start  # the arm's own phases
    assert timed.follow_end - timed.impact == thesis.follow_end - thesis.impact
    if approach <= thesis.impact and back <= thesis.recovery_end - thesis.follow_end:
        assert timed == thesis  # nothing to wait for: the thesis's clip


@pytest.mark.parametrize("where", STEPPING)
def test_no_step_is_squeezed_below_pi_over_v(where):
    """Every step of the approach and of the return lasts the thesis's π/V, and nothing is sped up."""
    params = StrikeParams()
    seen = []

    def footwork(request: FootworkRequest):
        seen.append(request)
        return strike_footwork(request)

    strike = plan_strike(FIGHTER, Weapon(), Target(position=STEPPING[where]), np.eye(4), params, footwork)
    assert strike.plan.decision != "in_place" or strike.plan.turn_deg != 0.0, strike.plan
    assert not [w for w in strike.warnings if "sped up" in w], strike.warnings
    (request,) = {id(r): r for r in seen}.values()
    plan = request.plan
    need_approach, need_return = footwork_frames(
        request.rig, plan.decision, plan.displacement, math.radians(plan.turn_deg), params
    )
    assert need_approach > phase_frames(params).impact  # the thesis's 0.6 s would have squeezed them
    assert strike.phases["impact"] >= need_approach
    assert strike.phases["recovery_end"] - strike.phases["follow_end"] >= need_return


def still_shoulder_plan(impact: int, spin_start: int):
    frames = impact + 20
    shoulder = np.tile([0.2, 0.0, 1.45], (frames, 1))
    basis = np.eye(3)[:, [0, 1, 2]]
    return plan_head_path(
        shoulder,
        np.array([0.2, -0.35, 0.6]),
        np.array([0.9, -1.2, 1.1]),
        basis,
        30.0,
        impact,
        impact + 8,
        0.8,
        np.array([0.0, 0.0, -9.81]),
        spin_start=spin_start,
    )


@pytest.mark.parametrize("wait", [0, 7, 30])
def test_a_late_spin_is_the_thesis_spin_later(wait):
    """With the shoulder still, a spin that starts ``wait`` frames late is the same spin shifted by them: the
    head hangs until then, and it is as fast at the blow."""
    on_time = still_shoulder_plan(22, 0)
    late = still_shoulder_plan(22 + wait, wait)
    np.testing.assert_allclose(late.head[wait:], on_time.head[: len(late.head) - wait], atol=1e-9)
    np.testing.assert_allclose(late.head[:wait], np.broadcast_to(late.head[0], (wait, 3)), atol=1e-12)
    assert late.speed[22 + wait] == pytest.approx(on_time.speed[22], rel=1e-9)


def spin_from(way: float, spin_start: int, **options):
    """A still shoulder's spin whose head hangs ``way`` rad round from the aim (in the blow's sense)."""
    impact = 22 + spin_start
    shoulder = np.tile([0.2, 0.0, 1.45], (impact + 20, 1))
    hanging = shoulder[0] + 0.6 * np.array([math.cos(-way), math.sin(-way), 0.0])
    aim = shoulder[0] + np.array([0.9, 0.0, 0.0])
    g = np.array([0.0, 0.0, -9.81])
    return plan_head_path(
        shoulder, hanging, aim, np.eye(3), 30.0, impact, impact + 8, 0.8, g, spin_start=spin_start, **options
    )


def test_a_wind_up_that_waits_spins_a_short_way_round_at_a_full_turns_pace():
    """After a pivot the head can hang a short way round from the aim; a wind-up that waits for the feet
    spins it that way in a shorter spin, as fast at the blow as a turn of nearly a full round, not once
    more round (which came 1.5x as fast). Without a wait, for a lunge or nearer than SHORT_TURN it still
    goes round once more."""
    wait, impact = 30, 52
    way = 0.5 * (SHORT_TURN + MIN_TURN)
    short, full = spin_from(way, wait), spin_from(2.0 * math.pi - 0.05, wait)
    assert short.turn == pytest.approx(way)
    assert short.spin_start == pytest.approx(impact - 22 * way / (2.0 * math.pi))
    assert short.speed[impact] == pytest.approx(full.speed[impact], rel=0.02)
    above = spin_from(MIN_TURN + 0.1, wait)  # the shortening is continuous across MIN_TURN
    assert above.turn == pytest.approx(MIN_TURN + 0.1)
    assert above.spin_start == pytest.approx(impact - 22 * (MIN_TURN + 0.1) / (2.0 * math.pi))
    floor = spin_from(SHORT_TURN + 0.01, wait)  # a short spin lasts at least MIN_SPIN_SHARE of the thesis's
    assert floor.spin_start == pytest.approx(impact - 22 * max(MIN_SPIN_SHARE, (SHORT_TURN + 0.01) / (2.0 * math.pi)))
    for w, start, once_more in (
        (way, 0, spin_from(way, 0)),
        (way, wait, spin_from(way, wait, may_shorten=False)),
        (SHORT_TURN - 0.1, wait, spin_from(SHORT_TURN - 0.1, wait)),
    ):
        assert once_more.turn == pytest.approx(2.0 * math.pi + w)
        assert once_more.spin_start == start


def test_a_strikes_candidates_keep_its_first_candidates_way_round_and_spin_start():
    """Newton's candidates move the aim a little; one whose way round crosses a bound keeps the first
    candidate's rounds and spin start, so the plan moves continuously with the aim."""
    first = spin_from(SHORT_TURN + 0.05, 30)
    below = spin_from(SHORT_TURN - 0.05, 30, first=first)
    assert below.turn == pytest.approx(SHORT_TURN - 0.05) and below.spin_start == first.spin_start
    alone = spin_from(SHORT_TURN - 0.05, 30)  # on its own it would go round once more, from the wait
    assert alone.turn == pytest.approx(2.0 * math.pi + SHORT_TURN - 0.05) and alone.spin_start == 30
    once_more = spin_from(MIN_TURN - 0.05, 0)  # no wait: once more round, kept across MIN_TURN
    assert spin_from(MIN_TURN + 0.05, 0, first=once_more).turn == pytest.approx(2.0 * math.pi + MIN_TURN + 0.05)


def test_a_lunge_strikes_as_fast_as_a_blow_in_place():
    """The head-first blow after a lunge's long wind-up is no slower than the same blow struck in place
    (before this, the spin was spread over the whole wind-up and hit at a third of the speed)."""
    params = StrikeParams()
    lunge = plan_head_first_strike(
        StrikeRequest(FIGHTER, Weapon(), Target(position=STEPPING["lunge"]), np.eye(4), params, strike_footwork)
    )
    here = plan_head_first_strike(
        StrikeRequest(FIGHTER, Weapon(), Target(position=(0.0, -1.5, 0.0)), np.eye(4), params, strike_footwork)
    )
    assert lunge.plan.decision == "lunge" and here.plan.decision == "in_place"
    assert lunge.phases["impact"] > here.phases["impact"]
    assert lunge.head_speed > 0.8 * here.head_speed, (lunge.head_speed, here.head_speed)


def test_the_strike_reports_each_phase_s_length():
    strike = plan_strike(
        FIGHTER, Weapon(), Target(position=STEPPING["lunge"]), np.eye(4), StrikeParams(), strike_footwork
    )
    seconds = strike.phase_seconds
    assert list(seconds) == ["windup", "strike", "follow", "recovery"]
    assert sum(seconds.values()) == pytest.approx((strike.frame_count - 1) / strike.fps)
    thesis = phase_seconds(phase_frames(StrikeParams()).as_dict(), strike.fps)
    assert seconds["strike"] == thesis["strike"] and seconds["follow"] == thesis["follow"]  # the arm's own phases
    assert seconds["windup"] > thesis["windup"] + 0.5  # it waited for the feet


def _yaws(strike, role: str) -> np.ndarray:
    """A bone's world heading (F,) radians, unwrapped: its turn from rest about +Z (solve frame)."""
    rig = strike.frame.rig
    i = rig.index(role)
    turn = strike.pose.rotations[:, i] @ rig.rest_rotations[i].T
    return np.unwrap(np.arctan2(turn[:, 1, 0], turn[:, 0, 0]))


@pytest.mark.parametrize("where", ["turn_behind", "turn_and_lunge"])
def test_the_pivot_turn_is_led_by_the_pelvis_with_the_eyes_ahead(where):
    """Issue 16: the pivoting foot's ball holds while the body turns about it; the pelvis leads the turn, the
    chest follows it within the twist limit and the head looks ahead of it."""
    params = StrikeParams()
    strike = plan_strike(FIGHTER, Weapon(), Target(position=STEPPING[where]), np.eye(4), params, strike_footwork)
    assert strike.plan.zone == "behind" and abs(strike.plan.turn_deg) > 90.0
    way = math.copysign(1.0, strike.plan.turn_deg)  # + left
    rig = strike.frame.rig
    ball = strike.pose.heads[:, rig.index("ball_l" if way > 0 else "ball_r")]  # the foot on the turning side
    pelvis, chest, head = (_yaws(strike, r) for r in ("pelvis", "spine_03", "head"))
    turning = np.flatnonzero(way * np.gradient(pelvis) > math.radians(2.0))  # over 2° a frame
    first = turning[0]
    pivoting = turning[turning < first + round(0.3 * params.fps)]  # the pivot's first 0.3 s
    np.testing.assert_allclose(ball[pivoting, :2], np.broadcast_to(ball[0, :2], (len(pivoting), 2)), atol=1e-6)
    assert np.all(way * (pelvis - chest)[pivoting] > math.radians(3.0))  # the chest lags
    assert np.all(way * (head - pelvis)[pivoting] > 0.0)  # the head looks ahead
    assert np.max(np.abs(chest - pelvis)) <= math.radians(params.twist_limit) + 1e-9
