"""The solve frame and the whole strike pipeline (plan_strike): frames, invariances, validity."""

from __future__ import annotations

import importlib.util
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.footwork_plan import FootworkRequest, FootworkResult
from solvers.frame import SolveFrame, decompose_world_matrix, transform_rig
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality import pose_violations
from solvers.rig import Rig, forward_kinematics, identity_quats, rest_matrix_from_axes, rig_from_arrays
from solvers.scene import bone_maps
from solvers.scene.fighter_rig import fighter_bones, fighter_rig
from solvers.strike import plan_strike, planted_legs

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


# --------------------------------------------------------------------------------------------------
# the strike pipeline

WEAPON = Weapon()


def target_toward(angle: float, distance: float, origin=(0.0, 0.0, 0.0), yaw: float = 0.0) -> Target:
    """A target ``distance`` m from the fighter's centre at ``angle`` (left +), the fighter standing at
    ``origin`` turned by ``yaw`` degrees."""
    a = math.radians(angle + yaw)
    return Target(position=tuple(np.asarray(origin, float) + [distance * math.sin(a), -distance * math.cos(a), 0.0]))


def located_indices(rig: Rig) -> tuple[int, ...]:
    return tuple(rig.index(r) for r in ("root", "pelvis") if rig.has_role(r))


def test_in_place_strike_outputs() -> None:
    s = plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -1.5, 0.0)), np.eye(4))
    assert s.decision == "in_place" and s.plan.zone == "front" and s.warnings == []
    f = s.frame_count
    assert f == s.phases["recovery_end"] + 1 == 49 and s.fps == 30.0
    assert list(s.phases) == ["windup_start", "strike_start", "impact", "follow_end", "recovery_end"]
    b = len(s.bone_names)
    assert s.local_quats.shape == (f, b, 4) and s.local_locations.shape == (f, b, 3)
    assert "weapon_r" not in s.bone_names and "hand_r" in s.bone_names
    np.testing.assert_allclose(np.linalg.norm(s.local_quats, axis=-1), 1.0, atol=1e-12)
    assert np.all(s.local_quats[0, :, 0] >= 0)
    assert np.all(np.sum(s.local_quats[1:] * s.local_quats[:-1], axis=-1) >= 0)  # hemisphere-continuous
    moving = [n for i, n in enumerate(s.bone_names) if np.any(s.local_locations[:, i] != 0)]
    assert set(moving) <= {"root", "pelvis"}
    for arr, shape in ((s.hand_path, (f, 3)), (s.socket_path, (f, 3)), (s.socket_rotation, (f, 3, 3))):
        assert arr.shape == shape and np.all(np.isfinite(arr))
    np.testing.assert_allclose(s.handle_tip - s.socket_path, WEAPON.handle_length * s.socket_rotation[:, :, 1])
    assert s.impact_hand_error < 1e-3
    assert s.chain is None and s.miss_m is None and s.contact_point is None
    chained = replace(s, impact_frame=22, head_speed=12.0, miss_m=0.01)
    assert chained.head_speed == 12.0 and chained.bone_names == s.bone_names


def test_keys_reproduce_the_world_paths_through_the_armature() -> None:
    """FK of (armature rig, keys) mapped by the world matrix = the Strike's world outputs; lengths kept."""
    m = world_matrix(yaw_deg=40.0, scale=0.01, y_up=True, offset=(2.0, 1.0, 0.0))
    arm = armature_for(m)
    s = plan_strike(arm, WEAPON, target_toward(20.0, 1.6, m[:3, 3]), m)
    quats = np.zeros((s.frame_count, arm.bone_count, 4))
    quats[..., 0] = 1.0
    locs = np.zeros((s.frame_count, arm.bone_count, 3))
    for b, name in enumerate(s.bone_names):
        quats[:, arm.index(name)] = s.local_quats[:, b]
        locs[:, arm.index(name)] = s.local_locations[:, b]
    pose = forward_kinematics(arm, quats, locs)
    world = pose.heads @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(world[:, arm.index("hand_r")], s.hand_path, atol=1e-9)
    np.testing.assert_allclose(world[:, arm.index("weapon_r")], s.socket_path, atol=1e-9)
    lengths = np.linalg.norm(pose.tails - pose.heads, axis=-1)
    assert np.max(np.abs(lengths - arm.lengths) / arm.lengths) < 1e-6
    assert np.max(np.abs(s.local_locations)) > 1.0  # armature units: centimetres here


