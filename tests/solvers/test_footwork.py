"""Footwork (thesis 3.5, formulas 3.6–3.9) and leg IK: steps, timing, planted feet, knees, ankles, turns."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from solvers.decision import classify_zone, plan, standing_centre
from solvers.footwork import (
    PIVOT_SLOTS,
    PLANT_LEAD_TIME,
    PUSH_SHARE,
    nominal_footwork_time,
    plan_footwork,
    step_lift,
)
from solvers.footwork_plan import FootworkPlan
from solvers.geometry import signed_angle
from solvers.legs import ANKLE_DORSI_COMFORT, heel_lift, leg_geometry, solve_legs
from solvers.params import StrikeParams, Weapon
from solvers.phases import PHASE_KEYS
from solvers.quality.feet import (
    ANKLE_FLEX_RANGE,
    ANKLE_OFF_AXIS_LIMIT,
    KNEE_FLEX_RANGE,
    feet_report,
    sole_positions,
)
from solvers.rig import (
    Pose,
    Rig,
    forward_kinematics,
    heads_from_world,
    is_ancestor,
    local_locations_from_world,
    local_quats_from_world,
)
from solvers.scene.fighter_rig import fighter_rig

RIG = fighter_rig()
WEAPON = Weapon()
CENTRE = RIG.heads[RIG.index("pelvis"), :2]
LEFT, RIGHT = 0, 1
TARGET_RADIUS = 0.3
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)  # a whole strike per example: shrinking would take minutes
SLOW = dict(windup_time=2.0, strike_time=0.5)  # room for every step at the nominal speed V


def phases_for(params: StrikeParams) -> tuple[dict[str, int], int]:
    """Phase boundary frames from the phase times (cumulative rounding, ≥ 2 frames a phase)."""
    bounds, elapsed = [0], 0.0
    for k, duration in enumerate(params.phase_times):
        elapsed += duration
        if k == 3 and duration == 0.0:
            bounds.append(bounds[-1])
            continue
        bounds.append(max(int(round(elapsed * params.fps)), bounds[-1] + 2))
    return dict(zip(PHASE_KEYS, bounds, strict=True)), bounds[-1] + 1


def target_at(distance: float, angle_deg: float) -> np.ndarray:
    """Capsule base whose surface is ``distance`` from the fighter's centre, ``angle_deg`` left of forward."""
    d, a = distance + TARGET_RADIUS, math.radians(angle_deg)
    return np.array([CENTRE[0] + d * math.sin(a), CENTRE[1] - d * math.cos(a), 0.0])


def standing_target_at(distance: float, angle_deg: float) -> np.ndarray:
    """As target_at, from where the fighter strikes at ``angle_deg`` from (behind: where its pivot leaves it)."""
    d, a = distance + TARGET_RADIUS, math.radians(angle_deg)
    standing = standing_centre(RIG, angle_deg, StrikeParams())
    return np.array([standing[0] + d * math.sin(a), standing[1] - d * math.cos(a), 0.0])


def solve(target: np.ndarray, params: StrikeParams) -> tuple[object, FootworkPlan, dict[str, int]]:
    """Decision → footwork for a target, as strike.py would run them."""
    the_plan = plan(RIG, WEAPON, target, 0.9, TARGET_RADIUS, params)
    phases, count = phases_for(params)
    turn = math.radians(the_plan.turn_deg)
    fw = plan_footwork(RIG, the_plan.decision, the_plan.displacement, turn, phases, count, params.fps, params)
    return the_plan, fw, phases


def pose_of(rig: Rig, fw: FootworkPlan, pelvis_rotation: np.ndarray | None = None) -> Pose:
    """Forward kinematics of the footwork: pelvis (and the upper body rigidly on it), root and legs."""
    pelvis_rot = fw.pelvis_rotation if pelvis_rotation is None else pelvis_rotation
    legs = solve_legs(rig, pelvis_rot, fw.pelvis_position, fw)
    frames = fw.root_yaw.shape[0]
    pel = rig.index("pelvis")
    carry = pelvis_rot @ rig.rest_rotations[pel].T
    world = np.empty((frames, rig.bone_count, 3, 3))
    for i, name in enumerate(rig.names):
        if name in legs:
            world[:, i] = legs[name]
        elif i == pel or is_ancestor(rig, pel, i):
            world[:, i] = carry @ rig.rest_rotations[i]
        else:
            world[:, i] = fw.pelvis_rotation @ rig.rest_rotations[pel].T @ rig.rest_rotations[i]  # root: yaw only
    located = {pel: fw.pelvis_position}
    if rig.has_role("root"):
        located[rig.index("root")] = fw.root_translation
    heads = heads_from_world(rig, world, located)
    quats = local_quats_from_world(rig, world)
    return forward_kinematics(rig, quats, local_locations_from_world(rig, world, heads))


