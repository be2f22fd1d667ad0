"""Head-first strikes (issue 14): the head's planned spin, the chain's inverse, the arm that holds the
planned tip, and the planner's hit, smoothness and placement invariance. No Blender."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers import head_first
from solvers.bench.quality_grid import grid, solve
from solvers.body import target_segment
from solvers.decision import FORWARD
from solvers.flail import chain_spec
from solvers.footwork import strike_footwork
from solvers.frame import SolveFrame
from solvers.geometry import rot_z
from solvers.head_first import (
    HEAD_FIRST_CANDIDATES,
    MAX_STEP,
    NEWTON_STEPS,
    NEWTON_TOLERANCE,
    AimNewton,
    capsule_gap,
    dip_before,
    elbow_sides,
    head_centre_aim,
    on_target,
    plan_head_first_strike,
    plan_head_first_strikes,
)
from solvers.head_path import (
    APPROACH_TURN,
    FIRST_TOUCH_DEPTH,
    LIFT_SHARE,
    REACH_POWER,
    Obstacle,
    TipPath,
    _flung_reach,
    approach_point,
    plan_head_path,
    rod_tip,
    spin_basis,
)
from solvers.limbs import limb_from_rig, offset_limb, solve_limb
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality.report import IMPACT_SPEED_MIN, strike_report
from solvers.request import StrikeRequest
from solvers.rig import forward_kinematics, local_quats_from_world, normalized
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike
from solvers.strike_chain import simulate_strikes

FIGHTER = fighter_rig()
WEAPON = Weapon()
G = np.array([0.0, 0.0, -9.81])
CASES = {  # target positions round the built-in fighter (facing −Y): in place, to the right, a lunge left
    "front": (0.0, -1.5, 0.0),
    "right": (-1.0, -1.1, 0.0),
    "left_lunge": (1.1, -0.9, 0.0),
}


def _strike(position: tuple[float, float, float], world: np.ndarray | None = None, **params):
    world = np.eye(4) if world is None else world
    return plan_head_first_strike(
        StrikeRequest(FIGHTER, WEAPON, Target(position=position), world, StrikeParams(**params), strike_footwork)
    )


@pytest.fixture(scope="module")
def struck() -> dict:
    return {name: _strike(pos) for name, pos in CASES.items()}


# --------------------------------------------------------------------------------------------------
# the chain's inverse


@settings(max_examples=40, deadline=None)
@given(
    amplitude=st.lists(st.floats(0.0, 0.5), min_size=3, max_size=3),
    frequency=st.lists(st.floats(0.1, 4.0), min_size=3, max_size=3),
    length=st.floats(0.1, 1.5),
)
def test_the_tip_is_always_a_chain_length_from_the_head(amplitude, frequency, length) -> None:
    t = np.linspace(0.0, 1.0, 241)
    head = np.stack([a * np.sin(2 * math.pi * f * t) for a, f in zip(amplitude, frequency, strict=True)], axis=1)
    tip = rod_tip(head, t[1] - t[0], length, G)
    assert np.allclose(np.linalg.norm(tip - head, axis=1), length, atol=1e-12)


def test_a_head_at_rest_hangs_under_the_tip_and_a_spinning_one_is_pulled_from_inside() -> None:
    t = np.linspace(0.0, 1.0, 801)
    still = np.zeros((len(t), 3))
    assert np.allclose(rod_tip(still, t[1] - t[0], 0.4, G), [0.0, 0.0, 0.4])
    radius, rate = 1.1, 12.0  # a level circle: the pull is toward its centre, tilted up against gravity
    head = np.stack([radius * np.cos(rate * t), radius * np.sin(rate * t), np.zeros_like(t)], axis=1)
    tip = rod_tip(head, t[1] - t[0], 0.4, G)
    k = slice(10, -10)  # away from the one-sided differences at the ends
    inward = -head[k] / radius
    want = rate**2 * radius * inward + np.array([0.0, 0.0, 9.81])
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    assert np.allclose((tip[k] - head[k]) / 0.4, want, atol=1e-4)


def test_against_drag_the_chain_pulls_the_head_along_its_travel() -> None:
    """A head gliding at a steady speed with no gravity needs a pull only to beat the chain's damping:
    the tip leads it along its travel by the chain's length (without the drag term it is undefined)."""
    t = np.linspace(0.0, 1.0, 201)
    velocity = np.array([3.0, -1.0, 2.0])
    head = t[:, None] * velocity
    tip = rod_tip(head, t[1] - t[0], 0.4, np.zeros(3), drag=0.5)
    assert np.allclose(tip - head, 0.4 * velocity / np.linalg.norm(velocity), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    distance=st.floats(0.5, 1.2),
    height=st.floats(0.3, 1.9),
    touch_radius=st.floats(0.2, 0.5),
    sideways=st.floats(-0.1, 0.1),
    tilt=st.floats(-30.0, 120.0),
    loop_tilt=st.sampled_from([0.0, 35.0]),
)
def test_the_planned_head_first_touches_the_target_at_the_aim(
    distance, height, touch_radius, sideways, tilt, loop_tilt
) -> None:
    """Over the quarter turn before the aim the spin's circle stays outside the target's cylinder (to twice
    FIRST_TOUCH_DEPTH: the dip is measured at 1° steps), wherever the target stands against the shoulder."""
    shoulder = np.array([0.0, 0.0, 1.45])
    axis = np.array([sideways, -(distance + touch_radius), 0.0])
    facing = normalized(np.array([0.0, -distance, 0.0]) - axis)
    aim = axis + touch_radius * facing + np.array([0.0, 0.0, height])
    body = np.array([0.3, 0.0, 0.0])
    e1, e2, _ = spin_basis(shoulder, aim, "r", math.radians(tilt), math.radians(loop_tilt), body, axis, touch_radius).T
    before = np.linspace(-0.5 * math.pi, 0.0, 2001)[:-1]
    reach = float(np.linalg.norm(aim - shoulder))
    path = shoulder + reach * (np.cos(before)[:, None] * e1 + np.sin(before)[:, None] * e2)
    assert touch_radius - np.linalg.norm((path - axis)[:, :2], axis=1).min() <= 2.0 * FIRST_TOUCH_DEPTH