def test_the_same_strike_in_any_world_placement() -> None:
    ref = plan_strike(FIGHTER, WEAPON, Target(position=(0.4, -1.5, 0.0)), np.eye(4))
    for yaw, scale, y_up in ((90.0, 1.0, False), (-35.0, 0.01, True), (170.0, 3.0, True)):
        m = world_matrix(yaw_deg=yaw, scale=scale, y_up=y_up, offset=(-1.0, 4.0, 0.0))
        arm = armature_for(m, yaw_deg=yaw)
        t = Rotation.from_euler("z", yaw, degrees=True).as_matrix() @ np.array([0.4, -1.5, 0.0]) + m[:3, 3]
        s = plan_strike(arm, WEAPON, Target(position=tuple(t)), m)
        assert s.bone_names == ref.bone_names and s.phases == ref.phases
        np.testing.assert_allclose(s.local_quats, ref.local_quats, atol=1e-9)
        np.testing.assert_allclose(s.local_locations * scale, ref.local_locations, atol=1e-9)
        np.testing.assert_allclose(s.frame.to_solve(s.hand_path), ref.hand_path, atol=1e-9)


def test_same_inputs_give_bit_identical_outputs() -> None:
    m = world_matrix(30.0, 0.01, True)
    args = (armature_for(m), WEAPON, Target(position=(0.5, -1.4, 0.1)), m)
    a = plan_strike(*args, StrikeParams(strike_type="overhead"))
    b = plan_strike(*args, StrikeParams(strike_type="overhead"))
    for field_name in ("local_quats", "local_locations", "hand_path", "socket_path", "socket_rotation", "handle_tip"):
        assert np.array_equal(getattr(a, field_name), getattr(b, field_name)), field_name


def test_out_of_reach_gives_no_frames_and_the_reason() -> None:
    s = plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -6.0, 0.0)), np.eye(4))
    assert s.decision == "out_of_reach" and s.frame_count == 0
    assert s.local_quats.shape[0] == 0 and s.hand_path.shape == (0, 3)
    assert "lunge reaches" in s.plan.reason and s.warnings == [s.plan.reason]


def test_without_footwork_a_lunge_is_reported_not_animated() -> None:
    s = plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -2.1, 0.0)), np.eye(4))
    assert s.decision == "lunge"
    assert any("no footwork" in w for w in s.warnings)
    assert any("short" in w for w in s.warnings)  # the head cannot reach from where it stands
    root = s.bone_names.index("root")
    assert np.all(s.local_locations[:, root] == 0.0)


def test_without_footwork_a_target_behind_is_struck_as_if_in_front() -> None:
    s = plan_strike(FIGHTER, WEAPON, target_toward(150.0, 1.4), np.eye(4))
    assert s.plan.zone == "behind" and s.plan.strike_angle == pytest.approx(0.0, abs=1e-3)
    assert any("as if the target were in front" in w for w in s.warnings)
    hand = s.pose.heads[s.phases["impact"], FIGHTER.index("hand_r")]
    assert hand[1] < -0.2  # the blow goes forward, not back over the shoulder