def approach_steps(fw: FootworkPlan) -> list:
    return [s for s in fw.steps if s.kind != "return"]


def surface_distance(centre: np.ndarray, target: np.ndarray) -> float:
    return float(np.linalg.norm(target[:2] - centre)) - TARGET_RADIUS


def assert_feet_sane(fw: FootworkPlan, pose: Pose) -> None:
    """The issue's acceptance bounds on a posed clip."""
    report = feet_report(RIG, pose, fw.planted)
    assert report.slide < 0.005, report  # a planted foot moves < 5 mm
    assert report.penetration < 0.001, report  # nothing below the ground by 1 mm
    assert report.knee_min >= KNEE_FLEX_RANGE[0] - 1e-6, report  # never hyperextended or bent backwards
    assert report.knee_max <= KNEE_FLEX_RANGE[1] + 1e-6, report
    assert report.knee_off_axis < 1e-6, report  # the knee is a hinge
    assert ANKLE_FLEX_RANGE[0] <= report.ankle_min and report.ankle_max <= ANKLE_FLEX_RANGE[1], report
    assert report.ankle_off_axis <= ANKLE_OFF_AXIS_LIMIT, report


def ankle_targets_met(fw: FootworkPlan, pose: Pose) -> float:
    """Largest distance (m) between a planted foot's posed ball joint and the footwork's.

    In the air the foot may turn about its ankle into the leg's plane, so only planted frames count.
    """
    worst = 0.0
    for k, side in enumerate("lr"):
        ball = pose.heads[:, RIG.index(f"ball_{side}")]
        gap = np.linalg.norm(ball - fw.ball_positions[:, k], axis=-1)
        worst = max(worst, float(gap[fw.planted[:, k]].max(initial=0.0)))
    return worst


# --------------------------------------------------------------------------------------------------
# the lunge


@pytest.mark.parametrize(
    ("distance", "angle", "kinds"),
    [
        (1.45, 0.0, ["lunge"]),  # one lunge step: the body moves <= half the deepest stance
        (1.8, 0.0, ["advance", "advance", "lunge"]),  # an advance-lunge
        (1.9, 25.0, ["advance", "advance", "lunge"]),  # front-left, still the front zone
    ],
)
@pytest.mark.parametrize("return_to_stance", [True, False])
def test_lunge_brings_the_target_into_striking_distance(
    distance: float, angle: float, kinds: list[str], return_to_stance: bool
) -> None:
    params = StrikeParams(return_to_stance=return_to_stance)
    target = target_at(distance, angle)
    the_plan, fw, phases = solve(target, params)
    assert the_plan.decision == "lunge"
    assert surface_distance(CENTRE, target) > the_plan.radii.strike  # out of reach before
    assert [s.kind for s in approach_steps(fw)] == kinds
    assert approach_steps(fw)[0].foot == LEFT  # a right-handed fighter lunges on the left (leading) leg
    impact = phases["impact"]
    assert surface_distance(fw.centre[impact], target) <= the_plan.radii.strike
    assert fw.shortfall == 0.0
    if not return_to_stance:
        assert surface_distance(fw.centre[-1], target) <= the_plan.radii.strike
    pose = pose_of(RIG, fw)
    assert_feet_sane(fw, pose)
    assert ankle_targets_met(fw, pose) < 1e-9


