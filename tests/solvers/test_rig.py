"""solvers.rig: forward kinematics, its inverse for rotations and locations, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.rig import (
    Rig,
    continuous_hemisphere,
    forward_kinematics,
    heads_from_world,
    identity_quats,
    is_ancestor,
    local_locations_from_world,
    local_quats_from_world,
    normalized,
    rest_matrix_from_axes,
    rig_from_arrays,
    subtree,
)
from solvers.scene.fighter_rig import fighter_rig

RIG = fighter_rig()


def _random_quats(seed: int, frames: int, bones: int) -> np.ndarray:
    xyzw = Rotation.random(frames * bones, random_state=seed).as_quat()
    return xyzw[:, [3, 0, 1, 2]].reshape(frames, bones, 4)


def test_identity_pose_is_the_rest_pose() -> None:
    pose = forward_kinematics(RIG, identity_quats(bones=RIG.bone_count))
    np.testing.assert_allclose(pose.heads, RIG.heads, atol=1e-12)
    np.testing.assert_allclose(pose.tails, RIG.tails, atol=1e-12)
    np.testing.assert_allclose(pose.rotations, RIG.rest_rotations, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_fk_inverse_round_trip_rotations_and_locations(seed: int) -> None:
    q = _random_quats(seed, 3, RIG.bone_count)
    loc = np.random.default_rng(seed).normal(scale=0.2, size=(3, RIG.bone_count, 3))
    pose = forward_kinematics(RIG, q, loc)
    q_back = local_quats_from_world(RIG, pose.rotations)
    same = np.minimum(np.abs(q_back - q).max(-1), np.abs(q_back + q).max(-1))
    assert same.max() < 1e-9
    assert np.all(q_back[..., 0] >= 0)
    loc_back = local_locations_from_world(RIG, pose.rotations, pose.heads)
    np.testing.assert_allclose(loc_back, loc, atol=1e-9)
    heads = heads_from_world(RIG, pose.rotations, {i: pose.heads[:, i] for i in range(RIG.bone_count)})
    np.testing.assert_allclose(heads, pose.heads, atol=1e-12)


def test_fk_preserves_bone_lengths_and_rigid_offsets() -> None:
    q = _random_quats(7, 4, RIG.bone_count)
    pose = forward_kinematics(RIG, q)
    np.testing.assert_allclose(
        np.linalg.norm(pose.tails - pose.heads, axis=-1), np.broadcast_to(RIG.lengths, (4, RIG.bone_count))
    )
    for i, p in enumerate(RIG.parents):
        if p >= 0:
            rest = np.linalg.norm(RIG.heads[i] - RIG.heads[p])
            np.testing.assert_allclose(np.linalg.norm(pose.heads[:, i] - pose.heads[:, p], axis=-1), rest, atol=1e-12)


def test_heads_from_world_without_locations_matches_fk() -> None:
    q = _random_quats(3, 2, RIG.bone_count)
    pose = forward_kinematics(RIG, q)
    np.testing.assert_allclose(heads_from_world(RIG, pose.rotations), pose.heads, atol=1e-12)


@pytest.mark.parametrize("role", ["upperarm_r", "spine_03", "thigh_l", "root"])
def test_a_subtree_posed_over_a_base_gets_the_full_pass_bits(role: str) -> None:
    """The head-first planner's candidates share all but the striking arm: posing only its subtree over the
    shared rest must give what posing everything gives, bit for bit."""
    bones = subtree(RIG, RIG.index(role))
    assert all(is_ancestor(RIG, bones[0], i) for i in bones[1:]) and len(bones) == len(set(bones))
    base_quats, quats = _random_quats(3, 6, RIG.bone_count), _random_quats(4, 6, RIG.bone_count)
    rest = [i for i in range(RIG.bone_count) if i not in bones]
    quats[:, rest] = base_quats[:, rest]  # only the subtree's keys differ from the base's
    locations = np.random.default_rng(5).normal(size=(6, RIG.bone_count, 3))
    full = forward_kinematics(RIG, quats, locations)
    part = forward_kinematics(RIG, quats, locations, base=forward_kinematics(RIG, base_quats, locations), bones=bones)
    for a, b in ((full.rotations, part.rotations), (full.heads, part.heads), (full.tails, part.tails)):
        np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))
    base = local_quats_from_world(RIG, forward_kinematics(RIG, base_quats).rotations)
    again = local_quats_from_world(RIG, full.rotations, base=base, bones=bones)
    np.testing.assert_array_equal(local_quats_from_world(RIG, full.rotations).view(np.uint64), again.view(np.uint64))


def test_rest_matrix_from_axes_points_y_along_bone_and_z_to_hint() -> None:
    m = rest_matrix_from_axes(np.zeros(3), np.array([0.0, 0.0, 2.0]), np.array([0.0, -1.0, 0.3]))
    np.testing.assert_allclose(m[:, 1], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(m[:, 2], [0.0, -1.0, 0.0], atol=1e-12)
    assert np.linalg.det(m) == pytest.approx(1.0)


def test_normalized_never_returns_nan() -> None:
    out = normalized(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 4.0]]))
    np.testing.assert_allclose(out, [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])


def test_continuous_hemisphere_removes_sign_jumps() -> None:
    angles = np.linspace(0.0, 4 * np.pi, 50)  # two full turns: w changes sign along the way
    q = np.stack([np.cos(angles / 2), np.zeros(50), np.zeros(50), np.sin(angles / 2)], axis=1)
    q = np.where(q[:, :1] < 0, -q, q)  # the per-frame w >= 0 choice jumps
    out = continuous_hemisphere(q[:, None, :])[:, 0]
    assert out[0, 0] >= 0
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0)
    same = np.minimum(np.abs(out - q).max(-1), np.abs(out + q).max(-1))
    assert same.max() < 1e-12


def test_is_ancestor() -> None:
    assert is_ancestor(RIG, RIG.index("upperarm_r"), RIG.index("hand_r"))
    assert not is_ancestor(RIG, RIG.index("hand_r"), RIG.index("upperarm_r"))
    assert not is_ancestor(RIG, RIG.index("thigh_l"), RIG.index("hand_r"))


def _fields() -> dict:
    return dict(
        names=RIG.names,
        parents=RIG.parents.copy(),
        heads=RIG.heads.copy(),
        tails=RIG.tails.copy(),
        rest_rotations=RIG.rest_rotations.copy(),
        roles=dict(RIG.roles),
    )


def _with(array: np.ndarray, index: int | tuple[int, ...], value: object) -> np.ndarray:
    """A copy of ``array`` with one entry changed, so that each broken rig below breaks one thing."""
    out = array.copy()
    out[index] = value
    return out


# (the fields that differ from RIG's, what the refusal says)
BROKEN_FIELDS = [
    ({"tails": _with(RIG.tails, 5, RIG.heads[5])}, "zero length"),
    ({"heads": _with(RIG.heads, (2, 1), np.nan)}, "rig.heads must be finite"),
    ({"roles": {r: b for r, b in RIG.roles.items() if r != "hand_r"}}, "missing hand_r"),
    ({"roles": {**RIG.roles, "elbow": "lowerarm_r"}}, "unknown roles"),
    ({"parents": _with(RIG.parents, 3, 10)}, "parent must come before"),
    ({"rest_rotations": _with(RIG.rest_rotations, 4, 2.0 * RIG.rest_rotations[4])}, "rotation matrix"),
    ({"roles": {**RIG.roles, "pelvis": "nope"}}, "does not have"),
]


@pytest.mark.parametrize(("changed", "message"), BROKEN_FIELDS)
def test_validation_errors_name_the_problem(changed: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Rig(**{**_fields(), **changed})


def test_forward_kinematics_names_a_wrong_shape() -> None:
    with pytest.raises(ValueError, match="local_quats must have shape"):
        forward_kinematics(RIG, np.zeros((2, 3, 4)))


def test_rig_from_arrays_reorders_parents_first() -> None:
    order = np.random.default_rng(1).permutation(RIG.bone_count)
    inverse = np.argsort(order)
    parents = [int(inverse[RIG.parents[i]]) if RIG.parents[i] >= 0 else -1 for i in order]
    rig = rig_from_arrays(
        [RIG.names[i] for i in order], parents, RIG.heads[order], RIG.tails[order], RIG.rest_rotations[order], RIG.roles
    )
    for name in RIG.names:
        np.testing.assert_array_equal(rig.heads[rig.index(name)], RIG.heads[RIG.index(name)])
    for i, p in enumerate(rig.parents):
        assert p < i
    with pytest.raises(ValueError, match="cycle"):
        rig_from_arrays(["a", "b"], [1, 0], np.zeros((2, 3)), np.ones((2, 3)), np.stack([np.eye(3)] * 2), {})