@settings(max_examples=60, deadline=None)
@given(
    bearing=st.floats(-math.pi, math.pi),
    radius=st.floats(0.1, 0.6),
    height=st.floats(0.0, 2.0),
    along=st.floats(-1.0, 1.0),
    up=st.floats(-1.0, 1.0),
    turn=st.floats(0.0, 0.6),
)
def test_the_approach_point_turns_e_round_the_target_toward_where_the_head_comes_from(
    bearing, radius, height, along, up, turn
) -> None:
    axis = np.array([0.3, -1.4, 0.0])
    out = np.array([math.cos(bearing), math.sin(bearing), 0.0])
    tangent = np.cross([0.0, 0.0, 1.0], out)
    point = axis + radius * out + [0.0, 0.0, height]
    travel = along * tangent + up * np.array([0.0, 0.0, 1.0]) - 0.05 * out  # level along the side, or up/down
    turned = approach_point(point, axis, travel, turn)
    # on the same ring of the target, at most ``turn`` round it
    assert turned[2] == pytest.approx(height, abs=1e-12)
    assert np.linalg.norm((turned - axis)[:2]) == pytest.approx(radius, rel=1e-12)
    assert np.linalg.norm(turned - point) <= turn * radius + 1e-12
    # upstream, by the travel's share along the side: there the same travel goes into the target, its inward
    # part grown from 0.05 by the turned normal's component against the travel
    normal = normalized(np.array([*(turned - axis)[:2], 0.0]))
    share = along / np.linalg.norm(travel)
    inward = -(travel @ normal)
    assert inward > 0.0
    assert inward == pytest.approx(0.05 * math.cos(turn * share) + along * math.sin(turn * share), abs=1e-12)


def test_a_level_travel_turns_e_in_full_and_one_straight_down_leaves_it() -> None:
    axis, point, turn = np.array([0.0, -1.5, 0.0]), np.array([0.0, -1.2, 0.9]), APPROACH_TURN["side_swing"]
    across = approach_point(point, axis, np.array([1.0, 0.0, 0.0]), turn)  # right to left, past its front
    assert math.atan2(-across[0], across[1] + 1.5) == pytest.approx(turn)  # turned to the right, upstream
    assert np.array_equal(approach_point(point, axis, np.array([0.0, 0.0, -1.0]), turn), point)
    assert np.array_equal(approach_point(point, axis, np.array([1.0, 0.0, 0.0]), 0.0), point)  # an overhead's