def _gliding_footwork(request: FootworkRequest) -> FootworkResult:
    """A test footwork: the body glides to the plan's displacement and turn by the impact, feet planted
    under the moving pelvis (enough to check the hook's contract)."""
    frames = request.phases.frame_count
    t = np.clip(np.arange(frames) / request.phases.impact, 0.0, 1.0)
    s = t * t * (3 - 2 * t)
    tf = np.broadcast_to(np.eye(4), (frames, 4, 4)).copy()
    yaw = np.radians(request.plan.turn_deg) * s
    c = np.array([*request.plan.centre, 0.0])
    rz = Rotation.from_euler("z", yaw).as_matrix()
    tf[:, :3, :3] = rz
    move = np.concatenate([request.plan.turn_shift + request.plan.displacement, [0.0]])  # the pivot's shift too
    tf[:, :3, 3] = c - np.einsum("fij,j->fi", rz, c) + s[:, None] * move
    pelvis_rot = np.einsum("fij,fjk->fik", rz, request.pelvis_rotation)
    pelvis_head = np.einsum("fij,fj->fi", rz, request.pelvis_head) + tf[:, :3, 3]
    feet = {}
    for side in ("l", "r"):
        ankle = request.rig.heads[request.rig.index(f"foot_{side}")]
        feet[side] = np.einsum("fij,j->fi", rz, ankle) + tf[:, :3, 3]
    legs = planted_legs(request.rig, pelvis_rot, pelvis_head, feet)
    for side in ("l", "r"):
        legs[f"foot_{side}"] = np.einsum(
            "fij,jk->fik", rz, request.rig.rest_rotations[request.rig.index(f"foot_{side}")]
        )
    return FootworkResult(body_transform=tf, leg_rotations=legs)


@pytest.mark.parametrize(("angle", "distance"), [(0.0, 2.2), (160.0, 1.5), (20.0, 0.6)])
def test_footwork_hook_carries_the_body_and_the_blow_lands(angle: float, distance: float) -> None:
    s = plan_strike(
        FIGHTER, WEAPON, Target(position=target_toward(angle, distance).position), np.eye(4), footwork=_gliding_footwork
    )
    assert s.decision in ("lunge", "in_place", "step_back")
    assert not any("no footwork" in w for w in s.warnings)
    assert s.impact_hand_error < 1e-3
    root = s.bone_names.index("root")
    if s.decision != "in_place" or s.plan.turn_deg:
        assert np.abs(s.local_locations[:, root]).max() > 0.05 or abs(s.plan.turn_deg) > 0
    rig = s.frame.rig
    assert pose_violations(rig, s.pose, StrikeParams().twist_limit, located_indices(rig)) == []
    if s.decision == "lunge":  # the body travelled to the plan's spot: the target is at the preferred distance
        pelvis = s.pose.heads[s.phases["impact"], rig.index("pelvis"), :2]
        left = np.linalg.norm(s.plan.target[:2] - pelvis) - 0.3
        assert left == pytest.approx(s.plan.radii.preferred, abs=0.05)


def test_bad_footwork_results_are_named() -> None:
    def wrong(request: FootworkRequest) -> FootworkResult:
        return FootworkResult(body_transform=np.eye(4), leg_rotations={})

    with pytest.raises(ValueError, match="body_transform"):
        plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -1.6, 0.0)), np.eye(4), footwork=wrong)

    def bad_role(request: FootworkRequest) -> FootworkResult:
        frames = request.phases.frame_count
        return FootworkResult(np.broadcast_to(np.eye(4), (frames, 4, 4)), {"hand_r": np.zeros((frames, 3, 3))})

    with pytest.raises(ValueError, match="leg_rotations has role 'hand_r'"):
        plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -1.6, 0.0)), np.eye(4), footwork=bad_role)


