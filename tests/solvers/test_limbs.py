"""Limbs: IK joints → bone rotations with hinge elbows and knees that never bend backwards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers import limbs
from solvers.limbs import (
    MAX_FLEXION,
    LimbPose,
    aim_end,
    axis_angle_matrix,
    limb_from_rig,
    limb_rotations,
    limit_rotation_rate,
    limit_side_turn,
    rotate_toward,
    solve_limb,
    solve_limb_path,
    swing_twist_clamp,
    turn_about_line,
)
from solvers.quality.pose import rotation_angle
from solvers.rig import Rig, forward_kinematics, local_quats_from_world, normalized, rest_matrix_from_axes
from solvers.scene.fighter_rig import fighter_rig

RIG = fighter_rig()
FORWARD = np.array([0.0, -1.0, 0.0])
BACK = -FORWARD
ARM = limb_from_rig(RIG, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)
LEG = limb_from_rig(RIG, "thigh_l", "calf_l", "foot_l", BACK)


def pose_limb(rig: Rig, limb, upper: np.ndarray, lower: np.ndarray):
    """FK of the rig with only this limb's two bones turned (world rotations given)."""
    rel, _ = rig.parent_relative_rest()
    frames = upper.shape[0]
    world = np.empty((frames, rig.bone_count, 3, 3))
    for i, p in enumerate(rig.parents):
        if i == limb.upper:
            world[:, i] = upper
        elif i == limb.lower:
            world[:, i] = lower
        elif p < 0:
            world[:, i] = rig.rest_rotations[i]
        else:
            world[:, i] = world[:, p] @ rel[i]
    q = local_quats_from_world(rig, world)
    return q, forward_kinematics(rig, q)


def test_fighter_hinges_are_local_x_with_positive_flexion() -> None:
    """The fighter's convention: +rotation about local X is flexion, for elbows and knees, both sides."""
    for side in ("l", "r"):
        for parts, hint in ((("upperarm", "lowerarm", "hand"), FORWARD), (("thigh", "calf", "foot"), BACK)):
            limb = limb_from_rig(RIG, *(f"{p}_{side}" for p in parts), hint)
            np.testing.assert_allclose(limb.hinge_local, [1.0, 0.0, 0.0], atol=1e-9)
            assert limb.rest_flexion == pytest.approx(0.0, abs=1e-9)  # straight rest limbs: the hint decides


def test_bent_rest_limb_takes_its_hinge_from_the_geometry() -> None:
    """A rest arm already bent forward (like Rigify's) gets the same hinge whatever the hint's length."""
    heads = RIG.heads.copy()
    tails = RIG.tails.copy()
    el = RIG.index("lowerarm_r")
    heads[el] += [0.0, 0.04, 0.0]  # elbow back: the forearm now bends forward
    tails[RIG.index("upperarm_r")] = heads[el]
    hints = np.broadcast_to([0.0, -1.0, 0.0], heads.shape)
    rest = rest_matrix_from_axes(heads, tails, hints)
    rig = Rig(RIG.names, RIG.parents, heads, tails, rest, RIG.roles)
    limb = limb_from_rig(rig, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)
    assert limb.rest_flexion > math.radians(3.0)
    # against the anatomy (bent backward at rest): the hint wins and the rest flexion is negative
    heads[el] -= [0.0, 0.08, 0.0]
    tails[RIG.index("upperarm_r")] = heads[el]
    rig2 = Rig(RIG.names, RIG.parents, heads, tails, rest_matrix_from_axes(heads, tails, hints), RIG.roles)
    back = limb_from_rig(rig2, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)
    assert back.rest_flexion < -math.radians(3.0)