@pytest.mark.parametrize("tilt", [10.0, 80.0, 115.0])
def test_a_target_at_the_shoulders_height_keeps_the_blows_tilt_and_a_low_one_levels_it(tilt: float) -> None:
    shoulder, axis, body = np.array([0.0, 0.0, 1.45]), np.array([0.0, -1.2, 0.0]), np.array([0.3, 0.0, 0.0])
    level_aim = np.array([0.0, -0.9, 1.45])
    free = spin_basis(shoulder, level_aim, "r", math.radians(tilt), 0.0, body)
    held = spin_basis(shoulder, level_aim, "r", math.radians(tilt), 0.0, body, axis, 0.3)
    assert np.allclose(free, held)
    knee = spin_basis(shoulder, np.array([0.0, -0.9, 0.5]), "r", math.radians(tilt), 0.0, body, axis, 0.3)
    assert abs(knee[2, 1]) < math.sin(math.radians(30.0))  # travel at the aim within 30° of level


# --------------------------------------------------------------------------------------------------
# the arm that holds the planned tip


@settings(max_examples=30, deadline=None)
@given(
    offset=st.tuples(st.floats(-0.1, 0.1), st.floats(0.05, 0.6), st.floats(-0.1, 0.5)),
    direction=st.tuples(st.floats(-1, 1), st.floats(-1, -0.2), st.floats(-1, 1)),
    share=st.floats(0.1, 0.95),
)
def test_an_offset_limb_puts_a_point_rigid_with_the_hand_on_its_target(offset, direction, share) -> None:
    rig = SolveFrame.from_armature(np.eye(4), FIGHTER).rig
    arm = limb_from_rig(rig, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)
    virtual = offset_limb(arm, rig, np.array(offset))
    lo, hi = virtual.reach_at(math.radians(150.0)), virtual.reach_at(math.radians(10.0))
    shoulder = rig.heads[arm.upper]
    d = np.array(direction) / np.linalg.norm(direction)
    target = shoulder + (lo + share * (hi - lo)) * d
    pose = solve_limb(virtual, shoulder, target, shoulder + np.array([0.5, 0.3, -0.8]), 0.0, math.radians(150.0))
    world = np.array(rig.rest_rotations)
    world[arm.upper], world[arm.lower] = pose.upper_rotation, pose.lower_rotation
    world[arm.end] = pose.lower_rotation @ arm.end_relative
    for child in range(rig.bone_count):  # the hand's children follow it
        parent = rig.parents[child]
        if parent >= 0 and child not in (arm.upper, arm.lower, arm.end) and parent in (arm.lower, arm.end):
            world[child] = world[parent] @ rig.rest_rotations[parent].T @ rig.rest_rotations[child]
    fk = forward_kinematics(rig, local_quats_from_world(rig, world[None]), np.zeros((1, rig.bone_count, 3)))
    point = fk.heads[0, arm.end] + fk.rotations[0, arm.end] @ np.array(offset)
    assert np.linalg.norm(point - target) < 1e-9


def test_the_arm_holds_the_handle_tip_on_the_planned_path(struck) -> None:
    seed = plan_strike(FIGHTER, WEAPON, Target(position=CASES["front"]), np.eye(4), StrikeParams(), strike_footwork)
    tip = struck["front"].handle_tip  # a reachable tip path: the one the planner made
    held = plan_strike(
        FIGHTER, WEAPON, Target(position=CASES["front"]), np.eye(4), StrikeParams(), strike_footwork,
        tip_path=TipPath(tip=tip),
    )  # fmt: skip
    assert np.abs(held.handle_tip - tip).max() < 1e-6
    assert held.impact_hand_error < 1e-6 and held.frame_count == seed.frame_count
    assert not any("misses its planned" in w for w in held.warnings)


def test_a_tip_path_of_the_wrong_shape_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"tip_path.tip must be finite with shape \(49, 3\)"):
        plan_strike(FIGHTER, WEAPON, Target(), np.eye(4), StrikeParams(), tip_path=TipPath(tip=np.zeros((3, 3))))
    with pytest.raises(ValueError, match="tip_path must be a solvers.head_path.TipPath"):
        plan_strike(FIGHTER, WEAPON, Target(), np.eye(4), StrikeParams(), tip_path=np.zeros((49, 3)))
    bad_elbow = TipPath(tip=np.zeros((49, 3)), elbow_side=np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"tip_path.elbow_side must be finite with shape \(3,\) or \(49, 3\)"):
        plan_strike(FIGHTER, WEAPON, Target(), np.eye(4), StrikeParams(), tip_path=bad_elbow)