def test_invalid_inputs_raise_before_solving() -> None:
    target = Target(position=(0.0, -1.6, 0.0))
    with pytest.raises(ValueError, match="params must be"):
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), params={"fps": 30})
    with pytest.raises(ValueError, match="weapon must be"):
        plan_strike(FIGHTER, None, target, np.eye(4))
    with pytest.raises(ValueError, match="target must be"):
        plan_strike(FIGHTER, WEAPON, (0.0, -1.6, 0.0), np.eye(4))
    with pytest.raises(ValueError, match="rig must be"):
        plan_strike("fighter", WEAPON, target, np.eye(4))
    with pytest.raises(ValueError, match="footwork"):
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), footwork=3)
    with pytest.raises(ValueError, match="uniform scale"):
        plan_strike(FIGHTER, WEAPON, target, np.diag([1.0, 1.0, 2.0, 1.0]))
    broken = dict(FIGHTER.roles)
    broken["hand_r"] = "hand_l"  # the right hand's role on a bone that does not hang below lowerarm_r
    rig = Rig(FIGHTER.names, FIGHTER.parents, FIGHTER.heads, FIGHTER.tails, FIGHTER.rest_rotations, broken)
    with pytest.raises(ValueError, match="hand_r .* must hang below lowerarm_r"):
        plan_strike(rig, WEAPON, target, np.eye(4))
    missing = {r: b for r, b in FIGHTER.roles.items() if r != "calf_l"}
    with pytest.raises(ValueError, match="missing calf_l"):
        Rig(FIGHTER.names, FIGHTER.parents, FIGHTER.heads, FIGHTER.tails, FIGHTER.rest_rotations, missing)


def test_a_rig_without_socket_or_root_still_strikes() -> None:
    roles = {r: b for r, b in FIGHTER.roles.items() if not r.startswith("weapon") and r != "root"}
    rig = Rig(FIGHTER.names, FIGHTER.parents, FIGHTER.heads, FIGHTER.tails, FIGHTER.rest_rotations, roles)
    s = plan_strike(rig, WEAPON, Target(position=(0.0, -1.6, 0.0)), np.eye(4))
    assert "root" not in s.bone_names
    hand = s.pose.heads[:, rig.index("hand_r")]
    grip = np.linalg.norm(s.frame.to_solve(s.socket_path) - hand, axis=1)
    np.testing.assert_allclose(grip, 0.5 * rig.lengths[rig.index("hand_r")], atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(s.socket_rotation), 1.0, atol=1e-9)
    # at the stance the handle points forward across the fist, as the fighter's socket does
    assert s.frame.directions_to_solve(s.socket_rotation[0, :, 1]) @ [0.0, -1.0, 0.0] > 0.0


def test_only_the_bones_that_move_have_locations() -> None:
    s = plan_strike(FIGHTER, WEAPON, Target(position=(0.0, -1.6, 0.0)), np.eye(4))
    moving = {name for b, name in enumerate(s.bone_names) if np.any(s.local_locations[:, b] != 0.0)}
    assert moving == {"pelvis"}  # crouch; the root stays without footwork
    assert s.local_quats.shape == (s.frame_count, len(s.bone_names), 4)


# -- other rigs -------------------------------------------------------------------------------------


def _rigify_human() -> Path:
    """Rigify's human metarig source inside the installed bpy wheel, found without importing bpy."""
    spec = importlib.util.find_spec("bpy")
    for root in (spec.submodule_search_locations or []) if spec else []:
        for hit in sorted(Path(root).glob("*/scripts/addons*/rigify/metarigs/human.py")):
            return hit
    return Path("/nonexistent/rigify/metarigs/human.py")


RIGIFY_HUMAN = _rigify_human()


def blender_rest_matrix(head: np.ndarray, tail: np.ndarray, roll: float) -> np.ndarray:
    """Blender's vec_roll_to_mat3: the bone matrix from its direction and roll (for reading metarigs)."""
    x, y, z = (tail - head) / np.linalg.norm(tail - head)
    if 1.0 + y > 1e-9:
        t = x * x + z * z
        if t > 1e-12:
            b = np.array(
                [
                    [(x * x * y + z * z) / t, x, x * z * (y - 1) / t],
                    [x * (y * y - 1) / t, y, z * (y * y - 1) / t],
                    [x * z * (y - 1) / t, z, (x * x + z * z * y) / t],
                ]
            )
        else:
            b = np.eye(3)
    else:
        b = np.diag([-1.0, -1.0, 1.0])
    r = Rotation.from_rotvec(roll * np.array([x, y, z])).as_matrix()
    return r @ b