def test_lunge_keeps_the_body_between_the_feet_and_lower() -> None:
    params = StrikeParams(return_to_stance=False)
    target = target_at(1.45, 0.0)
    the_plan, fw, phases = solve(target, params)
    impact = phases["impact"]
    rest_balls = np.stack([leg_geometry(RIG, s).ball_joint[:2] for s in "lr"])
    moved = fw.ball_positions[impact, :, :2] - rest_balls
    body = fw.centre[impact] - CENTRE
    np.testing.assert_allclose(moved[RIGHT], 0.0, atol=1e-15)  # the rear (pushing) foot stays
    np.testing.assert_allclose(moved[LEFT], 2.0 * body, atol=1e-12)  # formula 3.6 with b = twice the body's move
    np.testing.assert_allclose(body, the_plan.displacement, atol=1e-12)  # the body midway between the feet
    stance_z = fw.pelvis_position[0, 2]
    assert fw.pelvis_position[impact, 2] < stance_z - 0.02  # the lunge drops the pelvis a little ...
    assert fw.pelvis_position[impact, 2] > stance_z - 0.25  # ... not into a squat
    crouch = params.crouch * leg_geometry(RIG, "l").length
    assert stance_z == pytest.approx(RIG.heads[RIG.index("pelvis"), 2] - crouch)


def test_the_pushing_foot_rolls_onto_its_ball_and_the_ball_stays() -> None:
    params = StrikeParams(return_to_stance=False)
    _, fw, _ = solve(target_at(1.45, 0.0), params)
    rear = RIGHT
    assert fw.planted[:, rear].all()  # the pushing leg never lifts in a single-step lunge
    assert fw.ball_contact[:, rear].any()  # its heel rises ...
    np.testing.assert_array_equal(fw.ball_positions[:, rear], fw.ball_positions[:1, rear].repeat(len(fw.root_yaw), 0))
    pose = pose_of(RIG, fw)
    soles = sole_positions(RIG, pose)[:, rear]  # heel ×2, ball ×2, toe
    heel_up = fw.ball_contact[:, rear]
    assert np.all(soles[heel_up, :2, 2] > 0.0)  # ... the heel points leave the ground ...
    ball_points = soles[:, 2:]
    assert np.abs(ball_points - ball_points[:1]).max() < 1e-9  # ... and the ball and toe stay put
    lift = np.degrees(fw.heel_roll[:, rear])
    assert lift.max() > 1.0


def test_a_left_handed_fighter_lunges_on_the_right_leg() -> None:
    params = StrikeParams(strike_side="l")
    _, fw, _ = solve(target_at(1.45, 0.0), params)
    assert approach_steps(fw)[0].foot == RIGHT


# --------------------------------------------------------------------------------------------------
# the step back


@pytest.mark.parametrize("distance", [0.2, 0.45])
@pytest.mark.parametrize("return_to_stance", [True, False])
def test_step_back_leaves_the_too_close_radius(distance: float, return_to_stance: bool) -> None:
    params = StrikeParams(return_to_stance=return_to_stance)
    target = target_at(distance, 0.0)
    the_plan, fw, phases = solve(target, params)
    assert the_plan.decision == "step_back"
    steps = approach_steps(fw)
    assert steps[0].foot == RIGHT  # the rear leg (the flail hand's side) steps back first
    assert steps[-1].kind == "step_back"
    impact = phases["impact"]
    assert surface_distance(fw.centre[impact], target) >= the_plan.radii.too_close
    assert surface_distance(fw.centre[impact], target) <= the_plan.radii.strike
    # the rear foot ends behind the lead one, seen from the target
    away = -(target[:2] - CENTRE) / np.linalg.norm(target[:2] - CENTRE)
    assert (fw.ball_positions[impact, RIGHT, :2] - fw.ball_positions[impact, LEFT, :2]) @ away > 0.1
    if not return_to_stance:
        assert surface_distance(fw.centre[-1], target) >= the_plan.radii.too_close
    assert_feet_sane(fw, pose_of(RIG, fw))


# --------------------------------------------------------------------------------------------------
# turning to face