@given(
    st.tuples(*[st.floats(-1.0, 1.0) for _ in range(3)]).filter(lambda v: np.linalg.norm(v) > 0.1),
    st.floats(0.0, 1.0),
)
def test_the_elbow_never_points_up_until_the_spin_holds_the_arm(spun, share) -> None:
    """elbow_sides: unit directions; the spin's own where it holds the arm (share 1), no upward part
    where it does not (share 0), and an elbow already pointing down the same at every share."""
    spun = normalized(np.array(spun))
    sides = elbow_sides(spun, np.array([0.0, share, 1.0]))
    assert np.allclose(np.linalg.norm(sides, axis=1), 1.0)
    assert np.allclose(sides[2], spun)
    assert sides[0, 2] <= 1e-12
    if spun[2] <= 0.0:
        assert np.allclose(sides, spun)


# --------------------------------------------------------------------------------------------------
# the planner


@pytest.mark.parametrize("name", list(CASES))
def test_the_head_lands_on_the_target_point_at_speed(struck, name: str) -> None:
    s = struck[name]
    assert s.miss_m <= 0.02, f"{name}: miss {s.miss_m * 100:.1f} cm"
    assert s.head_speed >= 8.0
    assert 2 <= s.aim_evaluations <= HEAD_FIRST_CANDIDATES  # Newton stops once the head is on the aim
    assert s.impact_frame == s.phases["impact"] == s.hand_impact_frame
    # the chain starts hanging under the tip: the head straight under it, the links going down (the hand's
    # and the thigh's capsules may nudge a joint)
    hanging = s.chain.positions[0]
    assert np.abs(hanging[-1, :2] - hanging[0, :2]).max() < 0.005 and np.all(np.diff(hanging[:, 2]) < 0)
    assert np.abs(hanging[:, :2] - hanging[0, :2]).max() < 0.025


@pytest.mark.parametrize("name", list(CASES))
def test_a_side_swing_strikes_into_the_target_not_along_it(struck, name: str) -> None:
    """E on the side the head comes from: its first touch is the blow, at a punch's speed along the normal
    (E facing the shoulder: 0.02-1.7 m/s, the head brushing the surface at 23-27 m/s)."""
    s = struck[name]
    assert s.contact_frame == s.impact_frame
    assert s.speed_into_target >= IMPACT_SPEED_MIN


@pytest.mark.parametrize("blow", ["in_place/behind+135/chest/side_swing/", "step_back/behind+135/chest/side_swing/"])
def test_a_side_swing_behind_first_touches_the_target_at_the_blow(blow: str) -> None:
    """The grid's farthest such blows behind: with E turned upstream the head's first touch is the blow, on E,
    at a punch's speed. (They once went round once more, and the round before the blow passed inside the
    target; they now take the short way round, head_path.SHORT_TURN, and the lift over the target is tested
    on its own below.)"""
    case = max((c for c in grid() if c.name.startswith(blow)), key=lambda c: float(np.hypot(*c.target.position[:2])))
    s = solve(FIGHTER, WEAPON, case.target, case.params)
    assert s.contact_frame == s.impact_frame
    assert s.miss_m <= 0.02 and s.speed_into_target >= IMPACT_SPEED_MIN


def test_an_earlier_round_through_the_target_is_lifted_clear_of_it() -> None:
    """A spin of more than a turn passes the target once before the blow; with a close target that round
    would pass through it (the chain then touched the target frames early and the head was thrown off E),
    so the spin's plane is tilted up over it. A level spin at the shoulder, its head hanging 3.3 rad round
    from the aim (once more round, 9.6 rad), slowed to 66 frames so that each frame's head is seen."""
    impact, top, touch = 66, 1.8, 0.2
    shoulder = np.tile([0.2, 0.0, 1.45], (impact + 20, 1))
    aim = shoulder[0] + np.array([0.9, 0.0, 0.0])
    hanging = shoulder[0] + 0.6 * np.array([math.cos(-3.3), math.sin(-3.3), 0.0])
    axis = np.array([1.25, 0.0, 0.0])
    earlier: dict[str, float] = {}
    for name, obstacle in (("free", None), ("lifted", Obstacle(axis, touch, top))):
        plan = plan_head_path(shoulder, hanging, aim, np.eye(3), 30.0, impact, impact + 8, 0.4, G, obstacle=obstacle)
        head = plan.head[: impact + 1]
        turned = np.unwrap(np.arctan2(*(head - shoulder[0])[:, 1::-1].T))
        before = turned - turned[-1] < -math.pi  # the rounds before the last half turn
        gap = np.linalg.norm((head - axis)[:, :2], axis=1) - touch
        earlier[name] = float(np.min(np.where(head[:, 2] >= top, np.inf, gap)[before]))
    assert earlier["free"] < -0.02  # the unlifted round passes 2 cm and more inside the target
    assert earlier["lifted"] > 0.0


