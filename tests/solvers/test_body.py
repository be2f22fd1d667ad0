"""Body capsules from a rig's pose and the target's capsule (solvers.body)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.body import (
    KINDS,
    PART_NAMES,
    SUNK,
    body_capsules,
    body_parts,
    join_capsules,
    target_capsule,
    target_segment,
)
from solvers.chain.simulate import simulate_chain
from solvers.chain.spec import Capsules, ChainSpec
from solvers.frame import SolveFrame, transform_rig
from solvers.params import StrikeParams, Target, Weapon
from solvers.rig import Pose, forward_kinematics, identity_quats
from solvers.scene.fighter_rig import FIGHTER_HEIGHT, fighter_bones, fighter_rig
from solvers.strike import plan_strike

FIGHTER = fighter_rig()
REFERENCE_BONE = {"torso": ("pelvis", "spine_01", "spine_02", "spine_03"), "head": ("head",)}


def rest_pose(rig=FIGHTER) -> Pose:
    return forward_kinematics(rig, identity_quats(1, bones=rig.bone_count))


def capsule(caps: Capsules, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    k = PART_NAMES.index(name)
    return caps.a[..., k, :], caps.b[..., k, :], float(caps.radius[k])


@pytest.mark.parametrize("height", [1.2, 1.8, 2.4])
def test_radii_match_the_fighters_hand_set_body_radius(height: float) -> None:
    """Derived from proportions, the built-in fighter's radii come within 10 % of its BoneSpec values."""
    rig = fighter_rig(height)
    ref = {b.name: b.body_radius for b in fighter_bones(height)}
    for part in body_parts(rig):
        bones = REFERENCE_BONE.get(part.name, (part.name,))
        expected = np.mean([ref[b] for b in bones])
        assert part.radius == pytest.approx(expected, rel=0.10), part.name


@settings(max_examples=15, deadline=None)
@given(height=st.floats(1.0, 2.5), yaw=st.floats(-180.0, 180.0), scale=st.sampled_from([0.01, 1.0, 3.0]))
def test_radii_scale_with_the_body_and_ignore_placement_and_units(height: float, yaw: float, scale: float) -> None:
    """Radii scale with the body; a turned armature in other units solves to the same radii (metres)."""
    base = {p.name: p.radius for p in body_parts(FIGHTER)}
    scaled = {p.name: p.radius for p in body_parts(fighter_rig(height))}
    for name, r in base.items():
        assert scaled[name] == pytest.approx(r * height / FIGHTER_HEIGHT, rel=1e-9)
    m = np.eye(4)
    m[:3, :3] = scale * Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    armature = transform_rig(FIGHTER, np.eye(3), 1.0 / scale, np.zeros(3))
    solved = {p.name: p.radius for p in body_parts(SolveFrame.from_armature(m, armature).rig)}
    for name, r in base.items():
        assert solved[name] == pytest.approx(r, rel=1e-9)


def test_rest_capsules_run_joint_to_joint() -> None:
    caps = body_capsules(FIGHTER, rest_pose())
    assert caps.a.shape == (1, len(PART_NAMES), 3) and not caps.is_target.any()
    heads = FIGHTER.heads
    a, b, _ = capsule(caps, "upperarm_r")
    np.testing.assert_allclose(a[0], heads[FIGHTER.index("upperarm_r")])
    np.testing.assert_allclose(b[0], heads[FIGHTER.index("lowerarm_r")])
    a, b, _ = capsule(caps, "calf_l")
    np.testing.assert_allclose(b[0], heads[FIGHTER.index("foot_l")])
    a, b, r = capsule(caps, "torso")
    np.testing.assert_allclose(a[0], heads[FIGHTER.index("pelvis")])
    np.testing.assert_allclose(b[0], heads[FIGHTER.index("neck")])
    # the head sits on the neck and reaches the top of the head bone (1.80 m) within a centimetre
    a, b, r = capsule(caps, "head")
    assert a[0, 2] - r < heads[FIGHTER.index("head"), 2] < a[0, 2]
    assert b[0, 2] + r == pytest.approx(1.80, abs=0.01)