@pytest.mark.parametrize(
    ("distance", "angle"),
    [(0.8, 170.0), (0.8, -120.0), (0.8, 115.0), (1.8, 150.0)],  # in place, both ways; and turn + lunge
)
def test_a_target_behind_ends_in_the_front_zone(distance: float, angle: float) -> None:
    params = StrikeParams(return_to_stance=False, **SLOW)
    target = standing_target_at(distance, angle)
    the_plan, fw, phases = solve(target, params)
    assert the_plan.zone == "behind"
    steps = approach_steps(fw)
    for frame in (phases["impact"], len(fw.root_yaw) - 1):
        yaw = fw.root_yaw[frame]
        forward = np.array([math.sin(yaw), -math.cos(yaw), 0.0])  # Rz(yaw) applied to the rest forward −Y
        angle_after = signed_angle(forward, target - np.append(fw.centre[frame], 0.0))
        assert classify_zone(angle_after, params) == "front"
    # the pivot: the foot on the side it turns to turns on its ball while the other steps round it, in the
    # same time; the stance ends turned about that ball as one piece
    pivot, partner = steps[0], steps[1]
    near, far = (LEFT, RIGHT) if the_plan.turn_deg > 0 else (RIGHT, LEFT)
    assert (pivot.kind, pivot.foot, pivot.on_ball) == ("pivot", near, True)
    assert (partner.kind, partner.foot, partner.on_ball) == ("turn", far, False)
    # it turns while its partner is in the air (its heel up from the partner's lift-off), over two step times
    assert partner.start == pivot.push_start < pivot.start < pivot.end < partner.end
    assert partner.end - partner.push_start == pytest.approx(PIVOT_SLOTS * (1 + PUSH_SHARE) * fw.step_duration)
    np.testing.assert_array_equal(pivot.to_ball, pivot.from_ball)
    ball = leg_geometry(RIG, "lr"[near]).ball_joint[:2]
    np.testing.assert_allclose(partner.pivot, ball)
    turn = math.radians(the_plan.turn_deg)
    rest = leg_geometry(RIG, "lr"[far]).ball_joint[:2] - ball
    c, sn = math.cos(turn), math.sin(turn)
    np.testing.assert_allclose(partner.to_ball, ball + [c * rest[0] - sn * rest[1], sn * rest[0] + c * rest[1]])
    assert pivot.to_yaw == pytest.approx(turn) and partner.to_yaw == pytest.approx(turn)
    assert fw.planted[:, near][: round(pivot.end * params.fps) + 1].all()  # the pivoting foot never leaves the ground
    turning = (np.arange(len(fw.root_yaw)) / params.fps > pivot.start) & (
        np.arange(len(fw.root_yaw)) / params.fps < pivot.end
    )
    assert fw.ball_contact[turning, near].all()  # ... and turns on its ball, heel up
    np.testing.assert_allclose(
        fw.ball_positions[: round(pivot.end * params.fps) + 1, near, :2],
        np.broadcast_to(ball, (round(pivot.end * params.fps) + 1, 2)),
        atol=1e-12,
    )
    assert_feet_sane(fw, pose_of(RIG, fw))


def test_the_turn_is_undone_with_return_to_stance() -> None:
    params = StrikeParams(**SLOW)
    _, fw, _ = solve(target_at(0.8, 170.0), params)
    assert fw.root_yaw[-1] == pytest.approx(0.0, abs=1e-12)
    assert abs(fw.root_yaw).max() > math.radians(160)


# --------------------------------------------------------------------------------------------------
# formulas 3.7–3.9 and timing


def test_step_lift_is_a_sine_arc_of_height_h() -> None:
    s = np.linspace(0.0, 1.0, 101)
    lift = step_lift(s, 0.08)
    assert lift[50] == pytest.approx(0.08, abs=1e-12)
    np.testing.assert_allclose(lift, np.sin(np.pi * s) * 0.08, atol=1e-15)
    assert lift[0] == 0.0 and lift[-1] == 0.0
    np.testing.assert_array_equal(step_lift(np.array([-0.5, 1.5]), 0.08), [0.0, 0.0])


def test_the_foot_arc_peaks_at_h_at_mid_step() -> None:
    """A 0.5 s step whose mid-point falls on frame 12: formula 3.7's peak is h there, within 1 mm."""
    h = 0.11
    params = StrikeParams(step_height=h, step_speed=2.0 * math.pi, windup_time=1.0, strike_time=0.5)
    _, fw, _ = solve(target_at(1.45, 0.0), params)
    step = fw.steps[0]
    assert not fw.compressed
    assert step.end - step.start == pytest.approx(math.pi / params.step_speed)  # formula 3.8: π/V seconds
    mid = (step.start + step.end) / 2
    frame = round(mid * params.fps)
    assert frame / params.fps == pytest.approx(mid, abs=1e-12)
    lead = step.foot
    ball_rest = leg_geometry(RIG, "l").ball_joint
    assert abs(fw.lift[frame, lead] - h) < 1e-3
    assert abs(fw.ball_positions[frame, lead, 2] - ball_rest[2] - h) < 1e-3
    assert fw.lift[:, lead].max() <= h + 1e-12
    # x and y move linearly with the step's progress (formula 3.9): the mid-point is half way
    np.testing.assert_allclose(fw.ball_positions[frame, lead, :2], 0.5 * (step.from_ball + step.to_ball), atol=1e-12)