@settings(max_examples=40, deadline=None)
@given(power=st.floats(2.0, 6.0), rate=st.floats(1.0, 40.0), r0=st.floats(0.3, 0.8), grow=st.floats(0.0, 0.5))
def test_the_head_goes_out_as_the_spin_pulls_it(power: float, rate: float, r0: float, grow: float) -> None:
    """The head's radius is a function of the turn rate's share of its rate at LIFT_SHARE alone, not of
    time: from the hanging radius while the head is still, never back in, the blow's from there on."""
    t = np.linspace(-0.25, 1.0, 1001)
    dt, t_out, r_e = float(t[1] - t[0]), LIFT_SHARE, r0 + grow
    angle = rate * np.maximum(t, 0.0) ** power  # at rest, then any spin that speeds up
    radius = _flung_reach(angle, t, dt, t_out, r0, r_e)
    omega = np.gradient(angle, dt)
    share = np.clip(omega / np.interp(t_out, t, omega), 0.0, 1.0) ** REACH_POWER
    expected = np.where(t < t_out, r0 + grow * (1.0 - (1.0 - share) ** 3), r_e)
    np.testing.assert_allclose(radius, expected, atol=1e-12)
    assert np.all(radius[t < 0.0] == r0) and np.all(np.diff(radius) >= -1e-12)


def test_an_overhead_behind_peaks_the_hand_at_the_blow() -> None:
    """After a pivot behind, a close overhead's spin starts late and fast; with the head sent out on the
    clock the hand was as fast at the spin's start as at the blow (3.338 and 3.343 m/s), and then faster."""
    case = next(c for c in grid() if c.name.startswith("in_place/behind+135/chest/overhead/1.04"))
    report = strike_report(solve(FIGHTER, WEAPON, case.target, case.params))
    timing = next(m for m in report.metrics if m.name == "hand_peak_timing")
    assert timing.passed, f"hand fastest {timing.value:.2f} s from the blow"


def test_a_lunge_behind_is_fastest_at_the_blow_not_after_it() -> None:
    """With the tip's turn driven on past the blow at its impact acceleration, this lunge's head kept
    gaining speed and was fastest 3 frames after the impact (issue 14 asks within one)."""
    case = next(c for c in grid() if c.name.startswith("lunge/behind+180/chest/overhead/1.61"))
    strike = solve(FIGHTER, WEAPON, case.target, case.params)
    speed = np.linalg.norm(np.gradient(strike.chain.positions[:, -1], 1.0 / strike.fps, axis=0), axis=1)
    assert abs(int(np.argmax(speed)) - strike.phases["impact"]) <= 1


def test_a_turn_behind_in_place_strikes_at_a_blows_usual_pace() -> None:
    """After a 135° pivot the head hangs a short way round from the aim; once more round it came 1.5x as
    fast as the same blow in front and the wrist jerked past its limit (the grid's four hand_jerk failures).
    The short way keeps the blow's pace."""

    def case(prefix: str):
        c = next(c for c in grid() if c.name.startswith(prefix))
        return solve(FIGHTER, WEAPON, c.target, c.params)

    behind, front = case("in_place/behind+135/knee/side_swing/0.87"), case("in_place/front+0/knee/side_swing/0.87")
    assert behind.plan.turn_deg != 0.0 and front.plan.turn_deg == 0.0
    assert behind.head_speed <= 1.2 * front.head_speed, (behind.head_speed, front.head_speed)
    jerk = next(m for m in strike_report(behind).metrics if m.name == "hand_jerk")
    assert jerk.passed, jerk.value


def test_moving_the_target_a_millimetre_moves_the_blow_by_at_most_three(struck) -> None:
    base = struck["front"]
    impact = base.impact_frame
    for axis in np.eye(3):
        moved = _strike(tuple(np.add(CASES["front"], 0.001 * axis)))
        shift = np.linalg.norm(moved.chain.positions[impact, -1] - base.chain.positions[impact, -1])
        assert shift <= 0.003, f"1 mm along {axis} moved the head {shift * 1000:.2f} mm"