def rigify_metarig() -> Rig:
    text = RIGIFY_HUMAN.read_text()
    bones: dict[str, dict] = {}
    order: list[str] = []
    current = None
    for line in text.splitlines():
        if m := re.match(r"\s*bone = arm\.edit_bones\.new\('([^']+)'\)", line):
            current = m.group(1)
            order.append(current)
            bones[current] = {"parent": None}
        elif current and (m := re.match(r"\s*bone\.(head|tail) = (.+)", line)):
            bones[current][m.group(1)] = np.array([float(v) for v in m.group(2).split(",")])
        elif current and (m := re.match(r"\s*bone\.roll = (.+)", line)):
            bones[current]["roll"] = float(m.group(1))
        elif current and (m := re.match(r"\s*bone\.parent = arm\.edit_bones\[bones\['([^']+)'\]\]", line)):
            bones[current]["parent"] = m.group(1)
        elif "bpy.ops.object.mode_set(mode='OBJECT')" in line and order:
            break
    heads = np.array([bones[n]["head"] for n in order])
    tails = np.array([bones[n]["tail"] for n in order])
    rest = np.array([blender_rest_matrix(bones[n]["head"], bones[n]["tail"], bones[n]["roll"]) for n in order])
    parents = [order.index(bones[n]["parent"]) if bones[n]["parent"] else -1 for n in order]
    roles = bone_maps.require(bone_maps.RIGIFY, order)
    return rig_from_arrays(order, parents, heads, tails, rest, roles)


@pytest.mark.skipif(not RIGIFY_HUMAN.exists(), reason="Rigify's metarig source is not installed here")
@pytest.mark.parametrize("kind", ["side_swing", "overhead"])
def test_rigify_human_metarig_strikes_cleanly(kind: str) -> None:
    rig = rigify_metarig()
    res = bone_maps.resolve(bone_maps.RIGIFY, rig.names)
    assert res.complete and set(res.missing_optional) == {"root", "weapon_r", "weapon_l"}
    for angle in (0.0, 50.0, -40.0):
        s = plan_strike(rig, WEAPON, target_toward(angle, 1.6), np.eye(4), StrikeParams(strike_type=kind))
        srig = s.frame.rig
        assert pose_violations(srig, s.pose, 70.0, located_indices(srig)) == []
        assert s.impact_hand_error < 1e-3
        assert np.all(np.isfinite(s.local_quats))


def test_bone_maps_resolve_prefixes_and_report_missing() -> None:
    names = [n.replace("mixamorig:", "mixamorig7:") for n in bone_maps.MIXAMO.values()]
    res = bone_maps.resolve(bone_maps.MIXAMO, names)
    assert res.complete and res.roles["pelvis"] == "mixamorig7:Hips"
    bare = bone_maps.resolve(bone_maps.MIXAMO, [n.split(":")[1] for n in bone_maps.MIXAMO.values()])
    assert bare.complete and bare.roles["hand_l"] == "LeftHand"
    partial = bone_maps.resolve(bone_maps.RIGIFY, ["spine", "spine.001", "hand.L"])
    assert "thigh_l" in partial.missing_required and "pelvis" not in partial.missing_required
    with pytest.raises(ValueError, match="required roles"):
        bone_maps.require(bone_maps.RIGIFY, ["spine"])
    assert bone_maps.resolve(bone_maps.FIGHTER, FIGHTER.names).roles == dict(FIGHTER.roles)
    for preset in bone_maps.PRESETS.values():
        assert set(preset) >= set(REQUIRED)


