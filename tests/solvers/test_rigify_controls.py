"""Baking onto a Rigify-generated rig's controls (issue 15), solver side: the rig of the role bones alone
strikes as the rig does, the controls are found only on such a rig, and each control keeps its rest
offset to the bone it follows at every frame."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.params import StrikeParams, Target
from solvers.rig import ROLE_PARENTS, Rig
from solvers.rigify_controls import (
    Follower,
    follower_matrices,
    followers,
    posed_matrices,
    role_tree_rig,
)
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import check_rig
from tests.solvers.test_rest_poses import largest_gap, world_paths

FIGHTER = fighter_rig()


def hung_from_mechanism(rig: Rig) -> Rig:
    """``rig`` with every bone but the first hung from one extra bone at the origin (as Rigify hangs its ORG
    bones from MCH and control bones): the role bones keep their rest, their hierarchy is gone."""
    names = ("MCH-hub", *rig.names)
    parents = np.array([-1, *[0] * rig.bone_count])
    heads = np.vstack([[0.0, 0.0, 0.0], rig.heads])
    tails = np.vstack([[0.0, 0.1, 0.0], rig.tails])
    rest = np.concatenate([np.eye(3)[None], rig.rest_rotations])
    return Rig(names, parents, heads, tails, rest, rig.roles)


def test_the_role_tree_hangs_the_role_bones_as_the_roles_hang():
    scrambled = hung_from_mechanism(FIGHTER)
    with pytest.raises(ValueError, match="must hang below"):
        check_rig(scrambled)
    tree = role_tree_rig(scrambled)
    check_rig(tree)
    assert set(tree.names) == set(FIGHTER.roles.values())
    by_bone = {bone: role for role, bone in tree.roles.items()}
    for i, name in enumerate(tree.names):
        role = by_bone[name]
        parent = int(tree.parents[i])
        expected = next((p for p in ROLE_PARENTS[role] if p in tree.roles), None)
        assert (by_bone[tree.names[parent]] if parent >= 0 else None) == expected
        j = FIGHTER.index(name)
        assert np.array_equal(tree.heads[i], FIGHTER.heads[j])
        assert np.array_equal(tree.rest_rotations[i], FIGHTER.rest_rotations[j])


@pytest.mark.parametrize("kind, position", [("side_swing", (0.3, -1.5, 0.0)), ("overhead", (1.2, -0.6, 0.0))])
def test_a_strike_on_the_role_tree_is_the_strike_on_the_rig(kind, position):
    """The role bones of the fighter hung from a mechanism bone strike as the fighter does (1 µm)."""
    target = Target(position=position)
    params = StrikeParams(strike_type=kind)
    on_fighter = world_paths(FIGHTER, np.eye(4), target, params)
    on_tree = world_paths(role_tree_rig(hung_from_mechanism(FIGHTER)), np.eye(4), target, params)
    assert largest_gap(on_fighter, on_tree) < 1e-6


RIGIFY_ROLES = {
    "pelvis": "ORG-spine",
    "spine_01": "ORG-spine.001",
    "spine_02": "ORG-spine.002",
    "spine_03": "ORG-spine.003",
    "neck": "ORG-spine.004",
    "head": "ORG-spine.006",
    **{
        f"{part}_{side}": f"ORG-{bone}.{side.upper()}"
        for side in "lr"
        for part, bone in (
            ("clavicle", "shoulder"),
            ("upperarm", "upper_arm"),
            ("lowerarm", "forearm"),
            ("hand", "hand"),
            ("thigh", "thigh"),
            ("calf", "shin"),
            ("foot", "foot"),
            ("ball", "toe"),
        )
    },
}
CONTROLS = ("torso", "hips", "chest", "upper_arm_fk.L", "upper_arm_fk.R", "hand_fk.R", "foot_ik.L", "foot_ik.R")


def test_the_controls_are_found_only_on_a_generated_rig_that_has_them():
    bones = [*RIGIFY_ROLES.values(), *CONTROLS, "MCH-spine"]
    found = followers(RIGIFY_ROLES, bones)
    assert Follower("upper_arm_fk.R", "ORG-upper_arm.R") in found
    assert Follower("torso", "ORG-spine") in found and Follower("chest", "ORG-spine.003") in found
    assert {f.control for f in found} == set(CONTROLS)  # only the controls the rig has
    assert followers(RIGIFY_ROLES, [b for b in bones if b != "torso"]) == ()  # no torso: not bakeable so
    metarig = {role: bone.removeprefix("ORG-") for role, bone in RIGIFY_ROLES.items()}
    assert followers(metarig, [*metarig.values(), *CONTROLS]) == ()  # the metarig's own bones are keyed


quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)


@settings(max_examples=30, deadline=None)
@given(
    quats=st.lists(quaternions, min_size=3, max_size=3), shift=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)
)
def test_a_control_keeps_its_rest_offset_to_the_bone_it_follows(quats, shift):
    """Whatever the pose, inv(pose of the bone) @ pose of the control is their rest offset; at rest each
    control is at its own rest."""
    rig = FIGHTER
    names = ("pelvis", "upperarm_r", "hand_r")
    q = np.array(quats) / np.linalg.norm(quats, axis=1, keepdims=True)
    locations = np.zeros((1, 3, 3))
    locations[0, 0] = shift
    posed = posed_matrices(rig, names, q[None], locations)
    rest = {name: np.eye(4) for name in rig.names}
    for i, name in enumerate(rig.names):
        rest[name][:3, :3], rest[name][:3, 3] = rig.rest_rotations[i], rig.heads[i]
    turn = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    rest["ctrl"] = rest["hand_r"].copy()
    rest["ctrl"][:3, :3] = turn @ rest["ctrl"][:3, :3]
    rest["ctrl"][:3, 3] += [0.05, -0.1, 0.2]
    follow = [Follower("ctrl", "hand_r"), Follower("pelvis", "pelvis")]
    moved = follower_matrices(rig, posed, rest, follow)
    offset = np.linalg.solve(rest["hand_r"], rest["ctrl"])
    assert np.allclose(np.linalg.solve(posed[0, rig.index("hand_r")], moved[0, 0]), offset, atol=1e-9)
    assert np.allclose(moved[0, 1], posed[0, rig.index("pelvis")], atol=1e-12)
    still = posed_matrices(rig, (), np.zeros((1, 0, 4)), np.zeros((1, 0, 3)))
    assert np.allclose(follower_matrices(rig, still, rest, follow)[0, 0], rest["ctrl"], atol=1e-12)