def test_the_fighters_placement_changes_nothing_in_its_own_frame(struck) -> None:
    yaw = math.radians(-121.0)
    rot = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    world = np.eye(4)
    world[:3, :3], world[:3, 3] = rot, (3.0, -2.0, 0.0)
    placed = _strike(tuple(rot @ np.array(CASES["right"]) + world[:3, 3]), world)
    base = struck["right"]
    head = (placed.chain.positions[:, -1] - world[:3, 3]) @ rot
    assert np.abs(head - base.chain.positions[:, -1]).max() < 5e-4
    assert np.abs(placed.local_quats - base.local_quats).max() < 1e-6


def test_the_same_inputs_give_the_same_strike_and_progress_hears_every_batch(struck) -> None:
    heard: list[tuple[int, int]] = []
    again = plan_head_first_strike(
        StrikeRequest(FIGHTER, WEAPON, Target(position=CASES["front"]), np.eye(4), StrikeParams(), strike_footwork),
        progress=lambda done, most: heard.append((done, most)),
    )
    base = struck["front"]
    assert np.array_equal(again.local_quats, base.local_quats)
    assert np.array_equal(again.chain.positions, base.chain.positions)
    assert heard == [(1 + n, HEAD_FIRST_CANDIDATES) for n in range(again.aim_evaluations)]


def _crowd() -> list[StrikeRequest]:
    """Fighters that cannot all share a chain run: placed and turned apart, a lunge, a step back, an overhead,
    a wider target, a heavier flail, and one out of reach."""
    turned = np.eye(4)
    turned[:3, :3] = rot_z(math.radians(37.0))
    turned[:3, 3] = [4.0, -2.0, 0.0]
    heavy = Weapon(head_mass=2.5, link_count=9)
    rows = [
        (WEAPON, Target(position=CASES["front"]), np.eye(4), StrikeParams()),
        (WEAPON, Target(position=tuple(turned[:3, :3] @ CASES["right"] + turned[:3, 3])), turned, StrikeParams()),
        (WEAPON, Target(position=(0.4, -2.0, 0.0)), np.eye(4), StrikeParams()),
        (WEAPON, Target(position=(0.0, -0.55, 0.0)), np.eye(4), StrikeParams(strike_type="overhead")),
        (WEAPON, Target(position=(0.3, -1.5, 0.0), radius=0.45), np.eye(4), StrikeParams()),
        (heavy, Target(position=CASES["front"]), np.eye(4), StrikeParams()),
        (WEAPON, Target(position=(0.0, -6.0, 0.0)), np.eye(4), StrikeParams()),
        (WEAPON, Target(position=(0.2, -1.45, 0.0)), np.eye(4), StrikeParams()),
        (WEAPON, Target(position=(-0.2, -1.45, 0.0)), np.eye(4), StrikeParams(fps=24.0)),
    ]
    requests = [StrikeRequest(FIGHTER, w, target, world, params, strike_footwork) for w, target, world, params in rows]
    # a shorter fighter: other capsule sizes, so another chain run, beside a like blow of the built-in one
    short = fighter_rig(height=1.55)
    return [*requests, StrikeRequest(short, WEAPON, Target(position=(0.1, -1.3, 0.0)), np.eye(4), StrikeParams())]


@pytest.mark.parametrize("chunk", [64, 3])
def test_a_crowd_solved_together_gives_each_fighter_its_own_strike_bit_for_bit(monkeypatch, chunk: int) -> None:
    monkeypatch.setattr(head_first, "CROWD_CHUNK", chunk)  # 3: the crowd is planned in chunks, the last short
    requests = _crowd()
    heard: list[tuple[int, int]] = []
    together = plan_head_first_strikes(requests, progress=lambda done, most: heard.append((done, most)))
    alone = [plan_head_first_strike(r) for r in requests]
    assert {s.plan.decision for s in alone} >= {"in_place", "lunge", "step_back", "out_of_reach"}
    assert len({(s.frame_count, s.phases.get("impact")) for s in alone}) >= 3  # several chain-run groups
    assert {s.fps for s in alone} == {24.0, 30.0}
    for one, other in zip(together, alone, strict=True):
        assert one.frame_count == other.frame_count and one.warnings == other.warnings
        if not one.frame_count:
            continue
        assert np.array_equal(one.local_quats, other.local_quats)
        assert np.array_equal(one.chain.positions, other.chain.positions)
        assert np.array_equal(one.chain.contact, other.chain.contact)
        assert (one.miss_m, one.aim_evaluations, one.contact_frame) == (
            other.miss_m,
            other.aim_evaluations,
            other.contact_frame,
        )
    runs = sum(s.aim_evaluations for s in alone)
    assert heard[-1] == (runs, HEAD_FIRST_CANDIDATES * len(requests))
    assert [d for d, _ in heard] == sorted(d for d, _ in heard)