REQUIRED = ("pelvis", "spine_01", "neck", "head", "hand_l", "hand_r", "ball_l", "ball_r")


def test_mixamo_named_fighter_strikes() -> None:
    inverse = {FIGHTER.roles[r]: bone_maps.MIXAMO[r] for r in bone_maps.MIXAMO}
    names = tuple(inverse.get(n, n) for n in FIGHTER.names)
    roles = bone_maps.require(bone_maps.MIXAMO, names)
    rig = Rig(names, FIGHTER.parents, FIGHTER.heads, FIGHTER.tails, FIGHTER.rest_rotations, roles)
    s = plan_strike(rig, WEAPON, Target(position=(0.0, -1.6, 0.0)), np.eye(4))
    assert "mixamorig:RightHand" in s.bone_names and s.impact_hand_error < 1e-3


# -- generated rigs, placements, targets and parameters -----------------------------------------------


def perturbed_fighter(height: float, seed: int, strength: float) -> Rig:
    """The fighter at ``height``, its rest pose bent by a small smooth random deformation of space."""
    rng = np.random.default_rng(seed)
    specs = fighter_bones(height)
    lin = np.eye(3) + strength * rng.normal(size=(3, 3)) * [[1, 0.3, 0.3], [0.3, 1, 0.3], [0.3, 0.3, 1]]
    quad = strength * rng.normal(size=3) / height

    def warp(p: tuple) -> np.ndarray:
        v = np.asarray(p, float)
        return lin @ v + quad * v[2] * v[2] * [1.0, 1.0, 0.0]

    names = [b.name for b in specs]
    heads = np.array([warp(b.head) for b in specs])
    tails = np.array([warp(b.tail) for b in specs])
    rest = rest_matrix_from_axes(heads, tails, np.array([b.z_hint for b in specs], float))
    parents = [names.index(b.parent) if b.parent else -1 for b in specs]
    return Rig(tuple(names), np.array(parents), heads, tails, rest, FIGHTER.roles)


# Blender's NTSC presets: 23.98, 29.97, 59.94 (fps / 1.001), also as the scene computes them from its float32
# fps_base (24 / 1.00100004673...).
NTSC_RATES = [24000 / 1001, 24 / float(np.float32(1.001)), 30000 / 1001, 60000 / 1001]


@pytest.mark.parametrize("fps", NTSC_RATES, ids=["23.976", "23.98-preset", "29.97", "59.94"])
@pytest.mark.parametrize(("angle", "distance"), [(0.0, 1.5), (10.0, 2.0)], ids=["in-place", "lunge"])
def test_a_strike_at_an_ntsc_frame_rate(fps: float, angle: float, distance: float) -> None:
    from solvers.footwork import strike_footwork

    params = StrikeParams(fps=fps)
    assert params.fps == fps
    s = plan_strike(FIGHTER, WEAPON, target_toward(angle, distance), np.eye(4), params, footwork=strike_footwork)
    assert s.decision == ("in_place" if distance < 2.0 else "lunge") and s.fps == fps
    thesis = round(sum(params.phase_times) * fps) + 1
    if s.decision == "in_place":
        assert s.frame_count == thesis
    else:  # the wind-up and the recovery wait for the feet (issue 16), every step π/V at this rate too
        assert s.frame_count > thesis and not [w for w in s.warnings if "sped up" in w], s.warnings
    for arr in (s.local_quats, s.local_locations, s.hand_path, s.socket_path):
        assert np.all(np.isfinite(arr))
    rig = s.frame.rig
    assert pose_violations(rig, s.pose, params.twist_limit, located_indices(rig)) == []
    assert s.impact_hand_error < 1e-3