def test_zero_length_segment_is_an_error() -> None:
    heads = RIG.heads.copy()
    heads[RIG.index("lowerarm_r")] = heads[RIG.index("upperarm_r")]
    tails = RIG.tails.copy()
    rig = Rig(RIG.names, RIG.parents, heads, tails, RIG.rest_rotations, RIG.roles)
    with pytest.raises(ValueError, match="coincide"):
        limb_from_rig(rig, "upperarm_r", "lowerarm_r", "hand_r", FORWARD)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_rotations_reproduce_the_joints_and_bend_only_about_the_hinge(seed: int) -> None:
    rng = np.random.default_rng(seed)
    root = RIG.heads[ARM.upper]
    targets = root + rng.normal(scale=0.35, size=(64, 3))
    poles = root + rng.normal(scale=0.5, size=(64, 3))
    sol = solve_limb(ARM, np.broadcast_to(root, targets.shape), targets, poles)
    q, pose = pose_limb(RIG, ARM, sol.upper_rotation, sol.lower_rotation)
    np.testing.assert_allclose(pose.heads[:, ARM.lower], sol.mid, atol=1e-9)
    np.testing.assert_allclose(pose.heads[:, ARM.end], sol.end, atol=1e-9)
    # the forearm's key is a pure rotation about local X: the hinge
    np.testing.assert_allclose(q[:, ARM.lower, 2:], 0.0, atol=1e-9)
    angle = 2.0 * np.arctan2(q[:, ARM.lower, 1], q[:, ARM.lower, 0])
    np.testing.assert_allclose(angle, sol.flexion, atol=1e-9)
    assert np.all(sol.flexion >= -1e-12) and np.all(sol.flexion <= MAX_FLEXION + 1e-12)  # never backwards
    reach = np.linalg.norm(targets - root, axis=1)
    inside = (reach > ARM.reach_at(MAX_FLEXION) + 1e-6) & (reach < ARM.max_reach - 1e-6)
    assert np.all(sol.target_error[inside] < 1e-9)  # reachable targets are met exactly
    assert np.all(sol.target_error[~inside] >= -1e-12)
    np.testing.assert_allclose(np.linalg.norm(sol.mid - root, axis=1), ARM.length_upper, atol=1e-9)


def test_elbow_points_at_the_pole_side() -> None:
    root = RIG.heads[ARM.upper]
    target = root + np.array([0.0, -0.35, 0.0])
    for pole_dir in ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]):
        pole = root + np.array(pole_dir)
        sol = solve_limb(ARM, root[None], target[None], pole[None])
        offset = sol.mid[0] - 0.5 * (root + target)
        assert offset @ np.array(pole_dir) > 0.05
        assert sol.flexion[0] > 0.5


def test_straight_limb_uses_the_pole_for_its_plane() -> None:
    root = RIG.heads[ARM.upper]
    direction = np.array([0.0, -1.0, 0.0])
    mid = root + ARM.length_upper * direction
    end = mid + ARM.length_lower * direction
    pole = root + np.array([0.0, 0.0, -1.0])
    pose = limb_rotations(ARM, root[None], mid[None], end[None], pole[None])
    assert np.all(np.isfinite(pose.upper_rotation)) and pose.flexion[0] == pytest.approx(0.0, abs=1e-12)
    hinge = pose.upper_rotation[0] @ ARM.hinge_local
    # flexing from here would swing the end away from the pole (the elbow toward it)
    bent = axis_angle_matrix(hinge, np.array(0.3)) @ direction
    assert bent @ np.array([0.0, 0.0, -1.0]) < 0.0


def test_min_flexion_keeps_the_arm_off_straight() -> None:
    root = RIG.heads[ARM.upper]
    far = root + np.array([[0.0, -2.0, 0.0]])
    sol = solve_limb(ARM, root[None], far, root[None] + [0.0, 0.3, -0.5], min_flexion=math.radians(8.0))
    assert sol.flexion[0] == pytest.approx(math.radians(8.0), abs=1e-9)
    assert sol.target_error[0] > 1.0


def test_legs_bend_knees_forward() -> None:
    hip = RIG.heads[LEG.upper]
    ankle = RIG.heads[LEG.end] + [0.0, 0.0, 0.06]  # crouch: the knee must bend
    pole = 0.5 * (hip + ankle) + FORWARD
    sol = solve_limb(LEG, hip[None], ankle[None], pole[None])
    assert sol.flexion[0] > 0.2
    assert (sol.mid[0] - 0.5 * (hip + ankle)) @ FORWARD > 0.0  # the knee goes forward
    assert sol.target_error[0] < 1e-9


