"""Baking onto a Rigify-generated rig's controls: which control follows which role, and where it goes.

Rigify's ORG bones keep the metarig's rest but hang from MCH and control bones, so the strike cannot be keyed
on them. Instead the solver poses a rig of the role bones alone, hung as the roles hang
(:data:`solvers.rig.ROLE_PARENTS`), and every control an animator edits follows the ORG bone of its role,
keeping the offset the two have at rest. The Blender side (``flail_addon/rigify_bake.py``) turns these
armature-space matrices into keys with the rig's own constraints evaluated.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .rig import REQUIRED_ROLES, ROLE_PARENTS, Rig, forward_kinematics, identity_quats

ORG_PREFIX = "ORG-"

# role → the controls that follow its ORG bone ({S}: L or R). The arms are baked FK, the legs IK with the
# FK controls set too, so that either switch position plays the strike. Heel, roll and tweak controls stay.
_CONTROLS_BY_ROLE: dict[str, tuple[str, ...]] = {
    "root": ("root",),  # Rigify's root is a control itself: it follows itself
    "pelvis": ("torso", "hips", "spine_fk"),
    "spine_01": ("spine_fk.001",),
    "spine_02": ("spine_fk.002",),
    "spine_03": ("chest", "spine_fk.003"),
    "neck": ("neck",),
    "head": ("head",),
    "clavicle": ("shoulder.{S}",),
    "upperarm": ("upper_arm_fk.{S}",),
    "lowerarm": ("forearm_fk.{S}",),
    "hand": ("hand_fk.{S}",),
    "thigh": ("thigh_fk.{S}", "thigh_ik_target.{S}"),  # thigh_ik_target: the knee's pole, carried with the thigh
    "calf": ("shin_fk.{S}",),
    "foot": ("foot_fk.{S}", "foot_ik.{S}"),
    "ball": ("toe_fk.{S}", "toe_ik.{S}"),
}
_SIDE_LETTERS = {"l": "L", "r": "R"}

# The rig's switches (bone, property, value) for the baked range: arms FK, legs IK with the pole control used.
SWITCHES: tuple[tuple[str, str, float], ...] = tuple(
    switch
    for letter in ("L", "R")
    for switch in (
        (f"upper_arm_parent.{letter}", "IK_FK", 1.0),
        (f"thigh_parent.{letter}", "IK_FK", 0.0),
        (f"thigh_parent.{letter}", "pole_vector", 1.0),
    )
)


@dataclass(frozen=True)
class Follower:
    """A control and the ORG bone (of a role) it follows."""

    control: str
    bone: str


def _controls_of_role(role: str) -> tuple[str, ...]:
    part, _, side = role.rpartition("_")
    if side in _SIDE_LETTERS and part in _CONTROLS_BY_ROLE:
        return tuple(c.format(S=_SIDE_LETTERS[side]) for c in _CONTROLS_BY_ROLE[part])
    return _CONTROLS_BY_ROLE.get(role, ())


def followers(roles: Mapping[str, str], bone_names: Iterable[str]) -> tuple[Follower, ...]:
    """The controls to bake when ``roles`` name a Rigify-generated rig's ORG bones and the rig has the
    arm, torso and leg controls; () for any other rig (its role bones are keyed as they are)."""
    names = set(bone_names)
    if not all(roles.get(role, "").startswith(ORG_PREFIX) for role in REQUIRED_ROLES):
        return ()
    found = tuple(Follower(c, bone) for role, bone in roles.items() for c in _controls_of_role(role) if c in names)
    needed = {"torso", "upper_arm_fk.L", "upper_arm_fk.R", "foot_ik.L", "foot_ik.R"}
    return found if needed <= {f.control for f in found} else ()


def role_tree_rig(rig: Rig) -> Rig:
    """The role bones of ``rig`` alone, each hung from the nearest role above it in
    :data:`ROLE_PARENTS`, with the same rest pose (armature space)."""
    bone_of = dict(rig.roles)
    order = [role for role in ROLE_PARENTS if role in bone_of]  # parents are listed before children
    index = {role: k for k, role in enumerate(order)}
    parents = []
    for role in order:
        above = next((p for p in ROLE_PARENTS[role] if p in index), None)
        parents.append(index[above] if above is not None else -1)
    bones = [rig.index(role) for role in order]
    return Rig(
        names=tuple(bone_of[role] for role in order),
        parents=np.array(parents),
        heads=rig.heads[bones],
        tails=rig.tails[bones],
        rest_rotations=rig.rest_rotations[bones],
        roles=bone_of,
    )


def posed_matrices(
    rig: Rig, bone_names: Sequence[str], local_quats: np.ndarray, local_locations: np.ndarray
) -> np.ndarray:
    """Armature-space 4×4 matrices (F, B, 4, 4) of every bone of ``rig`` under the keys of ``bone_names``
    (local quats (F, K, 4) w-first, locations (F, K, 3)); unkeyed bones stay at rest against their parents."""
    frames = local_quats.shape[0]
    quats = identity_quats(frames, bones=rig.bone_count)
    locations = np.zeros((frames, rig.bone_count, 3))
    for k, name in enumerate(bone_names):
        quats[:, rig.index(name)] = local_quats[:, k]
        locations[:, rig.index(name)] = local_locations[:, k]
    pose = forward_kinematics(rig, quats, locations)
    matrices = np.zeros((frames, rig.bone_count, 4, 4))
    matrices[..., :3, :3] = pose.rotations
    matrices[..., :3, 3] = pose.heads
    matrices[..., 3, 3] = 1.0
    return matrices


def follower_matrices(
    rig: Rig,
    posed: np.ndarray,
    rest: Mapping[str, np.ndarray],
    follow: Sequence[Follower],
) -> np.ndarray:
    """Where each control goes, armature space (F, C, 4, 4): the pose of its ORG bone times the rest offset
    between the two, ``inv(rest[bone]) @ rest[control]`` (``rest``: armature-space 4×4 rest matrices)."""
    out = np.empty((posed.shape[0], len(follow), 4, 4))
    for c, f in enumerate(follow):
        offset = np.linalg.solve(rest[f.bone], rest[f.control])
        out[:, c] = posed[:, rig.index(f.bone)] @ offset
    return out
