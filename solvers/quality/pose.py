"""Pose quality metrics: what "the strike looks physically sane" means, as numbers with thresholds.

The thesis judged naturalness by eye only (chapter 5); these make the obvious failures measurable:
stretched bones, a hand that misses its mark, joints past their anatomical range (jerky paths: quality.kinematics).
All take the solve-frame rig and a pose from ``rig.forward_kinematics`` (leading frame dimension).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import FORWARD, SIDES, signed_angle
from ..limbs import Limb, limb_from_rig, rotation_angle
from ..rig import Pose, Rig, normalized

# Thresholds, each with why.
BONE_LENGTH_TOLERANCE = 1e-6  # relative: FK is rigid, anything larger is a bug, not an approximation
HAND_TARGET_TOLERANCE = 1e-3  # m: the striking wrist meets its planned impact point within 1 mm
ELBOW_RANGE = (0.0, 150.0)  # degrees of flexion: never hyperextended, never folded flat
KNEE_RANGE = (0.0, 150.0)
HINGE_TOLERANCE = 1e-6  # degrees a hinge may stray outside its range or off its axis (rounding)
SHOULDER_CONE = 165.0  # degrees the upper arm may swing off its rest direction in the clavicle's frame
SPINE_TWIST_MARGIN = 1e-6  # degrees beyond the twist limit (rounding)


def bone_length_error(rig: Rig, pose: Pose) -> float:
    """Largest relative change of a bone's length, or of a head's distance from its parent's head,
    against the rest pose (bones with location keys excluded from the second: they may move)."""
    lengths = np.linalg.norm(pose.tails - pose.heads, axis=-1)
    err = float(np.max(np.abs(lengths - rig.lengths) / rig.lengths)) if lengths.size else 0.0
    return err


def joint_offset_error(rig: Rig, pose: Pose, located: tuple[int, ...] = ()) -> float:
    """Largest relative change of |head − parent head| over bones that carry no location key."""
    worst = 0.0
    for i, p in enumerate(rig.parents):
        if p < 0 or i in located:
            continue
        rest = float(np.linalg.norm(rig.heads[i] - rig.heads[p]))
        if rest < 1e-9:
            continue
        now = np.linalg.norm(pose.heads[..., i, :] - pose.heads[..., p, :], axis=-1)
        worst = max(worst, float(np.max(np.abs(now - rest))) / rest)
    return worst


def hand_target_error(rig: Rig, pose: Pose, side: str, target: np.ndarray, frame: int) -> float:
    """Distance (m) from the wrist (hand bone head) to ``target`` at ``frame``."""
    return float(np.linalg.norm(pose.heads[frame, rig.index(f"hand_{side}")] - np.asarray(target, float)))


@dataclass(frozen=True)
class HingeAngles:
    """A hinge joint per frame: flexion about the posed hinge axis and how far the limb left its plane."""

    flexion: np.ndarray  # degrees, signed: negative would be bending backwards
    off_axis: np.ndarray  # degrees the lower segment leans out of the hinge plane


def hinge_angles(limb: Limb, pose: Pose) -> HingeAngles:
    """Measure a limb's hinge in a pose, about the upper bone's own (posed) hinge axis: in-plane flexion
    (negative = bending backwards) and the change of the lower segment's lean off the hinge plane."""
    root = pose.heads[..., limb.upper, :]
    mid = pose.heads[..., limb.lower, :]
    end = pose.heads[..., limb.end, :]
    y1 = normalized(mid - root)
    y2 = normalized(end - mid)
    axis = np.einsum("...ij,j->...i", pose.rotations[..., limb.upper, :, :], limb.hinge_local)
    along = np.sum(y2 * axis, axis=-1)
    in_plane = y2 - along[..., None] * axis
    flex = np.degrees(np.arctan2(np.sum(np.cross(y1, in_plane) * axis, axis=-1), np.sum(y1 * in_plane, axis=-1)))
    # a pure hinge keeps the lower segment's lean off the hinge plane at its rest value (carrying angle)
    off = np.degrees(np.abs(np.arcsin(np.clip(along, -1.0, 1.0)) - math.asin(limb.carry_sin)))
    return HingeAngles(flexion=flex, off_axis=off)


def elbow_angles(rig: Rig, pose: Pose, side: str, bend_hint: np.ndarray | None = None) -> HingeAngles:
    hint = np.array([0.0, -1.0, 0.0]) if bend_hint is None else bend_hint
    return hinge_angles(limb_from_rig(rig, f"upperarm_{side}", f"lowerarm_{side}", f"hand_{side}", hint), pose)