def test_swing_twist_clamp() -> None:
    small = Rotation.from_rotvec([0.2, 0.3, 0.1]).as_matrix()
    np.testing.assert_allclose(swing_twist_clamp(small[None], 1.0, 1.0)[0], small, atol=1e-12)
    big = Rotation.from_rotvec([1.2, 0.0, 0.0]).as_matrix()[None]  # pure swing of 1.2 rad about X
    out = swing_twist_clamp(big, 0.5, 1.0)
    np.testing.assert_allclose(Rotation.from_matrix(out).as_rotvec(), [[0.5, 0.0, 0.0]], atol=1e-12)
    twist = Rotation.from_rotvec([0.0, 2.0, 0.0]).as_matrix()[None]
    out = swing_twist_clamp(twist, 0.5, 1.0)
    np.testing.assert_allclose(Rotation.from_matrix(out).as_rotvec(), [[0.0, 1.0, 0.0]], atol=1e-12)


def test_rotate_toward_turns_a_share_capped() -> None:
    rot = np.eye(3)[None]
    d = np.array([[1.0, 0.0, 0.0]])
    goal = np.array([[0.0, 1.0, 0.0]])
    out = rotate_toward(rot, d, goal, 0.2, math.radians(45.0))
    assert math.degrees(math.atan2(out[0, 1, 0], out[0, 0, 0])) == pytest.approx(18.0)
    capped = rotate_toward(rot, d, goal, 0.9, math.radians(10.0))
    assert math.degrees(math.atan2(capped[0, 1, 0], capped[0, 0, 0])) == pytest.approx(10.0)
    same = rotate_toward(rot, d, d, 0.5, 1.0)
    np.testing.assert_allclose(same, rot)


def test_batches_of_any_leading_shape() -> None:
    root = np.broadcast_to(RIG.heads[ARM.upper], (3, 5, 3))
    targets = root + np.random.default_rng(4).normal(scale=0.3, size=(3, 5, 3))
    poles = root + [0.0, 0.3, -0.5]
    sol = solve_limb(ARM, root, targets, poles)
    assert sol.upper_rotation.shape == (3, 5, 3, 3) and sol.flexion.shape == (3, 5)
    flat = solve_limb(ARM, root.reshape(-1, 3), targets.reshape(-1, 3), poles.reshape(-1, 3))
    np.testing.assert_allclose(flat.lower_rotation.reshape(3, 5, 3, 3), sol.lower_rotation, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 1.5), st.floats(0.0, 1.6))
def test_aimed_hand_rolls_and_bends_within_its_limits(seed: int, cone: float, twist: float) -> None:
    rng = np.random.default_rng(seed)
    lower = Rotation.random(24, random_state=seed).as_matrix()
    wanted = rng.normal(size=(24, 3))
    axis_local = np.array([0.0, 0.0, 1.0])  # the fighter's handle: across the fist
    hand = aim_end(ARM, lower, axis_local, wanted, cone, twist)
    follow = lower @ ARM.end_relative
    dev = np.degrees(np.arccos(np.clip(np.sum(hand[:, :, 1] * follow[:, :, 1], axis=1), -1.0, 1.0)))
    assert np.all(dev <= math.degrees(cone) + 1e-4)
    np.testing.assert_allclose(np.linalg.det(hand), 1.0, atol=1e-9)
    # with room enough, the handle points exactly where it is asked to
    free = aim_end(ARM, lower, axis_local, wanted, math.pi, math.pi)
    handle = np.einsum("fij,j->fi", free, axis_local)
    np.testing.assert_allclose(handle, wanted / np.linalg.norm(wanted, axis=1, keepdims=True), atol=1e-9)