def test_strikes_of_other_capsule_sizes_or_clocks_are_refused_one_chain_run() -> None:
    requests = _crowd()
    strikes = [plan_head_first_strike(requests[k]) for k in (0, 4, 8, 9)]  # target radius 0.45; 24 fps; shorter
    spec = chain_spec(WEAPON)
    targets = [requests[k].target for k in (0, 4, 8, 9)]
    for other, why in ((1, "same capsule radii"), (2, "same frame rate"), (3, "same capsule radii")):
        with pytest.raises(ValueError, match=why):
            simulate_strikes([strikes[0], strikes[other]], [targets[0], targets[other]], spec, 10, 0.0, None)


@settings(max_examples=60, deadline=None)
@given(
    gain=st.one_of(st.floats(0.5, 0.85), st.floats(1.15, 1.5)),
    miss=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: 0.1 < np.linalg.norm(v)),
    size=st.floats(0.005, 0.05),
)
def test_newton_learns_a_chain_that_answers_more_or_less_than_the_plan(gain, miss, size) -> None:
    """A head that moves ``gain`` times as far as its aim (the identity Jacobian's guess is off): Broyden's
    update learns the gain from the first step, and the second step lands on the aim. Without the update
    (the plan's answer kept), the error only shrinks by |1 − gain| a step and is still far off."""
    bias = size * np.asarray(miss) / np.linalg.norm(miss)
    newton, runs = AimNewton(), 0
    while True:
        runs += 1
        if not newton.take(gain * newton.offset + bias):
            break
    assert runs <= 3 and newton.steps == 2
    assert np.linalg.norm(gain * newton.offset + bias) <= NEWTON_TOLERANCE


def test_newton_stops_on_the_aim_at_once_and_after_its_steps_otherwise() -> None:
    on_aim = AimNewton()
    assert not on_aim.take(np.full(3, NEWTON_TOLERANCE / 10)) and on_aim.steps == 0
    assert np.array_equal(on_aim.offset, np.zeros(3))
    stuck, errors = AimNewton(), 0  # a head the aim cannot move: the steps run out, each at most MAX_STEP
    while True:
        errors += 1
        before = stuck.offset.copy()
        more = stuck.take(np.array([0.3, 0.0, 0.0]))
        assert np.linalg.norm(stuck.offset - before) <= MAX_STEP + 1e-15
        if not more:
            break
    assert errors == NEWTON_STEPS and stuck.steps == NEWTON_STEPS


@settings(max_examples=80, deadline=None)
@given(
    height=st.floats(0.7, 1.1),
    offset=st.floats(-0.03, 0.03),
    speed=st.floats(5.0, 30.0),
    across=st.floats(-1.0, 1.0),
    share=st.floats(-0.5, 1.5),
)
def test_the_dip_before_the_frame_is_a_straight_paths_nearest_approach(height, offset, speed, across, share) -> None:
    """On a straight path (which the cubic holds exactly) past a vertical target, the dip is the gap at the
    path's nearest point within the frame less the gap at the frame's end: 0 for a head still closing in,
    the frame's start for one that passed its nearest point before the frame."""
    target = Target(position=(0.0, -1.5, 0.0))
    segment, radius, dt = target_segment(target), 0.04, 1.0 / 30.0
    nearest = np.array([0.0, -1.5 + 0.34 + offset, height])  # where the line passes the axis closest
    velocity = speed * normalized(np.array([1.0, 0.0, across]))  # square to the axis's line from there
    end = nearest + velocity * share * dt  # share > 0: the frame ends past the nearest point
    start, finish = np.stack([end - velocity * dt, velocity]), np.stack([end, velocity])
    closest = end - velocity * dt * float(np.clip(share, 0.0, 1.0))  # the nearest point within the frame
    expected = float(capsule_gap(closest, segment, radius) - capsule_gap(end, segment, radius))
    dip = dip_before(start, finish, dt, segment, radius)
    assert dip <= 0.0
    assert dip == pytest.approx(expected, abs=1e-6)


def test_a_target_as_wide_as_it_is_tall_is_struck() -> None:
    """A capsule whose radius is its half height is a sphere (a zero-length segment): the gap to it is the
    distance to its centre, not 0/0."""
    target = Target(position=(0.0, -1.3, 0.0), half_height=0.4, radius=0.4)
    for kind in ("side_swing", "overhead"):
        s = plan_head_first_strike(
            StrikeRequest(FIGHTER, WEAPON, target, np.eye(4), StrikeParams(strike_type=kind), strike_footwork)
        )
        assert s.frame_count and s.miss_m <= 0.02, f"{kind}: miss {s.miss_m}"


