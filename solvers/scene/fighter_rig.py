"""The built-in fighter: a Mannequin-like rest pose, as data.

The Blender side builds its armature from :func:`fighter_bones`; the solver tests use :func:`fighter_rig`
without Blender. The fighter stands at the origin on the ground, faces −Y (Blender's front view, as
Rigify's metarig does) and has its left side on +X. Every hinge bone (upper arm, forearm, thigh, calf)
has its local +Z toward the side it bends to, so a positive rotation about local X is flexion for
elbows and knees on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import UP as _UP
from ..rig import Rig, rest_matrix_from_axes
from .meshes import MeshData, capsule, sphere

FIGHTER_HEIGHT = 1.8  # metres, top of the head
HEIGHT_RANGE = (1.0, 2.5)  # metres: the built-in fighter's proportions hold from a child to a giant
FRONT = (0.0, -1.0, 0.0)
BACK = (0.0, 1.0, 0.0)
UP = tuple(float(v) for v in _UP)  # as data: each bone's local Z faces it (the solve frame's up)


@dataclass(frozen=True)
class BoneSpec:
    """One bone of the built-in fighter: rest head and tail (m) and the direction its local Z faces."""

    name: str
    parent: str | None
    head: tuple[float, float, float]
    tail: tuple[float, float, float]
    z_hint: tuple[float, float, float]
    body_radius: float  # radius of the body part around this bone (m); 0 for no body part


def _arm(side: str, sign: float) -> list[BoneSpec]:
    """An arm in a relaxed A-pose, 40° below horizontal; ``sign`` is +1 for the left side (+X)."""
    down = np.radians(40.0)
    direction = np.array([sign * np.cos(down), 0.0, -np.sin(down)])
    shoulder = np.array([sign * 0.17, 0.02, 1.43])
    elbow = shoulder + 0.29 * direction
    wrist = elbow + 0.27 * direction
    hand_end = wrist + 0.12 * direction
    grip = wrist + 0.07 * direction

    def t(v: np.ndarray) -> tuple[float, float, float]:
        return (float(v[0]), float(v[1]), float(v[2]))

    bones = [
        BoneSpec(f"clavicle_{side}", "spine_03", (sign * 0.03, 0.0, 1.41), t(shoulder), UP, 0.0),
        BoneSpec(f"upperarm_{side}", f"clavicle_{side}", t(shoulder), t(elbow), FRONT, 0.055),
        BoneSpec(f"lowerarm_{side}", f"upperarm_{side}", t(elbow), t(wrist), FRONT, 0.045),
        BoneSpec(f"hand_{side}", f"lowerarm_{side}", t(wrist), t(hand_end), FRONT, 0.04),
    ]
    # The weapon socket sits in the fist; its +Y is the handle's axis, pointing forward in the rest pose.
    bones.append(BoneSpec(f"weapon_{side}", f"hand_{side}", t(grip), t(grip + np.array(FRONT) * 0.1), UP, 0.0))
    return bones


def _leg(side: str, sign: float) -> list[BoneSpec]:
    x = sign * 0.095
    return [
        BoneSpec(f"thigh_{side}", "pelvis", (x, 0.0, 0.93), (x, 0.0, 0.51), BACK, 0.075),
        BoneSpec(f"calf_{side}", f"thigh_{side}", (x, 0.0, 0.51), (x, 0.0, 0.085), BACK, 0.055),
        BoneSpec(f"foot_{side}", f"calf_{side}", (x, 0.0, 0.085), (x, -0.13, 0.025), UP, 0.04),
        BoneSpec(f"ball_{side}", f"foot_{side}", (x, -0.13, 0.025), (x, -0.21, 0.025), UP, 0.0),
    ]


def fighter_bones(height: float = FIGHTER_HEIGHT) -> list[BoneSpec]:
    """The fighter's bones, parents first, scaled so the top of the head is at ``height`` metres."""
    low, high = HEIGHT_RANGE
    if not (np.isfinite(height) and low <= height <= high):
        raise ValueError(f"height = {height} is out of range; allowed range: {low} to {high} m")
    bones = [
        BoneSpec("root", None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.2), FRONT, 0.0),
        BoneSpec("pelvis", "root", (0.0, 0.0, 0.95), (0.0, 0.0, 1.05), FRONT, 0.14),
        BoneSpec("spine_01", "pelvis", (0.0, 0.0, 1.05), (0.0, 0.0, 1.18), FRONT, 0.13),
        BoneSpec("spine_02", "spine_01", (0.0, 0.0, 1.18), (0.0, 0.0, 1.31), FRONT, 0.14),
        BoneSpec("spine_03", "spine_02", (0.0, 0.0, 1.31), (0.0, 0.0, 1.45), FRONT, 0.15),
        BoneSpec("neck_01", "spine_03", (0.0, 0.0, 1.45), (0.0, 0.0, 1.56), FRONT, 0.05),
        BoneSpec("head", "neck_01", (0.0, 0.0, 1.56), (0.0, 0.0, 1.80), FRONT, 0.1),
        *_arm("l", 1.0),
        *_arm("r", -1.0),
        *_leg("l", 1.0),
        *_leg("r", -1.0),
    ]
    s = height / FIGHTER_HEIGHT

    def scaled(v: tuple[float, float, float]) -> tuple[float, float, float]:
        return (v[0] * s, v[1] * s, v[2] * s)

    return [BoneSpec(b.name, b.parent, scaled(b.head), scaled(b.tail), b.z_hint, b.body_radius * s) for b in bones]


FIGHTER_ROLES: dict[str, str] = {
    "root": "root",
    "pelvis": "pelvis",
    "spine_01": "spine_01",
    "spine_02": "spine_02",
    "spine_03": "spine_03",
    "neck": "neck_01",
    "head": "head",
    **{
        f"{part}_{side}": f"{part}_{side}"
        for side in ("l", "r")
        for part in ("clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot", "ball", "weapon")
    },
}


def fighter_rig(height: float = FIGHTER_HEIGHT) -> Rig:
    """The built-in fighter as a :class:`Rig`, with its UE Mannequin role map."""
    bones = fighter_bones(height)
    names = [b.name for b in bones]
    heads = np.array([b.head for b in bones])
    tails = np.array([b.tail for b in bones])
    hints = np.array([b.z_hint for b in bones])
    return Rig(
        names=tuple(names),
        parents=np.array([names.index(b.parent) if b.parent else -1 for b in bones]),
        heads=heads,
        tails=tails,
        rest_rotations=rest_matrix_from_axes(heads, tails, hints),
        roles=FIGHTER_ROLES,
    )


def fighter_body(height: float = FIGHTER_HEIGHT) -> tuple[MeshData, list[tuple[str, int, int]]]:
    """The built-in fighter's body: one mesh of capsules (a ball for the head), and for each bone the
    range of vertices that follow it (bone, first, stop). Crude, but it reads the pose in a render."""
    body = MeshData(np.zeros((0, 3)), [])
    owners: list[tuple[str, int, int]] = []
    for spec in fighter_bones(height):
        if spec.body_radius <= 0:
            continue
        part = capsule(np.array(spec.head), np.array(spec.tail), spec.body_radius)
        if spec.name == "head":
            centre = (np.array(spec.head) + np.array(spec.tail)) / 2 + [0, 0, 0.02]
            part = sphere(centre, spec.body_radius * 1.05)
        start = len(body.vertices)
        body = body.merged(part)
        owners.append((spec.name, start, len(body.vertices)))
    return body, owners
