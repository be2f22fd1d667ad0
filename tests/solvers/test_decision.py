"""Decision (fig. 4.1) and zone (section 3.4, formula 3.4): both sides of every radius and boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.decision import (
    ARM_USE,
    MAX_DESCENT,
    Plan,
    arm_reach,
    body_radius,
    classify_zone,
    cos_angle,
    derive_radii,
    grip_offset,
    head_reach,
    leg_length,
    pivot_centre,
    plan,
    standing_centre,
)
from solvers.geometry import FORWARD, signed_angle
from solvers.head_path import WRIST_BEND
from solvers.limbs import MAX_FLEXION, limb_from_rig, offset_limb
from solvers.params import StrikeParams, Weapon
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import TIP_FLEXION_MARGIN, _tip_local, _wrist_bend
from solvers.trajectory import end_point_height

RIG = fighter_rig()
WEAPON = Weapon()
PARAMS = StrikeParams()
EPS = 1e-6


def target_at(distance_to_surface: float, angle_deg: float, radius: float = 0.3) -> np.ndarray:
    """Capsule base whose surface is ``distance_to_surface`` from the fighter's centre at ``angle_deg``."""
    d = distance_to_surface + radius
    a = math.radians(angle_deg)
    centre = RIG.heads[RIG.index("pelvis"), :2]
    return np.array([centre[0] + d * math.sin(a), centre[1] - d * math.cos(a), 0.0])


def decide(distance: float, angle: float = 0.0, params: StrikeParams = PARAMS) -> Plan:
    return plan(RIG, WEAPON, target_at(distance, angle), 0.9, 0.3, params)


def standing_target(distance_to_surface: float, angle_deg: float, radius: float = 0.3) -> np.ndarray:
    """Capsule base ``distance_to_surface`` from where the fighter strikes at ``angle_deg`` from: behind,
    from where the pivot turn leaves it (decision.standing_centre)."""
    d, a = distance_to_surface + radius, math.radians(angle_deg)
    standing = standing_centre(RIG, angle_deg, PARAMS)
    return np.array([standing[0] + d * math.sin(a), standing[1] - d * math.cos(a), 0.0])


def test_formula_3_4_cosine_and_the_sign_from_atan2() -> None:
    forward = np.array([0.0, -1.0, 0.0])
    assert cos_angle(forward, np.array([1.0, -1.0, 0.0])) == pytest.approx(1 / math.sqrt(2))
    assert signed_angle(forward, np.array([1.0, -1.0, 0.0])) == pytest.approx(45.0)  # left (+X) is positive
    assert signed_angle(forward, np.array([-1.0, -1.0, 0.0])) == pytest.approx(-45.0)
    assert signed_angle(forward, np.array([0.0, 1.0, 0.0])) == pytest.approx(180.0)
    for b in np.random.default_rng(0).normal(size=(20, 3)):
        assert math.cos(math.radians(signed_angle(forward, b * [1, 1, 0]))) == pytest.approx(
            cos_angle(forward, b * [1, 1, 0])
        )


@pytest.mark.parametrize(
    ("angle", "zone"),
    [
        (0.0, "front"),
        (-20.0, "front"),
        (-20.0 - EPS, "right"),
        (30.0, "front"),
        (30.0 + EPS, "left"),
        (90.0 - EPS, "left"),
        (90.0, "behind"),
        (-80.0 + EPS, "right"),
        (-80.0, "behind"),
        (179.0, "behind"),
        (-179.0, "behind"),
    ],
)
def test_zone_both_sides_of_every_boundary(angle: float, zone: str) -> None:
    assert classify_zone(angle, PARAMS) == zone
    assert decide(1.2, angle).zone == zone


def test_zone_boundaries_are_parameters() -> None:
    p = StrikeParams(front_min_angle=-5.0, front_max_angle=5.0, left_max_angle=120.0, right_min_angle=-120.0)
    assert classify_zone(10.0, p) == "left"
    assert classify_zone(-10.0, p) == "right"
    assert classify_zone(100.0, p) == "left"
    assert classify_zone(-100.0, p) == "right"


def test_radii_from_rig_and_weapon_by_hand() -> None:
    arm = 0.29 + 0.27 + 0.07  # upper arm + forearm + wrist→weapon socket of the fighter
    assert arm_reach(RIG, "r") == pytest.approx(arm)
    assert grip_offset(RIG, "r") == pytest.approx(0.07)
    assert leg_length(RIG) == pytest.approx(0.42 + 0.425)
    impact_z = 0.9 + end_point_height(0.9, PARAMS.k)  # formula 3.2 above the capsule centre
    shoulder_z = 1.43 - PARAMS.crouch * (0.42 + 0.425)
    # the handle 90 - 50 = 40 deg off the forearm, the chain and head 45 deg further (decision.head_reach)
    x = ARM_USE * arm + 0.5 * math.cos(math.radians(40.0)) + 0.44 * math.cos(math.radians(85.0))
    y = 0.5 * math.sin(math.radians(40.0)) + 0.44 * math.sin(math.radians(85.0))
    reach = math.hypot(x, y)
    assert head_reach(RIG, WEAPON, PARAMS) == pytest.approx(reach)
    assert 1.2 < reach < ARM_USE * arm + WEAPON.length  # shorter than arm and weapon in one line
    expected = math.sqrt(reach**2 - (shoulder_z - impact_z) ** 2)
    radii = derive_radii(RIG, WEAPON, PARAMS, impact_z)
    assert radii.strike == pytest.approx(expected)
    assert radii.lunge - radii.strike == pytest.approx(0.8 * (0.42 + 0.425))
    assert 0.0 < radii.too_close < radii.preferred < radii.strike < radii.lunge