def test_aimed_hand_roll_is_unwrapped_over_frames() -> None:
    """A wanted handle circling the forearm: the roll grows smoothly to its limit and stays there."""
    frames = 60
    lower = np.broadcast_to(np.eye(3), (frames, 3, 3))
    follow_y = (lower @ ARM.end_relative)[0, :, 1]
    side = np.cross(follow_y, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(follow_y, side)
    turn = np.linspace(0.0, 1.9 * np.pi, frames)
    wanted = np.cos(turn)[:, None] * side + np.sin(turn)[:, None] * other
    hand = aim_end(ARM, lower, np.array([0.0, 0.0, 1.0]), wanted, 0.0, math.radians(90.0))
    steps = np.degrees(
        np.linalg.norm(Rotation.from_matrix(np.einsum("fji,fjk->fik", hand[:-1], hand[1:])).as_rotvec(), axis=1)
    )
    assert steps.max() < 10.0  # no flip from +90 to −90


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 10), st.floats(0.02, 0.5))
def test_limit_rotation_rate_caps_each_step_and_keeps_the_rest(seed: int, first: int, max_step: float) -> None:
    rots = Rotation.random(20, random_state=seed).as_matrix()
    out = limit_rotation_rate(rots, first, max_step)
    np.testing.assert_array_equal(out[: first + 1], rots[: first + 1])  # up to ``first``: untouched
    steps = Rotation.from_matrix(np.einsum("fji,fjk->fik", out[:-1], out[1:])).magnitude()
    assert np.all(steps[first:] <= max_step + 1e-9)
    np.testing.assert_allclose(np.einsum("fji,fjk->fik", out, out), np.broadcast_to(np.eye(3), out.shape), atol=1e-9)
    slow = Rotation.from_rotvec(np.outer(np.arange(20), [0.0, 0.0, 0.5 * max_step])).as_matrix()
    np.testing.assert_allclose(limit_rotation_rate(slow, first, max_step), slow, atol=1e-12)  # slow enough: kept
    np.testing.assert_array_equal(limit_rotation_rate(rots[:1], 0, max_step), rots[:1])  # nothing after ``first``
    np.testing.assert_array_equal(limit_rotation_rate(rots, 30, max_step), rots)  # ``first`` past the clip


def _largest_turn(pose) -> float:
    """Degrees: the most the upper bone (world) or the lower bone (against the upper) turns in one frame."""
    up = pose.upper_rotation
    rel = np.swapaxes(up, -1, -2) @ pose.lower_rotation
    turns = [rotation_angle(np.swapaxes(r[:-1], -1, -2) @ r[1:]) for r in (up, rel)]
    return float(np.degrees(max(t.max() for t in turns)))


@settings(max_examples=40, deadline=None)
@given(
    miss=st.floats(0.02, 0.3),
    heading=st.floats(0.0, 2.0 * math.pi),
    step=st.floats(0.005, 0.02),
)
def test_a_hand_passing_by_the_shoulder_turns_the_arm_a_bounded_amount_per_frame(
    miss: float, heading: float, step: float
) -> None:
    """A target moving ``step`` m a frame on a straight line ``miss`` m from the shoulder, through the ball
    the folded arm cannot enter, the pole well off the line: every frame's turn stays under 45° per
    centimetre of the target's step (the frame-by-frame clamp turned it up to ~100°/cm: a flip). A path
    exactly through the shoulder is left out: which way round the arm goes there is decided by rounding."""
    root = RIG.heads[ARM.upper]
    along = np.array([math.cos(heading), 0.0, math.sin(heading)])
    aside = np.array([-math.sin(heading), 0.0, math.cos(heading)])
    target = root + miss * aside + np.arange(-40, 41)[:, None] * step * along
    pole = root + 0.5 * (target - root) + [0.0, -0.6, 0.0]
    pose = solve_limb_path(ARM, root, target, pole, min_flexion=math.radians(8.0))
    assert _largest_turn(pose) <= 45.0 * step / 0.01
    outside = np.linalg.norm(target - root, axis=-1) >= ARM.reach_at(MAX_FLEXION)
    frame = solve_limb(ARM, root, target, pole, min_flexion=math.radians(8.0))
    np.testing.assert_array_equal(pose.mid[outside], frame.mid[outside])  # reachable frames: solve_limb's answer