def knee_angles(rig: Rig, pose: Pose, side: str, bend_hint: np.ndarray | None = None) -> HingeAngles:
    hint = np.array([0.0, 1.0, 0.0]) if bend_hint is None else bend_hint
    return hinge_angles(limb_from_rig(rig, f"thigh_{side}", f"calf_{side}", f"foot_{side}", hint), pose)


def shoulder_cone(rig: Rig, pose: Pose, side: str) -> np.ndarray:
    """Degrees the upper-arm segment swings off its rest direction, seen in the clavicle's frame."""
    ic, iu, il = (rig.index(f"{b}_{side}") for b in ("clavicle", "upperarm", "lowerarm"))
    rest_dir = normalized(rig.rest_rotations[ic].T @ (rig.heads[il] - rig.heads[iu]))
    now = normalized(pose.heads[..., il, :] - pose.heads[..., iu, :])
    local = np.einsum("...ji,...j->...i", pose.rotations[..., ic, :, :], now)
    return np.degrees(np.arccos(np.clip(local @ rest_dir, -1.0, 1.0)))


def spine_twist(rig: Rig, pose: Pose) -> np.ndarray:
    """Degrees the chest (the top torso bone) is turned about +Z against the root, or, on a rig without a
    root bone, against the feet (the mean of their headings). Why the feet: such a rig carries its root
    motion on the pelvis, and against the rest pose a whole-body turn behind read as a 180° twist."""

    def heading(bone: int) -> np.ndarray:
        return pose.rotations[..., bone, :, :] @ (rig.rest_rotations[bone].T @ FORWARD)

    top = max(rig.index(r) for r in ("spine_01", "spine_02", "spine_03") if rig.has_role(r))
    chest_fwd = heading(top)
    if rig.has_role("root"):
        base_fwd = heading(rig.index("root"))
    else:  # the feet are required roles
        base_fwd = heading(rig.index("foot_l")) + heading(rig.index("foot_r"))
    return np.asarray(signed_angle(base_fwd, chest_fwd))


def pose_violations(
    rig: Rig, pose: Pose, twist_limit: float, located: tuple[int, ...] = (), sides: tuple[str, ...] = SIDES
) -> list[str]:
    """Every threshold above that the pose breaks, as readable lines (empty when all is well)."""
    out = []
    e = bone_length_error(rig, pose)
    if e > BONE_LENGTH_TOLERANCE:
        out.append(f"bone length changes by {e:.2e} (relative) > {BONE_LENGTH_TOLERANCE:g}")
    e = joint_offset_error(rig, pose, located)
    if e > BONE_LENGTH_TOLERANCE:
        out.append(f"a joint moves off its parent by {e:.2e} (relative) > {BONE_LENGTH_TOLERANCE:g}")
    for side in sides:
        for name, angles, (lo, hi) in (
            ("elbow", elbow_angles(rig, pose, side), ELBOW_RANGE),
            ("knee", knee_angles(rig, pose, side), KNEE_RANGE),
        ):
            if angles.flexion.min() < lo - HINGE_TOLERANCE or angles.flexion.max() > hi + HINGE_TOLERANCE:
                out.append(
                    f"{name}_{side} flexion {angles.flexion.min():.1f}..{angles.flexion.max():.1f} deg "
                    f"leaves [{lo:g}, {hi:g}]"
                )
            if angles.off_axis.max() > HINGE_TOLERANCE:
                out.append(f"{name}_{side} bends {angles.off_axis.max():.2e} deg off its hinge axis")
        cone = shoulder_cone(rig, pose, side)
        if cone.max() > SHOULDER_CONE:
            out.append(f"shoulder_{side} swings {cone.max():.0f} deg > {SHOULDER_CONE:g}")
    twist = np.abs(spine_twist(rig, pose))
    if twist.max() > twist_limit + SPINE_TWIST_MARGIN:
        out.append(f"spine twists {twist.max():.1f} deg > the limit {twist_limit:g}")
    return out


def bone_turns(rig: Rig, pose: Pose) -> np.ndarray:
    """Degrees (F − 1, B) each bone turns against its parent between consecutive frames (a root bone:
    against the world).

    Measured on the parent-relative rotation Rₚᵀ·R, so a bone carried rigidly by its parent (the whole
    arm while the torso twists) does not count: what is left is what its own joint does in one frame.
    """
    rot = pose.rotations  # (F, B, 3, 3), world
    relative = rot.copy()
    for i, p in enumerate(rig.parents):
        if p >= 0:
            relative[:, i] = np.swapaxes(rot[:, p], -1, -2) @ rot[:, i]
    if len(relative) < 2:
        return np.zeros((0, rig.bone_count))
    step = np.swapaxes(relative[:-1], -1, -2) @ relative[1:]
    return np.degrees(rotation_angle(step))