def test_capsules_follow_the_animated_pose_in_world() -> None:
    """Per frame, each capsule's ends are the posed joints, mapped to world by the solve frame."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("z", 40.0, degrees=True).as_matrix()
    m[:3, 3] = (1.0, 2.0, 0.0)
    strike = plan_strike(FIGHTER, Weapon(), Target(position=(1.0, 0.5, 0.0)), m, StrikeParams())
    caps = body_capsules(strike.frame.rig, strike.pose, to_world=strike.frame)
    assert caps.a.shape == (strike.frame_count, len(PART_NAMES), 3)
    world = strike.frame.to_world(strike.pose.heads)
    a, b, _ = capsule(caps, "lowerarm_r")
    np.testing.assert_allclose(a, world[:, FIGHTER.index("lowerarm_r")], atol=1e-12)
    np.testing.assert_allclose(b, world[:, FIGHTER.index("hand_r")], atol=1e-12)
    np.testing.assert_allclose(b, strike.hand_path, atol=1e-12)  # the hand path is the wrist
    a, b, _ = capsule(caps, "upperarm_r")
    assert np.ptp(a, axis=0).max() > 0.02  # the shoulder moves with the torso's twist
    lengths = np.linalg.norm(b - a, axis=-1)
    np.testing.assert_allclose(lengths, lengths[0], atol=1e-9)  # a bone's capsule keeps its length


def test_radii_overrides_by_part_and_kind() -> None:
    parts = {p.name: p.radius for p in body_parts(FIGHTER, {"upperarm": 0.07, "upperarm_r": 0.08, "head": 0.12})}
    assert parts["upperarm_l"] == 0.07 and parts["upperarm_r"] == 0.08 and parts["head"] == 0.12
    assert parts["torso"] == pytest.approx(0.85 * 0.17)
    caps = body_capsules(FIGHTER, rest_pose(), {"calf": 0.0})
    assert capsule(caps, "calf_l")[2] == 0.0


@pytest.mark.parametrize(
    "radii, match",
    [
        ({"tail": 0.1}, "unknown body part 'tail'"),
        ({"head": -0.1}, r"radii\['head'\].*0 to 5"),
        ({"thigh": float("nan")}, r"radii\['thigh'\].*0 to 5"),
        ({"torso": "wide"}, r"radii\['torso'\] must be a number"),
        ({"calf_l": True}, r"radii\['calf_l'\] must be a number"),
    ],
)
def test_bad_radii_are_rejected(radii: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        body_parts(FIGHTER, radii)


def test_bad_pose_is_rejected() -> None:
    pose = rest_pose()
    with pytest.raises(ValueError, match=r"pose.heads must have shape \(F, \d+, 3\)"):
        body_capsules(FIGHTER, Pose(pose.rotations, pose.heads[:, :5], pose.tails))


def test_degenerate_neck_gives_a_finite_head() -> None:
    """A neck of zero length has no direction: the head's capsule goes straight up, never NaN."""
    pose = rest_pose()
    heads = pose.heads.copy()
    heads[:, FIGHTER.index("neck")] = heads[:, FIGHTER.index("head")]
    caps = body_capsules(FIGHTER, Pose(pose.rotations, heads, pose.tails))
    a, b, _ = capsule(caps, "head")
    assert np.all(np.isfinite(caps.a)) and np.all(np.isfinite(caps.b))
    assert b[0, 2] > a[0, 2]


@settings(max_examples=20, deadline=None)
@given(
    x=st.floats(-5.0, 5.0),
    z=st.floats(-1.0, 2.0),
    half=st.floats(0.2, 3.0),
    radius=st.floats(0.05, 2.0),
    frames=st.integers(1, 30),
)
def test_target_capsule_stands_on_its_base(x: float, z: float, half: float, radius: float, frames: int) -> None:
    """The target's capsule spans exactly its base to 2·half_height above it, radius cut to the half height."""
    target = Target(position=(x, 1.0, z), half_height=half, radius=radius)
    caps = target_capsule(target, frames)
    assert caps.a.shape == (frames, 1, 3) and caps.is_target.tolist() == [True]
    r = float(caps.radius[0])
    assert r == pytest.approx(min(radius, half))
    np.testing.assert_allclose(caps.a[:, 0, :2], [[x, 1.0]] * frames)
    assert caps.a[0, 0, 2] - r == pytest.approx(z, abs=1e-12)
    assert caps.b[0, 0, 2] + r == pytest.approx(z + 2 * half, abs=1e-12)
    assert caps.b[0, 0, 2] >= caps.a[0, 0, 2]
    a, b, r2 = target_segment(target)
    np.testing.assert_array_equal(a, caps.a[0, 0])
    assert r2 == r