def test_steps_run_from_the_wind_up_and_plant_before_the_impact() -> None:
    for params in (StrikeParams(), StrikeParams(**SLOW), StrikeParams(fps=60.0, windup_time=0.3, strike_time=0.2)):
        for target in (target_at(1.45, 0.0), target_at(1.8, 0.0), target_at(0.45, 0.0), standing_target_at(1.8, 150.0)):
            _, fw, phases = solve(target, params)
            steps = approach_steps(fw)
            fps = params.fps
            lead = min(math.ceil(PLANT_LEAD_TIME * fps - 1e-9), (phases["impact"] - phases["windup_start"]) // 2)
            assert min(s.push_start for s in steps) == pytest.approx(phases["windup_start"] / fps)
            assert max(s.end for s in steps) <= (phases["impact"] - lead) / fps + 1e-12
            assert fw.planted[phases["impact"] - lead : phases["follow_end"] + 1].all()
            lifting = [s for s in steps if not s.on_ball]  # a pivoting foot stays on the ground
            for a, b in zip(lifting, lifting[1:], strict=False):  # one foot in the air at a time
                assert b.start >= a.end - 1e-12
            back = [s for s in fw.steps if s.kind == "return"]
            assert len(back) == len(steps)
            assert min(s.push_start for s in back) >= phases["follow_end"] / fps - 1e-12
            assert max(s.end for s in back) <= phases["recovery_end"] / fps + 1e-12
            np.testing.assert_allclose(fw.centre[-1], CENTRE, atol=1e-12)  # back in the stance it started in
            rest_balls = np.stack([leg_geometry(RIG, s).ball_joint for s in "lr"])
            np.testing.assert_allclose(fw.ball_positions[-1], rest_balls, atol=1e-12)


def test_steps_too_short_for_a_frame_still_land_by_the_deadline() -> None:
    """A pivot turn and an advance-lunge (four step times) in 0.3 s at 24 fps: each is under a frame; they
    plant by the deadline and break the plants."""
    params = StrikeParams(fps=24.0, windup_time=0.2, strike_time=0.1)
    _, fw, phases = solve(standing_target_at(1.8, 150.0), params)
    steps = approach_steps(fw)
    assert [s.kind for s in steps] == ["pivot", "turn", "advance", "advance", "lunge"] and fw.compressed
    assert fw.step_duration < 1.0 / params.fps
    assert max(s.end for s in steps) <= (phases["impact"] - 3) / params.fps
    assert fw.planted[phases["impact"] - 2 : phases["follow_end"] + 1].all()
    report = feet_report(RIG, pose_of(RIG, fw), fw.planted)
    assert report.slide < 0.005  # a foot that lands between two frames does not count as sliding


def test_nominal_time_avoids_compression() -> None:
    target = target_at(1.8, 0.0)
    base = StrikeParams()
    the_plan = plan(RIG, WEAPON, target, 0.9, TARGET_RADIUS, base)
    need, back = nominal_footwork_time(RIG, "lunge", the_plan.displacement, 0.0, base)
    assert back > 0.0
    _, fw_fast, _ = solve(target, base)
    assert fw_fast.compressed  # 0.75 s of wind-up + strike is too short for an advance-lunge at V = 8
    slow = StrikeParams(windup_time=need, strike_time=0.3)
    _, fw, _ = solve(target, slow)
    assert not fw.compressed
    assert fw.step_duration == pytest.approx(math.pi / slow.step_speed)


def test_in_place_has_no_steps_and_the_stance_holds() -> None:
    params = StrikeParams()
    the_plan, fw, _ = solve(target_at(1.0, 0.0), params)
    assert the_plan.decision == "in_place"
    assert fw.steps == ()
    assert fw.planted.all() and not fw.ball_contact.any()
    np.testing.assert_array_equal(fw.root_yaw, 0.0)
    np.testing.assert_allclose(fw.centre, np.broadcast_to(CENTRE, fw.centre.shape), atol=1e-15)
    pose = pose_of(RIG, fw)
    assert_feet_sane(fw, pose)


def test_the_twisted_pelvis_still_keeps_the_feet_planted() -> None:
    """The torso twist (formula 3.5) turns the pelvis: the legs are solved for it, the feet stay."""
    params = StrikeParams(return_to_stance=False)
    _, fw, _ = solve(target_at(1.45, 0.0), params)
    frames = len(fw.root_yaw)
    twist = np.radians(30.0) * np.sin(np.linspace(0.0, np.pi, frames))
    c, s = np.cos(twist), np.sin(twist)
    rz = np.zeros((frames, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    pose = pose_of(RIG, fw, rz @ fw.pelvis_rotation)
    assert_feet_sane(fw, pose)
    assert ankle_targets_met(fw, pose) < 1e-9


def test_same_inputs_give_bit_identical_outputs() -> None:
    params = StrikeParams()
    _, a, _ = solve(standing_target_at(1.8, 150.0), params)
    _, b, _ = solve(standing_target_at(1.8, 150.0), params)
    for f in fields(FootworkPlan):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name
    legs_a = solve_legs(RIG, a.pelvis_rotation, a.pelvis_position, a)
    legs_b = solve_legs(RIG, b.pelvis_rotation, b.pelvis_position, b)
    assert all(np.array_equal(legs_a[k], legs_b[k]) for k in legs_a)


def test_heel_lift_gives_each_frame_the_bits_it_gets_alone() -> None:
    """heel_lift bisects only the frames whose lowest roll fails: that relies on no frame's bits depending
    on the others, in a batch of frames that lift, frames that do not, and frames beyond reach."""
    rng = np.random.default_rng(7)
    geom = leg_geometry(RIG, "l")
    frames = 40
    hip = geom.hip + rng.normal(0.0, 0.08, (frames, 3)) - [0.0, 0.0, 0.03]
    ball = geom.ball_joint + rng.normal(0.0, 0.08, (frames, 3)) * [1.0, 1.0, 0.2]
    yaw, floor = rng.normal(0.0, 0.4, frames), np.abs(rng.normal(0.0, 0.2, frames))
    planted = rng.random(frames) < 0.7
    batch = heel_lift(geom, hip, ball, yaw, floor, planted)
    alone = [
        heel_lift(geom, hip[f : f + 1], ball[f : f + 1], yaw[f : f + 1], floor[f : f + 1], planted[f : f + 1])
        for f in range(frames)
    ]
    np.testing.assert_array_equal(batch, np.concatenate(alone))
    assert 0 < np.count_nonzero(batch > floor) < frames  # both kinds of frame are in the batch


# --------------------------------------------------------------------------------------------------
# invariants over generated targets and step parameters


@settings(max_examples=25, deadline=None, phases=NO_SHRINK)
@given(
    distance=st.floats(0.15, 2.2),  # decision.plan refuses a target inside the fighter's body
    angle=st.floats(-180.0, 180.0),
    height=st.floats(0.0, 0.5),
    speed=st.floats(1.0, 40.0),
    crouch=st.floats(0.0, 0.1),  # deeper crouches are only checked for finiteness (below)
    side=st.sampled_from(["r", "l"]),
    back=st.booleans(),
)
@pytest.mark.slow
def test_generated_strikes_stay_finite_and_sane(
    distance: float, angle: float, height: float, speed: float, crouch: float, side: str, back: bool
) -> None:
    params = StrikeParams(step_height=height, step_speed=speed, crouch=crouch, strike_side=side, return_to_stance=back)
    the_plan, fw, phases = solve(target_at(distance, angle), params)
    for f in fields(FootworkPlan):
        value = getattr(fw, f.name)
        if isinstance(value, np.ndarray):
            assert np.all(np.isfinite(value)), f.name
    pose = pose_of(RIG, fw)
    assert np.all(np.isfinite(pose.heads)) and np.all(np.isfinite(pose.rotations))
    if the_plan.decision == "out_of_reach":
        assert fw.steps == ()
        return
    assert_feet_sane(fw, pose)
    assert fw.lift.max() <= height + 1e-12
    assert np.degrees(fw.heel_roll).min() >= 0.0
    assert np.degrees(ANKLE_DORSI_COMFORT) <= -ANKLE_FLEX_RANGE[0]
    if the_plan.decision == "lunge" and fw.shortfall == 0.0:
        assert surface_distance(fw.centre[phases["impact"]], target_at(distance, angle)) <= the_plan.radii.strike
    if the_plan.decision == "step_back":
        assert surface_distance(fw.centre[phases["impact"]], target_at(distance, angle)) >= the_plan.radii.too_close


@settings(max_examples=30, deadline=None, phases=NO_SHRINK)
@given(
    dx=st.floats(-3.0, 3.0),
    dy=st.floats(-3.0, 3.0),
    yaw=st.floats(-1.25 * math.pi, 1.25 * math.pi),
    kind=st.sampled_from(["lunge", "step_back"]),
    fps=st.floats(24.0, 120.0),
    height=st.floats(0.0, 0.5),
    speed=st.floats(1.0, 40.0),
    crouch=st.floats(0.0, 0.3),
)
@pytest.mark.slow
def test_any_move_and_turn_gives_finite_footwork(
    dx: float, dy: float, yaw: float, kind: str, fps: float, height: float, speed: float, crouch: float
) -> None:
    params = StrikeParams(fps=fps, step_height=height, step_speed=speed, crouch=crouch)
    phases, count = phases_for(params)
    fw = plan_footwork(RIG, kind, np.array([dx, dy]), yaw, phases, count, fps, params)
    assert all(np.all(np.isfinite(getattr(fw, f.name))) for f in fields(FootworkPlan) if f.name != "steps")
    assert fw.shortfall >= 0.0
    legs = solve_legs(RIG, fw.pelvis_rotation, fw.pelvis_position, fw)
    assert all(np.all(np.isfinite(r)) for r in legs.values())
    report = feet_report(RIG, pose_of(RIG, fw), fw.planted)
    assert report.knee_min >= -1e-6 and report.knee_max <= KNEE_FLEX_RANGE[1] + 1e-6
    assert report.penetration < 1e-3 and report.slide < 0.005


# --------------------------------------------------------------------------------------------------
# validation


def _call(**changes: object) -> FootworkPlan:
    params = StrikeParams()
    phases, count = phases_for(params)
    args = dict(
        rig=RIG,
        kind="lunge",
        displacement=np.array([0.0, -0.3]),
        turn_rad=0.0,
        phases=phases,
        frame_count=count,
        fps=params.fps,
        params=params,
    )
    args.update(changes)
    return plan_footwork(**args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"kind": "jump"}, "kind = 'jump'; allowed: "),
        ({"displacement": np.zeros(3)}, "displacement must be 2 finite numbers"),
        ({"displacement": np.array([np.nan, 0.0])}, "displacement must be 2 finite numbers"),
        ({"kind": "in_place"}, "displacement must be (0, 0) for kind 'in_place'"),
        ({"kind": "out_of_reach", "displacement": np.zeros(2), "turn_rad": 1.0}, "turn_rad must be 0"),
        ({"turn_rad": 4.0}, "allowed range: -1.25 pi to 1.25 pi radians"),
        ({"turn_rad": float("nan")}, "allowed range: -1.25 pi to 1.25 pi radians"),
        ({"turn_rad": "left"}, "turn_rad must be a number"),
        ({"frame_count": 0}, "frame_count = 0 is out of range; allowed range: 1 to"),
        ({"fps": 0.0}, "fps = 0.0 is out of range; allowed range: 23.976 to 240.0"),
        ({"fps": True}, "fps must be a number"),
        ({"params": object()}, "params must be a StrikeParams"),
        ({"phases": {"windup_start": 0}}, "phases is missing strike_start"),
        ({"phases": dict.fromkeys(PHASE_KEYS, 0) | {"impact": 99}}, "phases['impact'] = 99 is out of range"),
        ({"phases": dict.fromkeys(PHASE_KEYS, 5) | {"impact": 3}}, "phases['impact'] = 3 is out of range"),
        ({"phases": dict.fromkeys(PHASE_KEYS, 1.5)}, "phases['windup_start'] must be an integer"),
    ],
)
def test_invalid_input_names_the_parameter_and_range(changes: dict, message: str) -> None:
    with pytest.raises(ValueError) as err:
        _call(**changes)
    assert message in str(err.value)