@pytest.mark.parametrize("blow", ["in_place/front+0/hip/overhead/0.94", "lunge/right-50/hip/overhead/1.53"])
def test_an_overhead_down_a_targets_side_lands_on_e(blow: str) -> None:
    """An overhead at hip height comes down the target's side: its free flight dipped 8-10 mm into the target
    a few milliseconds before the impact frame, and met by the target the head was pushed 2.7-4.6 cm off E.
    Aimed with its dip counted, it touches at the aim's depth and lands within 2 cm."""
    case = next(c for c in grid() if c.name.startswith(blow))
    s = solve(FIGHTER, WEAPON, case.target, case.params)
    assert s.contact_frame == s.impact_frame
    assert s.miss_m <= 0.02, f"miss {s.miss_m * 100:.2f} cm"


@pytest.mark.parametrize("blow", ["in_place/front+0/knee/side_swing/0.80", "step_back/front+0/knee/side_swing/0.42"])
def test_a_wind_up_that_brushes_the_target_still_lands_on_e(blow: str) -> None:
    """A close knee-height blow's earlier round brushes the target. Newton's runs meet the target until just
    before the impact, so the aim knows the brush: without it these heads landed 2.5 and 4.0 cm off E."""
    case = next(c for c in grid() if c.name.startswith(blow))
    s = solve(FIGHTER, WEAPON, case.target, case.params)
    assert s.chain.contact[: s.impact_frame - 5].any()  # the brush, well before the blow
    assert s.miss_m <= 0.02, f"miss {s.miss_m * 100:.2f} cm"


@pytest.mark.parametrize("blow", ["in_place/front+0/head/side_swing/1.01", "in_place/front+0/head/overhead/1.01"])
def test_a_head_height_blow_lands_on_the_capsule_at_the_impact(blow: str) -> None:
    """Formula 3.2's E at a head's height is above the capsule's straight side, 3.5 cm off its cap: aimed
    there, the head landed on E and touched nothing until a frame later. E is held to the straight side."""
    case = next(c for c in grid() if c.name.startswith(blow))
    s = solve(FIGHTER, WEAPON, case.target, case.params)
    segment = target_segment(case.target)
    assert abs(float(capsule_gap(s.aim_point, segment, 0.0))) < 1e-9  # E on the capsule
    assert s.contact_frame == s.impact_frame
    assert float(capsule_gap(s.chain.positions[s.impact_frame, -1], segment, WEAPON.head_radius)) < 0.01


def test_e_is_held_to_the_capsules_straight_side() -> None:
    target = Target(position=(0.0, -1.5, 0.0))  # its straight side from 0.3 to 1.5 m
    for z, held in ((1.65, 1.5), (1.2, 1.2), (0.1, 0.3)):
        np.testing.assert_allclose(on_target(np.array([0.0, -1.2, z]), target), [0.0, -1.2, held], atol=1e-15)
    wide = Target(position=(0.0, -1.5, 0.0), half_height=0.5, radius=1.0)  # a sphere of radius 0.5
    np.testing.assert_allclose(on_target(np.array([0.0, -0.5, 0.8]), wide), [0.0, -1.0, 0.5], atol=1e-15)


def test_the_head_is_aimed_a_head_radius_out_of_the_target() -> None:
    target = Target(position=(0.0, -1.5, 0.0))
    e = np.array([0.0, -1.2, 1.3])
    centre = head_centre_aim(e, target, 0.04)
    assert np.allclose(centre, [0.0, -1.16, 1.3])


def test_out_of_reach_and_bad_arguments() -> None:
    far = plan_head_first_strike(StrikeRequest(FIGHTER, WEAPON, Target(position=(0.0, -9.0, 0.0)), np.eye(4)))
    assert far.frame_count == 0 and far.chain is None
    request = StrikeRequest(FIGHTER, WEAPON, Target(), np.eye(4))
    with pytest.raises(ValueError, match=r"tolerance = 0 is out of range; allowed range: 0.001 to 1.0 m"):
        plan_head_first_strike(request, tolerance=0)
    with pytest.raises(ValueError, match=r"ground_z must be a number"):
        plan_head_first_strike(request, ground_z="0")
    with pytest.raises(ValueError, match=r"request must be a solvers.request.StrikeRequest; got Rig"):
        plan_head_first_strike(FIGHTER)