def test_solve_limb_path_is_solve_limb_where_every_frame_is_well_defined() -> None:
    root = RIG.heads[ARM.upper]
    t = np.linspace(0.0, 1.0, 30)[:, None]
    target = root + [0.1, -0.3, -0.2] + 0.1 * np.hstack([np.sin(3 * t), np.cos(2 * t), t])
    pole = root + [-0.2, 0.0, -0.5]
    a, b = solve_limb_path(ARM, root, target, pole), solve_limb(ARM, root, target, pole)
    np.testing.assert_array_equal(a.upper_rotation, b.upper_rotation)
    np.testing.assert_array_equal(a.lower_rotation, b.lower_rotation)


# -- the elbow's side and the hand's roll never flip (issue 15) ------------------------------------------


def _turns(rotations: np.ndarray) -> np.ndarray:
    """Radians (F − 1,) each rotation (F, 3, 3) turns from the one before."""
    return rotation_angle(np.swapaxes(rotations[:-1], -1, -2) @ rotations[1:])


@settings(max_examples=30, deadline=None)
@given(
    rotations=st.integers(0, 2**31 - 1),
    angle=st.floats(-3.1, 3.1),
    tilt=st.floats(0.0, 0.5),
)
def test_turn_about_line_finds_the_turn_of_least_angle(rotations: int, angle: float, tilt: float) -> None:
    """ψ* is where the turn from ``before`` is least over a fine sweep of ψ, and the turn at any ψ is
    acos((a + r·cos(ψ − ψ*) − 1) / 2)."""
    after, wobble = Rotation.random(2, random_state=rotations)
    axis = normalized(np.array([0.3, -0.8, 0.5]))
    before = (Rotation.from_rotvec(tilt * wobble.as_rotvec()) * Rotation.from_rotvec(angle * axis) * after).as_matrix()
    along, reach, best = turn_about_line(before, after.as_matrix(), axis)
    sweep = np.linspace(-math.pi, math.pi, 2001)
    turned = Rotation.from_rotvec(sweep[:, None] * axis).as_matrix() @ after.as_matrix()
    turn = rotation_angle(turned @ before.T)
    np.testing.assert_allclose(np.cos(turn), 0.5 * (along + reach * np.cos(sweep - best) - 1.0), atol=1e-12)
    assert abs(math.remainder(sweep[np.argmin(turn)] - best, 2 * math.pi)) <= 2 * math.pi / 2000 + 1e-12
    if tilt == 0.0:  # ``before`` is ``after`` turned about the line: ψ* undoes it exactly
        assert math.remainder(best - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def _pole_past_the_shoulder(miss: float, step: float, phase: float = 0.5, frames: int | None = None):
    """A hand held still 0.4 m from the shoulder; its pole moves ``step`` m a frame along a line across the arm
    that passes ``miss`` m from the shoulder (as the thesis's per-phase poles, hung off the shoulder→hand
    midpoint, can pass it): the pole stays square to the arm's line, so nothing fades it, yet its side of
    the line turns half round within a few frames when ``miss`` is small against ``step`` (within one when
    ``phase`` 0.5 puts the crossing between two frames)."""
    frames = 2 * int(0.3 / step) + 1 if frames is None else frames
    root = RIG.heads[ARM.upper]
    line = normalized(np.array([0.2, -0.9, -0.3]))
    across = normalized(np.cross(line, [0.0, 0.0, 1.0]))
    aside = np.cross(across, line)
    offsets = step * (np.arange(frames) - frames // 2 + phase)
    pole = root + offsets[:, None] * across + miss * aside
    target = np.broadcast_to(root + 0.4 * line, pole.shape)
    return root, target, pole


@settings(max_examples=40, deadline=None)
@given(miss=st.floats(0.001, 0.1), step=st.floats(0.005, 0.06), phase=st.floats(0.0, 1.0), limit=st.floats(10.0, 60.0))
def test_an_elbow_whose_pole_crosses_the_arm_turns_no_faster_than_the_limit(
    miss: float, step: float, phase: float, limit: float
) -> None:
    """Without a limit the upper arm turns by the pole's side's turn, up to ~180° a frame. With one, it
    turns at most ``limit`` a frame wherever some side allows that, else by the least any side allows;
    the joints stay exactly where the IK puts them, and every frame before the first held-back one is
    the unlimited answer bit for bit."""
    root, target, pole = _pole_past_the_shoulder(miss, step, phase)
    free = solve_limb_path(ARM, root, target, pole)
    held = solve_limb_path(ARM, root, target, pole, max_turn=math.radians(limit))
    free_turns, held_turns = np.degrees(_turns(free.upper_rotation)), np.degrees(_turns(held.upper_rotation))
    axis = normalized(held.end - root)
    for f in range(1, len(target)):
        along, reach, _ = turn_about_line(held.upper_rotation[f - 1], held.upper_rotation[f], axis[f])
        least = math.degrees(math.acos(np.clip(0.5 * (along + reach - 1.0), -1.0, 1.0)))
        assert held_turns[f - 1] <= max(limit, least) + 1e-6, (f, held_turns[f - 1], least)
    np.testing.assert_array_equal(held.end, free.end)
    np.testing.assert_allclose(np.linalg.norm(held.mid - root, axis=-1), ARM.length_upper, atol=1e-12)
    hinge = np.swapaxes(free.upper_rotation, -1, -2) @ free.lower_rotation
    np.testing.assert_allclose(np.swapaxes(held.upper_rotation, -1, -2) @ held.lower_rotation, hinge, atol=1e-12)
    first = int(np.argmax(free_turns > limit)) if np.any(free_turns > limit) else len(free_turns)
    np.testing.assert_array_equal(held.upper_rotation[: first + 1], free.upper_rotation[: first + 1])


@settings(max_examples=30, deadline=None)
@given(miss=st.floats(0.001, 0.1), step=st.floats(0.005, 0.06), phase=st.floats(0.0, 1.0), limit=st.floats(5.0, 60.0))
def test_frames_clearly_within_the_turn_limit_skip_only_a_test_they_would_pass(
    miss: float, step: float, phase: float, limit: float
) -> None:
    """limit_side_turn tests exactly only the frames whose summed trace does not clear the bound by
    TURN_TEST_MARGIN: testing every frame exactly (an infinite margin) gives the same bits."""
    root, target, pole = _pole_past_the_shoulder(miss, step, phase)
    free = solve_limb_path(ARM, root, target, pole)
    spin = Rotation.from_rotvec(np.outer(np.arange(len(target)), [0.0, 0.1, 0.3])).as_matrix()
    for parent in (None, spin):
        fast = limit_side_turn(free, root, math.radians(limit), parent_rotation=parent)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(limbs, "TURN_TEST_MARGIN", math.inf)
            exact = limit_side_turn(free, root, math.radians(limit), parent_rotation=parent)
        for a, b in ((fast.mid, exact.mid), (fast.upper_rotation, exact.upper_rotation)):
            np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))
        np.testing.assert_array_equal(fast.lower_rotation.view(np.uint64), exact.lower_rotation.view(np.uint64))


