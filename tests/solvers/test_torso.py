"""Torso twist (section 3.4, formula 3.5): the normalised shares, the curve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.geometry import rot_z
from solvers.params import StrikeParams, Target, Weapon
from solvers.phases import phase_frames
from solvers.quality import spine_twist
from solvers.rig import Rig
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike
from solvers.torso import (
    FOLLOW_HOLD,
    share_weights,
    torso_world_rotations,
    twist_curve,
    twist_keys,
)

RIG = fighter_rig()
PARAMS = StrikeParams()


def yaw_of(rotations: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Yaw (radians) of world rotations relative to a rest rotation, for turns about +Z."""
    delta = rotations @ rest.T
    return np.arctan2(delta[..., 1, 0], delta[..., 0, 0])


def test_formula_3_5_shares_are_normalised() -> None:
    shares = share_weights(RIG, PARAMS)
    expected = {"pelvis": 0.6 / 1.5, "spine_01": 0.4 / 1.5, "spine_02": 0.3 / 1.5, "spine_03": 0.2 / 1.5}
    assert shares == pytest.approx(expected)
    assert sum(shares.values()) == pytest.approx(1.0)  # the chest turns by α, not 1.5·α


def test_shares_renormalise_over_the_bones_a_rig_has() -> None:
    roles = {r: b for r, b in RIG.roles.items() if r not in ("spine_02", "spine_03")}
    short = Rig(RIG.names, RIG.parents, RIG.heads, RIG.tails, RIG.rest_rotations, roles)
    assert share_weights(short, PARAMS) == pytest.approx({"pelvis": 0.6, "spine_01": 0.4})
    with pytest.raises(ValueError, match="twist_shares"):
        share_weights(short, StrikeParams(twist_shares=(0.0, 0.0, 0.3, 0.2)))


def test_each_bone_turns_by_its_cumulative_share_about_world_up() -> None:
    twist = np.radians([0.0, 30.0, -45.0])
    rots = torso_world_rotations(RIG, twist, np.zeros(3), PARAMS)
    cumulative = np.cumsum(np.array([0.6, 0.4, 0.3, 0.2]) / 1.5)
    for role, share in zip(("pelvis", "spine_01", "spine_02", "spine_03"), cumulative, strict=True):
        rest = RIG.rest_rotations[RIG.index(role)]
        np.testing.assert_allclose(yaw_of(rots[role], rest), share * twist, atol=1e-12)
        np.testing.assert_allclose(rots[role] @ rest.T @ [0.0, 0.0, 1.0], np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(yaw_of(rots["spine_03"], RIG.rest_rotations[RIG.index("spine_03")]), twist, atol=1e-12)


def test_twist_keys_counter_twist_then_drive_past_the_target() -> None:
    assert twist_keys(0.0, PARAMS) == (-25.0, 15.0)  # right hand: wind up to the right, drive to the left
    assert twist_keys(60.0, PARAMS) == (-25.0, 70.0)  # clamped to twist_limit
    left_hand = StrikeParams(strike_side="l")
    assert twist_keys(0.0, left_hand) == (25.0, -15.0)
    assert twist_keys(-80.0, PARAMS) == (-25.0, -65.0)
    tight = StrikeParams(twist_limit=10.0)
    assert twist_keys(50.0, tight) == (-10.0, 10.0)


def test_twist_curve_shape() -> None:
    ph = phase_frames(PARAMS)
    curve = np.degrees(twist_curve(40.0, ph, PARAMS))
    windup, peak = twist_keys(40.0, PARAMS)
    assert curve[0] == pytest.approx(0.0) and curve[-1] == pytest.approx(0.0)
    assert curve[ph.strike_start] == pytest.approx(windup)
    assert curve[ph.impact] == pytest.approx(peak)
    assert int(np.argmax(curve)) == ph.impact  # the peak is at the impact, in sync with the arm
    assert curve[ph.follow_end] == pytest.approx(FOLLOW_HOLD * peak)
    assert np.all(np.abs(curve) <= PARAMS.twist_limit + 1e-9)  # PCHIP slopes: no overshoot past the keys
    d = np.diff(curve)
    assert np.max(np.abs(np.diff(d))) < 0.5 * np.max(np.abs(d))  # no velocity jump between frames
    held = twist_curve(40.0, phase_frames(StrikeParams(return_to_stance=False)), StrikeParams(return_to_stance=False))
    assert math.degrees(held[-1]) == pytest.approx(FOLLOW_HOLD * peak)


def test_rot_z() -> None:
    np.testing.assert_allclose(rot_z(np.array(math.pi / 2)) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 45.0, -60.0])
def test_the_posed_chest_turns_as_planned(angle: float) -> None:
    d = 1.6
    base = (d * math.sin(math.radians(angle)), -d * math.cos(math.radians(angle)), 0.0)
    s = plan_strike(RIG, Weapon(), Target(position=base), np.eye(4), PARAMS)
    twist = spine_twist(s.frame.rig, s.pose)
    _, peak = twist_keys(s.plan.strike_angle, PARAMS)
    assert twist[s.phases["impact"]] == pytest.approx(peak, abs=1e-9)
    assert abs(twist[0]) < 1e-9 and abs(twist[-1]) < 1e-9


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=6),
    st.tuples(*[st.floats(0.0, 1.0)] * 4).filter(lambda w: sum(w) > 1e-3),
)
def test_chest_always_turns_by_the_whole_twist(twist: list[float], shares: tuple) -> None:
    params = StrikeParams(twist_shares=shares)
    t = np.asarray(twist)
    rots = torso_world_rotations(RIG, t, np.zeros_like(t), params)
    for r in rots.values():
        assert np.all(np.isfinite(r))
    chest = yaw_of(rots["spine_03"], RIG.rest_rotations[RIG.index("spine_03")])
    np.testing.assert_allclose(np.cos(chest - t), 1.0, atol=1e-12)
