"""The solve frame and the whole strike pipeline (plan_strike): frames, invariances, validity."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.fighter_rig import fighter_rig
from solvers.frame import SolveFrame, decompose_world_matrix, transform_rig
from solvers.rig import Rig, forward_kinematics, identity_quats

FIGHTER = fighter_rig()
Y_UP = Rotation.from_euler("x", 90, degrees=True).as_matrix()


def world_matrix(yaw_deg: float = 0.0, scale: float = 1.0, y_up: bool = False, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    rot = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix() @ (Y_UP if y_up else np.eye(3))
    m = np.eye(4)
    m[:3, :3] = scale * rot
    m[:3, 3] = offset
    return m


def armature_for(m: np.ndarray, world_rig: Rig = FIGHTER, yaw_deg: float = 0.0) -> Rig:
    """The armature-space rig that ``m`` puts in the world as ``world_rig`` turned by ``yaw_deg``."""
    rot, scale, _ = decompose_world_matrix(m)
    turn = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    return transform_rig(world_rig, rot.T @ turn, 1.0 / scale, np.zeros(3))


# --------------------------------------------------------------------------------------------------
# solve frame


@pytest.mark.parametrize("y_up", [False, True])
@pytest.mark.parametrize("scale", [1.0, 0.01, 3.0])
@pytest.mark.parametrize("yaw", [0.0, 37.0, -120.0, 180.0])
def test_solve_frame_recovers_the_fighter(yaw: float, scale: float, y_up: bool) -> None:
    m = world_matrix(yaw_deg=yaw, scale=scale, y_up=y_up, offset=(1.0, -2.0, 0.3))
    frame = SolveFrame.from_armature(m, armature_for(m))
    assert frame.scale == pytest.approx(scale)
    np.testing.assert_allclose(frame.rig.heads, FIGHTER.heads, atol=1e-9)
    np.testing.assert_allclose(frame.rig.rest_rotations, FIGHTER.rest_rotations, atol=1e-9)
    # a rig that faces another way in the world gets the yaw that turns it back to −Y
    turned = SolveFrame.from_armature(m, armature_for(m, yaw_deg=50.0))
    np.testing.assert_allclose(turned.rig.heads, FIGHTER.heads, atol=1e-9)
    assert np.degrees(turned.yaw) == pytest.approx(-50.0)


def test_world_and_solve_points_round_trip() -> None:
    m = world_matrix(yaw_deg=70.0, scale=0.01, y_up=True, offset=(3.0, 1.0, 0.5))
    frame = SolveFrame.from_armature(m, armature_for(m, yaw_deg=25.0))
    p = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(frame.to_world(frame.to_solve(p)), p, atol=1e-12)
    np.testing.assert_allclose(frame.to_solve(frame.origin), 0.0, atol=1e-12)
    v = frame.directions_to_solve(p)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), np.linalg.norm(p, axis=1))


@settings(max_examples=25, deadline=None)
@given(
    yaw=st.floats(-180, 180),
    turn=st.floats(-180, 180),
    scale=st.sampled_from([0.01, 0.1, 1.0, 2.5]),
    y_up=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_keys_pose_the_armature_in_world_as_in_the_solve_frame(
    yaw: float, turn: float, scale: float, y_up: bool, seed: int
) -> None:
    """World pose from (world matrix, armature rig, keys) = the solve-frame pose mapped to world."""
    m = world_matrix(yaw_deg=yaw, scale=scale, y_up=y_up, offset=(0.5, -1.0, 0.2))
    frame = SolveFrame.from_armature(m, armature_for(m, yaw_deg=turn))
    rng = np.random.default_rng(seed)
    xyzw = Rotation.random(2 * FIGHTER.bone_count, random_state=seed).as_quat()
    quats = xyzw[:, [3, 0, 1, 2]].reshape(2, FIGHTER.bone_count, 4)
    loc_solve = np.zeros((2, FIGHTER.bone_count, 3))
    loc_solve[:, :2] = rng.normal(scale=0.3, size=(2, 2, 3))  # root and pelvis move, in metres
    keys = frame.location_keys(loc_solve)
    arm_world = frame.armature_pose_to_world(forward_kinematics(frame.armature_rig, quats, keys))
    solve_world = frame.pose_to_world(forward_kinematics(frame.rig, quats, loc_solve))
    np.testing.assert_allclose(arm_world.heads, solve_world.heads, atol=1e-9)
    np.testing.assert_allclose(arm_world.tails, solve_world.tails, atol=1e-9)
    np.testing.assert_allclose(arm_world.rotations, solve_world.rotations, atol=1e-9)
    # and the armature pose really is world_matrix @ armature-space pose
    arm = forward_kinematics(frame.armature_rig, quats, keys)
    np.testing.assert_allclose(arm_world.heads, arm.heads @ m[:3, :3].T + m[:3, 3], atol=1e-9)


def test_rest_forward_comes_from_the_pose_not_the_names() -> None:
    """Renaming every bone changes nothing; the feet and hips decide the forward."""
    names = tuple(f"b{i}" for i in range(FIGHTER.bone_count))
    roles = {role: names[FIGHTER.index(role)] for role in FIGHTER.roles}
    renamed = Rig(names, FIGHTER.parents, FIGHTER.heads, FIGHTER.tails, FIGHTER.rest_rotations, roles)
    m = world_matrix(yaw_deg=33.0)
    frame = SolveFrame.from_armature(m, renamed)
    assert np.degrees(frame.yaw) == pytest.approx(-33.0)


def test_solve_frame_rejects_bad_world_matrices() -> None:
    m = np.diag([1.0, 2.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="uniform scale"):
        SolveFrame.from_armature(m, FIGHTER)
    with pytest.raises(ValueError, match="mirror"):
        SolveFrame.from_armature(np.diag([-1.0, 1.0, 1.0, 1.0]), FIGHTER)
    with pytest.raises(ValueError, match="finite"):
        SolveFrame.from_armature(np.full((4, 4), np.nan), FIGHTER)
    with pytest.raises(ValueError, match=r"shape \(4, 4\)"):
        SolveFrame.from_armature(np.eye(3), FIGHTER)
    with pytest.raises(ValueError, match="scale"):
        SolveFrame.from_armature(np.diag([1e-6, 1e-6, 1e-6, 1.0]), FIGHTER)
    with pytest.raises(ValueError, match="affine"):
        bad = np.eye(4)
        bad[3, 0] = 0.5
        SolveFrame.from_armature(bad, FIGHTER)
    lying = world_matrix(y_up=True)  # the fighter's Z-up data under a Y-up object rotation: lies on its back
    with pytest.raises(ValueError, match="off world up"):
        SolveFrame.from_armature(lying, FIGHTER)


def test_feet_against_hips_are_caught() -> None:
    """Feet pointing backwards (heel→toe +Y) disagree with the hips' forward (−Y): a mis-built rig."""
    heads = FIGHTER.heads.copy()
    tails = FIGHTER.tails.copy()
    for side in ("l", "r"):
        for part in ("foot", "ball"):
            i = FIGHTER.index(f"{part}_{side}")
            heads[i, 1] *= -1
            tails[i, 1] *= -1
    flipped = Rig(FIGHTER.names, FIGHTER.parents, heads, tails, FIGHTER.rest_rotations, FIGHTER.roles)
    with pytest.raises(ValueError, match="feet point"):
        SolveFrame.from_armature(np.eye(4), flipped)


def test_identity_keys_give_the_rest_pose_in_world() -> None:
    m = world_matrix(yaw_deg=10.0, scale=0.01, y_up=True)
    frame = SolveFrame.from_armature(m, armature_for(m))
    pose = frame.pose_to_world(forward_kinematics(frame.rig, identity_quats(bones=FIGHTER.bone_count)))
    np.testing.assert_allclose(pose.heads, FIGHTER.heads, atol=1e-9)  # armature_for(m) stands as the fighter