def test_solve_legs_checks_the_pelvis() -> None:
    fw = _call()
    frames = len(fw.root_yaw)
    with pytest.raises(ValueError, match=r"pelvis_rotation must have shape \(\d+, 3, 3\)"):
        solve_legs(RIG, fw.pelvis_rotation[:-1], fw.pelvis_position, fw)
    with pytest.raises(ValueError, match=r"pelvis_position must have shape"):
        solve_legs(RIG, fw.pelvis_rotation, np.zeros((frames, 2)), fw)
    bad = fw.pelvis_position.copy()
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="pelvis_position must be finite"):
        solve_legs(RIG, fw.pelvis_rotation, bad, fw)


# --------------------------------------------------------------------------------------------------
# the strike.py hook


@pytest.mark.parametrize("position", [(0.0, -1.85, 0.0), (0.3, 1.1, 0.0), (0.0, -0.5, 0.0)])
def test_the_hook_plugs_into_plan_strike(position: tuple[float, float, float]) -> None:
    strike = pytest.importorskip("solvers.strike")
    from solvers.footwork import strike_footwork
    from solvers.params import Target

    params = StrikeParams(return_to_stance=False)
    result = strike.plan_strike(RIG, WEAPON, Target(position=position), np.eye(4), params, footwork=strike_footwork)
    assert result.plan.decision in ("lunge", "in_place", "step_back")
    assert not any("ends" in w and "planned body position" in w for w in result.warnings)
    phases = result.phases
    fw = plan_footwork(
        result.frame.rig,
        result.plan.decision,
        result.plan.displacement,
        math.radians(result.plan.turn_deg),
        phases,
        result.frame_count,
        params.fps,
        params,
    )
    report = feet_report(result.frame.rig, result.pose, fw.planted)
    assert report.slide < 0.005 and report.penetration < 0.001 and report.knee_min >= -1e-6, report