def test_a_low_point_close_by_is_too_close() -> None:
    """Below the shoulder by more than MAX_DESCENT the blow cannot come down onto it: at knee height the
    too-close radius is set by that angle, not by the drawn-in reach (which is shorter than the drop)."""
    shoulder_z = 1.43 - PARAMS.crouch * (0.42 + 0.425)
    radii = derive_radii(RIG, WEAPON, PARAMS, 0.5)
    assert radii.too_close == pytest.approx((shoulder_z - 0.5) / math.tan(math.radians(MAX_DESCENT)))
    assert radii.too_close < radii.strike


@pytest.mark.parametrize("impact_z", [0.95, 1.3, 1.6])  # hip to head: where the drawn-in reach sets the radius
def test_too_close_leaves_the_folded_arm_room_to_spin_the_head(impact_z: float) -> None:
    """The head-first head spins on a taut chain, so the arm must hold the handle's tip a chain length inside
    the head. At the old radius the arm, folded to its limit, had no room left for Newton's corrections
    (misses of up to 25 cm, four chaotic bench targets); the radius must leave it at least 5 cm."""
    arm = limb_from_rig(RIG, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)
    bend = _wrist_bend(RIG, "r", WRIST_BEND)
    tip_arm = offset_limb(arm, RIG, _tip_local(RIG, "r", WEAPON.handle_length, bend))
    most_folded = min(MAX_FLEXION + tip_arm.rest_flexion - arm.rest_flexion, math.pi - TIP_FLEXION_MARGIN)
    nearest_head = tip_arm.reach_at(most_folded) + WEAPON.chain_length  # from the shoulder
    shoulder_z = 1.43 - PARAMS.crouch * (0.42 + 0.425)
    too_close = derive_radii(RIG, WEAPON, PARAMS, impact_z).too_close
    assert math.hypot(too_close, shoulder_z - impact_z) >= nearest_head + 0.05
    assert decide(too_close - 0.01).decision == "step_back"


def test_decision_on_both_sides_of_every_radius() -> None:
    r = decide(1.0).radii
    assert decide(r.too_close - EPS).decision == "step_back"
    assert decide(r.too_close + EPS).decision == "in_place"
    assert decide(r.strike - EPS).decision == "in_place"
    assert decide(r.strike + EPS).decision == "lunge"
    assert decide(r.lunge - EPS).decision == "lunge"
    far = decide(r.lunge + EPS)
    assert far.decision == "out_of_reach"
    assert "lunge reaches" in far.reason and f"{r.lunge:.2f}" in far.reason


def test_overridden_radii_are_used() -> None:
    p = StrikeParams(strike_radius=1.0, too_close_radius=0.5, lunge_radius=1.5)
    assert decide(0.49, params=p).decision == "step_back"
    assert decide(0.51, params=p).decision == "in_place"
    assert decide(1.01, params=p).decision == "lunge"
    assert decide(1.51, params=p).decision == "out_of_reach"
    only_strike = StrikeParams(strike_radius=0.4)  # a derived too-close radius stays below it
    radii = decide(0.3, params=only_strike).radii
    assert radii.too_close < radii.strike == 0.4


def test_inconsistent_override_names_the_field() -> None:
    with pytest.raises(ValueError, match="too_close_radius"):
        decide(1.0, params=StrikeParams(too_close_radius=4.0))
    with pytest.raises(ValueError, match="lunge_radius"):
        decide(1.0, params=StrikeParams(lunge_radius=0.5))


@pytest.mark.parametrize("angle", [0.0, 50.0, -60.0, 150.0])
def test_lunge_and_step_back_displacements_leave_the_preferred_distance(angle: float) -> None:
    r = decide(1.0).radii
    for distance, kind in ((r.strike + 0.2, "lunge"), (r.too_close - 0.3, "step_back")):
        p = plan(RIG, WEAPON, standing_target(distance, angle), 0.9, 0.3, PARAMS)
        assert p.decision == kind
        standing = p.centre + p.turn_shift  # behind: the move starts where the pivot left the body
        after = p.target[:2] - (standing + p.displacement)
        assert np.linalg.norm(after) - 0.3 == pytest.approx(r.preferred)
        toward = (p.target[:2] - standing) @ p.displacement
        assert (toward > 0) == (kind == "lunge")
    assert np.all(plan(RIG, WEAPON, standing_target(1.2, angle), 0.9, 0.3, PARAMS).displacement == 0.0)