@settings(max_examples=30, deadline=None)
@given(
    height=st.floats(1.4, 2.2),
    seed=st.integers(0, 2**31 - 1),
    strength=st.floats(0.0, 0.05),
    yaw=st.floats(-180.0, 180.0),
    scale=st.sampled_from([0.01, 1.0, 2.0]),
    y_up=st.booleans(),
    angle=st.floats(-180.0, 180.0),
    distance=st.floats(0.75, 3.5),  # closer, the target stands inside the fighter (an error)
    ground=st.floats(-0.2, 0.2),
    kind=st.sampled_from(["side_swing", "overhead"]),
    side=st.sampled_from(["r", "l"]),
    fps=st.sampled_from([24.0, 30.0, 60.0]),
)
def test_generated_cases_are_finite_and_within_every_limit(
    height, seed, strength, yaw, scale, y_up, angle, distance, ground, kind, side, fps
) -> None:
    world_rig = perturbed_fighter(height, seed, strength)
    m = world_matrix(yaw_deg=yaw, scale=scale, y_up=y_up, offset=(1.0, -0.5, ground))
    arm = armature_for(m, world_rig, yaw_deg=yaw)
    a = math.radians(angle + yaw)
    centre = Rotation.from_euler("z", yaw, degrees=True).as_matrix() @ (
        world_rig.heads[world_rig.index("pelvis")] * [1, 1, 0]
    )
    base = m[:3, 3] + centre + np.array([distance * math.sin(a), -distance * math.cos(a), 0.0])
    params = StrikeParams(strike_type=kind, strike_side=side, fps=fps)
    s = plan_strike(arm, WEAPON, Target(position=tuple(base)), m, params)
    if s.frame_count == 0:
        assert s.decision == "out_of_reach" and s.plan.reason
        return
    for arr in (s.local_quats, s.local_locations, s.hand_path, s.socket_path, s.socket_rotation, s.handle_tip):
        assert np.all(np.isfinite(arr))
    rig = s.frame.rig
    assert pose_violations(rig, s.pose, params.twist_limit, located_indices(rig)) == []
    if not any("short" in w or "misses" in w for w in s.warnings):
        assert s.impact_hand_error < 1e-3


@settings(max_examples=40, deadline=None)
@given(
    sx=st.floats(0.5, 2.0),
    sy=st.floats(0.5, 2.0),
    sz=st.floats(0.5, 2.0),
    bad=st.sampled_from(["scale", "nan_matrix", "nan_rig", "mirror", "zero_segment"]),
)
def test_generated_invalid_inputs_raise_value_error(sx: float, sy: float, sz: float, bad: str) -> None:
    target = Target(position=(0.0, -1.6, 0.0))
    m = np.eye(4)
    rig = FIGHTER
    if bad == "scale":
        if max(sx, sy, sz) - min(sx, sy, sz) < 1e-3:
            return
        m = np.diag([sx, sy, sz, 1.0])
        match = "uniform scale"
    elif bad == "nan_matrix":
        m[1, 2] = np.nan
        match = "world_matrix must be finite"
    elif bad == "mirror":
        m = np.diag([-sx, sx, sx, 1.0])
        match = "mirror"
    elif bad == "nan_rig":
        heads = FIGHTER.heads.copy()
        heads[int(sx * 10) % FIGHTER.bone_count, 0] = np.inf
        with pytest.raises(ValueError, match="rig.heads must be finite"):
            Rig(FIGHTER.names, FIGHTER.parents, heads, FIGHTER.tails, FIGHTER.rest_rotations, FIGHTER.roles)
        return
    else:
        heads = FIGHTER.heads.copy()
        heads[FIGHTER.index("hand_r")] = heads[FIGHTER.index("lowerarm_r")]
        rig = Rig(FIGHTER.names, FIGHTER.parents, heads, FIGHTER.tails, FIGHTER.rest_rotations, FIGHTER.roles)
        match = "coincide"
    with pytest.raises(ValueError, match=match):
        plan_strike(rig, WEAPON, target, m)
