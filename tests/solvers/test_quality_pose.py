"""Pose metrics: each one catches what it claims to, on poses built to break it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from solvers.params import StrikeParams, Target, Weapon
from solvers.quality import (
    JERK_LIMIT,
    bone_length_error,
    elbow_angles,
    hand_target_error,
    jerk,
    jerk_stats,
    joint_offset_error,
    knee_angles,
    pose_violations,
    shoulder_cone,
    spine_twist,
)
from solvers.rig import Pose, forward_kinematics, identity_quats
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike

RIG = fighter_rig()


def posed(**turns: tuple[str, float]) -> Pose:
    """FK with some bones turned about a local axis: name=(axis, degrees)."""
    q = identity_quats(1, bones=RIG.bone_count)
    for name, (axis, deg) in turns.items():
        vec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
        xyzw = Rotation.from_rotvec(np.radians(deg) * np.array(vec, float)).as_quat()
        q[0, RIG.index(name)] = xyzw[[3, 0, 1, 2]]
    return forward_kinematics(RIG, q)


def test_rest_pose_is_clean() -> None:
    pose = posed()
    assert bone_length_error(RIG, pose) < 1e-15
    assert joint_offset_error(RIG, pose) < 1e-15
    assert pose_violations(RIG, pose, twist_limit=70.0) == []


def test_stretched_bones_are_caught() -> None:
    pose = posed()
    bad = Pose(pose.rotations, pose.heads, pose.tails.copy())
    bad.tails[0, RIG.index("lowerarm_r")] += [0.0, 0.0, 0.01]
    assert bone_length_error(RIG, bad) > 1e-3
    moved = Pose(pose.rotations, pose.heads.copy(), pose.tails)
    moved.heads[0, RIG.index("hand_r")] += [0.02, 0.0, 0.0]
    assert joint_offset_error(RIG, moved) > 1e-3
    assert any("joint moves" in v for v in pose_violations(RIG, moved, 70.0))


def test_elbow_flexion_sign_catches_backward_bending() -> None:
    assert elbow_angles(RIG, posed(lowerarm_r=("x", 60.0)), "r").flexion[0] == pytest.approx(60.0)
    back = posed(lowerarm_r=("x", -20.0))
    assert elbow_angles(RIG, back, "r").flexion[0] == pytest.approx(-20.0)
    assert any("elbow_r" in v and "leaves" in v for v in pose_violations(RIG, back, 70.0))
    over = posed(lowerarm_l=("x", 160.0))
    assert any("elbow_l" in v for v in pose_violations(RIG, over, 70.0))


def test_knee_flexion_and_hinge_purity() -> None:
    assert knee_angles(RIG, posed(calf_l=("x", 45.0)), "l").flexion[0] == pytest.approx(45.0)
    sideways = posed(calf_r=("z", 20.0))  # a knee bending sideways: off its hinge
    assert knee_angles(RIG, sideways, "r").off_axis[0] == pytest.approx(20.0)
    assert any("off its hinge" in v for v in pose_violations(RIG, sideways, 70.0))


def test_shoulder_cone() -> None:
    assert shoulder_cone(RIG, posed(), "r")[0] == pytest.approx(0.0, abs=1e-6)
    assert shoulder_cone(RIG, posed(upperarm_r=("x", 90.0)), "r")[0] == pytest.approx(90.0)
    wild = posed(upperarm_r=("x", 175.0))
    assert any("shoulder_r" in v for v in pose_violations(RIG, wild, 70.0))


def test_spine_twist() -> None:
    # the fighter's spine bones point up: a turn about their local Y is a turn about world up
    assert spine_twist(RIG, posed(spine_03=("y", 30.0)))[0] == pytest.approx(30.0)
    assert spine_twist(RIG, posed(pelvis=("y", -20.0), spine_01=("y", -10.0)))[0] == pytest.approx(-30.0)
    assert any("spine twists" in v for v in pose_violations(RIG, posed(spine_02=("y", 80.0)), 70.0))


def test_spine_twist_on_a_rig_without_a_root_is_against_the_feet() -> None:
    """A rig without a root bone turns behind on its pelvis: the whole body turned is no twist (it read
    180° against the rest pose), the chest turned against the feet is."""
    rootless = replace(RIG, roles={role: bone for role, bone in RIG.roles.items() if role != "root"})
    turned = posed(root=("y", 180.0))  # the root bone points up: the whole body turns behind
    assert abs(spine_twist(rootless, turned)[0]) == pytest.approx(0.0, abs=1e-9)
    twisted = posed(root=("y", 180.0), spine_03=("y", 30.0))
    assert spine_twist(rootless, twisted)[0] == pytest.approx(30.0)
    assert spine_twist(RIG, twisted)[0] == pytest.approx(30.0)


def test_jerk_of_known_paths() -> None:
    fps = 30.0
    t = np.arange(20) / fps
    cubic = np.stack([t**3, np.zeros_like(t), np.zeros_like(t)], axis=1)
    np.testing.assert_allclose(jerk(cubic, fps)[:, 0], 6.0, rtol=1e-6)  # d³(t³)/dt³ = 6
    line = np.stack([t, 2 * t, -t], axis=1)
    assert jerk_stats(line, fps)[1] < 1e-9
    assert jerk(line[:3], fps).shape == (0, 3)
    kink = np.concatenate([np.zeros(10), np.arange(1, 11) * 0.1])  # 3 m/s starting from rest in one frame
    assert jerk_stats(np.stack([kink, 0 * kink, 0 * kink], axis=1), fps)[1] > 1000.0


def test_strikes_meet_every_threshold() -> None:
    for kind in ("side_swing", "overhead"):
        params = StrikeParams(strike_type=kind)
        s = plan_strike(RIG, Weapon(), Target(position=(0.3, -1.6, 0.0)), np.eye(4), params)
        rig = s.frame.rig
        located = tuple(rig.index(r) for r in ("root", "pelvis"))
        assert pose_violations(rig, s.pose, params.twist_limit, located) == []
        planned = s.planned_hand[s.phases["impact"]]
        assert hand_target_error(rig, s.pose, "r", planned, s.phases["impact"]) < 1e-3
        assert jerk_stats(s.frame.to_solve(s.hand_path), s.fps)[1] < JERK_LIMIT
        assert math.isfinite(jerk_stats(s.socket_path, s.fps)[0])