def test_without_a_limit_the_crossing_pole_flips_the_arm_and_with_one_it_does_not() -> None:
    """The case the property above draws from, fixed: the unlimited IK flips (like the issue's 141° twist),
    the limited one turns at most 40° a frame and meets the same end exactly."""
    root, target, pole = _pole_past_the_shoulder(0.002, 0.03)
    free = solve_limb_path(ARM, root, target, pole)
    held = solve_limb_path(ARM, root, target, pole, max_turn=math.radians(40.0))
    assert np.degrees(_turns(free.upper_rotation)).max() > 120.0
    assert np.degrees(_turns(held.upper_rotation)).max() <= 40.0 + 1e-9
    np.testing.assert_array_equal(held.end, free.end)


def test_limit_side_turn_measures_against_the_parent() -> None:
    """An upper bone carried by a parent that turns 30° a frame: measured against the parent, a still arm
    does not turn, so a 10° limit leaves it alone (against the world it would be held back)."""
    root, target, pole = _pole_past_the_shoulder(0.2, 0.0, frames=8)  # a still pole well off the arm
    spin = Rotation.from_rotvec(np.outer(np.arange(8), [0.0, 0.0, math.radians(30.0)])).as_matrix()
    free = solve_limb_path(ARM, root, target, pole)
    carried = LimbPose(
        free.mid, free.end, spin @ free.upper_rotation, spin @ free.lower_rotation, free.flexion, free.target_error
    )
    kept = limit_side_turn(carried, root, math.radians(10.0), parent_rotation=spin)
    np.testing.assert_array_equal(kept.upper_rotation, carried.upper_rotation)
    moved = limit_side_turn(carried, root, math.radians(10.0))
    assert not np.array_equal(moved.upper_rotation, carried.upper_rotation)