def test_a_target_that_leaves_a_run_stops_acting_and_kicks_nothing() -> None:
    """``until``: the capsule stands through frame until − 1, then is SUNK metres down. A head resting on
    it moves as on a standing target until then; once it has sunk the head falls to hang under its
    anchor, at a fall's speed (nothing is thrown by the capsule's going)."""
    target, frames, until = Target(position=(0.0, 0.0, 0.0)), 40, 16
    standing = target_capsule(target, frames)
    leaving = target_capsule(target, frames, until)
    np.testing.assert_array_equal(leaving.a[:until], standing.a[:until])
    np.testing.assert_allclose(leaving.a[until:, :, 2], standing.a[until:, :, 2] - SUNK)
    np.testing.assert_allclose(leaving.b[until:, :, 2], standing.b[until:, :, 2] - SUNK)
    spec = ChainSpec()
    # the anchor (outside the target: inside it the chain would pass through) moves in over the top and
    # holds there, so the hanging head rests on the top's cap
    x = np.interp(np.arange(frames), [0, 12], [target.radius + 0.15, 0.1])
    anchor = np.stack([x, np.zeros(frames), np.full(frames, 2.0)], axis=1)
    held = simulate_chain(anchor, spec, 30.0, capsules=standing)
    passed = simulate_chain(anchor, spec, 30.0, capsules=leaving)
    a, b, r = target_segment(target)
    touching = r + spec.head_radius

    def gap(frame: int, motion) -> float:
        head = motion.positions[frame, -1]
        return float(np.linalg.norm(head - np.clip(head[2], a[2], b[2]) * np.array([0, 0, 1.0]))) - touching

    assert gap(until - 1, held) >= -1e-3  # resting on it
    np.testing.assert_array_equal(passed.positions[:until], held.positions[:until])
    assert gap(frames - 1, passed) < -0.05  # it has fallen in where the target stood
    assert passed.head_speed[until:].max() < 3.0  # a fall of some 20 cm, not a kick
    with pytest.raises(ValueError, match="until must be a whole number in 0 to 40"):
        target_capsule(target, frames, 41)


def test_target_capsule_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="frames must be a whole number >= 1"):
        target_capsule(Target(), 0)
    with pytest.raises(ValueError, match="target must be a solvers.params.Target"):
        target_capsule((0.0, 0.0, 0.0), 3)


def test_join_capsules_broadcasts_shared_against_per_character() -> None:
    body = body_capsules(FIGHTER, rest_pose())
    per_char = Capsules(a=np.stack([body.a, body.a + 1.0]), b=np.stack([body.b, body.b + 1.0]), radius=body.radius)
    joined = join_capsules(per_char, target_capsule(Target(), 1))
    assert joined.a.shape == (2, 1, len(PART_NAMES) + 1, 3)
    assert joined.is_target.tolist() == [False] * len(PART_NAMES) + [True]
    np.testing.assert_array_equal(joined.a[1, :, -1], joined.a[0, :, -1])  # the shared target, per character
    np.testing.assert_array_equal(joined.a[1, :, :-1], body.a + 1.0)
    with pytest.raises(ValueError, match="same frame count"):
        join_capsules(body, target_capsule(Target(), 2))
    with pytest.raises(ValueError, match="one or more Capsules"):
        join_capsules()


def test_kinds_and_part_names_agree() -> None:
    assert set(KINDS) == {name.rsplit("_", 1)[0] if name not in ("torso", "head") else name for name in PART_NAMES}