@pytest.mark.parametrize("angle", [150.0, -120.0, 180.0, 100.0])
def test_behind_plans_a_pivot_on_the_lead_ball_that_faces_the_target(angle: float) -> None:
    p = decide(1.2, angle)
    assert p.zone == "behind"
    assert p.strike_angle == pytest.approx(0.0, abs=1e-3)  # it faces the target from where it stands
    turn = math.radians(p.turn_deg)
    ball = RIG.heads[RIG.index("ball_l" if turn > 0 else "ball_r"), :2]  # the foot on the side it turns to
    c = p.centre - ball
    np.testing.assert_allclose(p.turn_shift, pivot_centre(RIG, turn) - p.centre)
    np.testing.assert_allclose(np.linalg.norm(p.centre + p.turn_shift - ball), np.linalg.norm(c))  # about the ball
    assert np.linalg.norm(p.turn_shift) == pytest.approx(2 * np.linalg.norm(c) * abs(math.sin(turn / 2)))
    assert p.distance == pytest.approx(np.linalg.norm(p.target[:2] - p.centre - p.turn_shift) - 0.3)
    side = decide(1.2, 60.0)
    assert side.turn_deg == 0.0 and side.strike_angle == pytest.approx(60.0)
    assert np.all(side.turn_shift == 0.0)


def test_the_pivot_turn_is_a_smooth_function_of_the_target() -> None:
    """A fixed count of fixed-point rounds: 1 mm of target moves the turn by a smooth, small amount."""
    base = decide(0.9, 150.0)
    for step in ([0.001, 0.0, 0.0], [0.0, 0.001, 0.0]):
        moved = plan(RIG, WEAPON, target_at(0.9, 150.0) + step, 0.9, 0.3, PARAMS)
        assert abs(moved.turn_deg - base.turn_deg) < 0.1
        assert np.linalg.norm(moved.turn_shift - base.turn_shift) < 0.001


def test_target_on_top_of_the_fighter_is_refused() -> None:
    centre = RIG.heads[RIG.index("pelvis")] * [1, 1, 0]
    with pytest.raises(ValueError, match="inside the fighter"):
        plan(RIG, WEAPON, centre, 0.9, 0.3, PARAMS)


def test_target_just_outside_the_fighter_steps_back() -> None:
    gap = body_radius(RIG) + 1e-3
    p = plan(RIG, WEAPON, target_at(gap, 10.0), 0.9, 0.3, PARAMS)
    assert p.decision == "step_back"
    assert np.all(np.isfinite(p.displacement))


def test_unreachable_height_is_out_of_reach() -> None:
    high = target_at(1.0, 0.0) + [0.0, 0.0, 2.5]  # aimed 2.5 m above our ground: beyond arm + weapon
    p = plan(RIG, WEAPON, high, 0.9, 0.3, PARAMS)
    assert p.decision == "out_of_reach" and "height" in p.reason


@settings(max_examples=80, deadline=None)
@given(st.floats(-0.5, 4.0), st.floats(-180.0, 180.0), st.floats(-0.3, 0.3))
def test_decisions_follow_the_radii_everywhere(distance: float, angle: float, ground: float) -> None:
    if distance < body_radius(RIG):
        with pytest.raises(ValueError, match="inside the fighter"):
            plan(RIG, WEAPON, target_at(distance, angle) + [0, 0, ground], 0.9, 0.3, PARAMS)
        return
    p = plan(RIG, WEAPON, target_at(distance, angle) + [0, 0, ground], 0.9, 0.3, PARAMS)
    r = p.radii
    assert np.isfinite([p.angle, p.distance, *p.displacement, p.turn_deg]).all()
    expected = (
        "out_of_reach"
        if p.distance > r.lunge
        else "lunge"
        if p.distance > r.strike
        else "step_back"
        if p.distance < r.too_close
        else "in_place"
    )
    assert p.decision == expected
    assert -180.0 <= p.angle <= 180.0
    assert p.zone == classify_zone(p.angle, PARAMS)


@pytest.mark.parametrize("side", ["r", "l"])
@pytest.mark.parametrize("edge", [90.0, -80.0])  # the behind zone's edges (section 3.4): behind from there on
def test_across_the_behind_zone_s_edge_the_decision_holds(edge: float, side: str) -> None:
    """The pivot on the foot the turn goes toward leaves the target about as far as it was, so 0.2° across
    the edge (a turn of 80-90° against none) does not change what the fighter does."""
    params = StrikeParams(strike_side=side)
    r = plan(RIG, WEAPON, target_at(1.0, 0.0), 0.9, 0.3, params).radii
    body = body_radius(RIG)
    for distance in (0.5 * (body + r.too_close), 0.5 * (r.too_close + r.strike), 0.5 * (r.strike + r.lunge)):
        inside = plan(RIG, WEAPON, target_at(distance, edge + math.copysign(0.1, edge)), 0.9, 0.3, params)
        outside = plan(RIG, WEAPON, target_at(distance, edge - math.copysign(0.1, edge)), 0.9, 0.3, params)
        assert inside.zone == "behind" and outside.zone != "behind"
        assert inside.decision == outside.decision, (distance, inside.reason, outside.reason)
        assert abs(inside.distance - outside.distance) < 0.05  # 0.2 m with the pivot on the far foot