@pytest.mark.parametrize(
    ("band", "angle", "aim_z", "strike_type"),
    [
        ("lunge", 60.0, 0.5, "side_swing"),  # feet turned out 60°: the CoM stood 6.8 cm off the strip they made
        ("lunge", 0.0, 1.3, "overhead"),
        ("step_back", -50.0, 1.3, "overhead"),  # the rear foot's toe-off left the CoM 3.6 cm off its ball
        ("step_back", 60.0, 0.95, "side_swing"),  # the first return step lifted with the CoM 0.36 m off the support
    ],
)
def test_the_centre_of_mass_stays_over_the_support(band: str, angle: float, aim_z: float, strike_type: str) -> None:
    """The quality report's balance metrics (both feet down: inside the support; one foot: within COM_STEP_LIMIT)."""
    from solvers.decision import body_radius, derive_radii
    from solvers.footwork import strike_footwork
    from solvers.params import Target
    from solvers.quality.feet import COM_STANCE_LIMIT, COM_STEP_LIMIT
    from solvers.quality.report import strike_report
    from solvers.strike import plan_strike

    half = 0.9
    params = StrikeParams(strike_type=strike_type, height_coef=(aim_z - half) / (0.5 * half))  # formula 3.2
    radii = derive_radii(RIG, WEAPON, params, aim_z)
    lo, hi = (radii.strike, radii.lunge) if band == "lunge" else (body_radius(RIG), radii.too_close)
    target = Target(position=tuple(target_at(0.5 * (lo + hi), angle)), half_height=half, radius=TARGET_RADIUS)
    strike = plan_strike(RIG, WEAPON, target, np.eye(4), params, footwork=strike_footwork)
    assert strike.plan.decision == band
    report = strike_report(strike)
    assert report["com_stance"].value <= COM_STANCE_LIMIT, report.table()
    assert report["com_step"].value <= COM_STEP_LIMIT, report.table()
    assert report["pelvis_jerk"].passed and report["foot_slide"].passed, report.table()