def _handle_past_the_forearm(
    step_deg: float, miss_deg: float, phase: float = 0.5, frames: int = 31
) -> tuple[np.ndarray, np.ndarray]:
    """The forearm still; the handle's wanted direction sweeps across the forearm's axis, passing
    ``miss_deg`` from it: the roll that brings the handle round turns through ~180° in a few frames (in
    one, when ``phase`` 0.5 puts the crossing between two)."""
    lower = np.broadcast_to(np.eye(3), (frames, 3, 3))
    follow = (lower @ ARM.end_relative)[0]
    y, x, z = follow[:, 1], follow[:, 0], follow[:, 2]
    sweep = np.radians(step_deg * (np.arange(frames) - frames // 2 + phase))
    miss = math.radians(miss_deg)
    wanted = np.cos(miss) * (np.cos(sweep)[:, None] * y + np.sin(sweep)[:, None] * x) + np.sin(miss) * z
    return lower, wanted


@settings(max_examples=30, deadline=None)
@given(
    step=st.floats(2.0, 10.0),
    miss=st.floats(0.5, 8.0),
    phase=st.floats(0.0, 1.0),
    cone=st.floats(0.0, 1.5),
    limit=st.floats(15.0, 60.0),
)
def test_a_hand_whose_handle_is_wanted_across_the_forearm_turns_no_faster_than_the_limit(
    step: float, miss: float, phase: float, cone: float, limit: float
) -> None:
    lower, wanted = _handle_past_the_forearm(step, miss, phase)
    axis_local = np.array([0.0, 0.0, 1.0])  # the fighter's handle: across the fist
    free = aim_end(ARM, lower, axis_local, wanted, cone, math.pi)
    held = aim_end(ARM, lower, axis_local, wanted, cone, math.pi, math.radians(limit))
    follow = lower @ ARM.end_relative
    held_turns = np.degrees(_turns(np.swapaxes(follow, -1, -2) @ held))
    free_turns = np.degrees(_turns(np.swapaxes(follow, -1, -2) @ free))
    # the forearm is still and the wanted direction moves at most ``step``: holding the roll keeps the hand
    # within the limit whenever the wrist's bend alone does
    assert np.all(held_turns <= np.maximum(limit, step + 1e-6) + 1e-6)
    dev = np.degrees(np.arccos(np.clip(np.sum(held[:, :, 1] * follow[:, :, 1], axis=-1), -1.0, 1.0)))
    assert np.all(dev <= math.degrees(cone) + 1e-6)  # still within the wrist's cone
    first = int(np.argmax(free_turns > limit)) if np.any(free_turns > limit) else len(free_turns)
    np.testing.assert_array_equal(held[: first + 1], free[: first + 1])


def test_without_a_limit_the_hand_flips_where_its_handle_is_wanted_along_the_forearm() -> None:
    lower, wanted = _handle_past_the_forearm(10.0, 1.0)
    axis_local = np.array([0.0, 0.0, 1.0])
    follow = lower @ ARM.end_relative
    free = aim_end(ARM, lower, axis_local, wanted, 0.5, math.pi)
    held = aim_end(ARM, lower, axis_local, wanted, 0.5, math.pi, math.radians(30.0))
    assert np.degrees(_turns(np.swapaxes(follow, -1, -2) @ free)).max() > 120.0
    assert np.degrees(_turns(np.swapaxes(follow, -1, -2) @ held)).max() <= 30.0 + 1e-6
