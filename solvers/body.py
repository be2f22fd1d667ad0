"""Collision capsules for the flail's chain: the wielder's own body from its animated pose, and the target.

The chain (``solvers.chain``) must not pass through the fighter who swings it, so every frame of a
strike gets capsules round the torso, the head, both upper and lower arms, thighs and calves, placed by
the posed bones. A part runs between two joints that any rig has in the same place (a bone's head and
its child's head), never along a bone's own axis or tail, which FBX imports set arbitrarily.

Radii come from the rig's proportions, so a child, a giant or an Unreal export in centimetres all get
fitting capsules: the torso and the head scale with the shoulder width, a limb with its own length.
The shares are calibrated on the built-in fighter (``scene.fighter_rig.BoneSpec.body_radius``): with them its
radii come out within 10 % of the hand-set values. ``radii`` overrides any part, by name or kind.

The target is the opponent's vertical capsule (``params.Target``: base on the ground, ``half_height``,
``radius``), flagged ``is_target`` so the chain reports the head's touching it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .chain.spec import Capsules
from .geometry import SIDES, UP
from .params import Target
from .rig import Pose, Rig

# Radius shares, calibrated on the built-in fighter (half shoulder width 0.17 m; see the module docstring).
TORSO_SHARE = 0.85  # of half the shoulder width (fighter: 0.145 m against 0.13-0.15 m for its spine bones)
HEAD_SHARE = 0.59  # of half the shoulder width (fighter: 0.10 m)
LIMB_SHARES: dict[str, float] = {  # of the limb segment's length, joint to joint
    "upperarm": 0.19,  # fighter: 0.29 m long, 0.055 m
    "lowerarm": 0.167,  # 0.27 m, 0.045 m
    "thigh": 0.18,  # 0.42 m, 0.075 m
    "calf": 0.13,  # 0.425 m, 0.055 m
}
# the head's capsule runs from 0.9 r to 1.3 r above the neck joint along the neck: so it spans the
# neck joint - 0.1 r to 2.3 r above it (the fighter's head bone ends 2.4 r up)
HEAD_SPAN = (0.9, 1.3)
KINDS: tuple[str, ...] = ("torso", "head", "upperarm", "lowerarm", "thigh", "calf")
PART_NAMES: tuple[str, ...] = ("torso", "head") + tuple(f"{k}_{s}" for k in KINDS[2:] for s in SIDES)
MAX_RADIUS = 5.0  # m, what chain.Capsules accepts
SUNK = 1000.0  # m: how far a target capsule that has left a run (target_capsule's until) sinks, out of any reach
_LIMB_END = {"upperarm": "lowerarm", "lowerarm": "hand", "thigh": "calf", "calf": "foot"}


class ToWorld(Protocol):
    """Anything that maps points out of the pose's space, e.g. a ``solvers.frame.SolveFrame``."""

    def to_world(self, points: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class BodyPart:
    """One capsule of the body: the joint it starts at, how its end is found, its radius (m)."""

    name: str
    start: str  # role whose bone head the capsule starts at
    end: str  # role whose bone head it ends at ("head": along the neck, see HEAD_SPAN)
    radius: float


def _shoulder_half_width(rig: Rig) -> float:
    a = rig.heads[rig.index("upperarm_l")]
    b = rig.heads[rig.index("upperarm_r")]
    return 0.5 * float(np.linalg.norm(a - b))


def body_parts(rig: Rig, radii: Mapping[str, float] | None = None) -> tuple[BodyPart, ...]:
    """The capsules' definitions for ``rig``: radii from its proportions unless ``radii`` names the part.

    ``radii`` keys are part names (``torso``, ``head``, ``upperarm_l``, …, ``calf_r``) or kinds
    (``upperarm`` for both sides); a part name wins over its kind. Values in metres, 0 to 5.
    """
    given = dict(radii or {})
    for key, value in given.items():
        if key not in PART_NAMES and key not in KINDS:
            raise ValueError(f"radii: unknown body part '{key}'; allowed: {', '.join(PART_NAMES + KINDS[2:])}")
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise ValueError(f"radii['{key}'] must be a number in 0 to {MAX_RADIUS} m; got {value!r}")
        if not (math.isfinite(float(value)) and 0.0 <= float(value) <= MAX_RADIUS):
            raise ValueError(f"radii['{key}'] = {value!r} is out of range; allowed range: 0 to {MAX_RADIUS} m")

    def pick(name: str, kind: str, derived: float) -> float:
        return float(given.get(name, given.get(kind, derived)))

    half = _shoulder_half_width(rig)
    parts = [
        BodyPart("torso", "pelvis", "neck", pick("torso", "torso", TORSO_SHARE * half)),
        BodyPart("head", "head", "head", pick("head", "head", HEAD_SHARE * half)),
    ]
    for kind, share in LIMB_SHARES.items():
        for side in SIDES:
            start, end = f"{kind}_{side}", f"{_LIMB_END[kind]}_{side}"
            length = float(np.linalg.norm(rig.heads[rig.index(end)] - rig.heads[rig.index(start)]))
            name = f"{kind}_{side}"
            parts.append(BodyPart(name, start, end, pick(name, kind, min(share * length, MAX_RADIUS))))
    return tuple(parts)


def body_capsules(
    rig: Rig,
    pose: Pose,
    radii: Mapping[str, float] | None = None,
    to_world: ToWorld | None = None,
) -> Capsules:
    """The wielder's capsules per frame, (F, K, 3), from ``pose`` (heads (F, B, 3) of ``rig``'s bones).

    ``to_world`` (anything with ``to_world(points)``, e.g. a ``SolveFrame``) maps them out of the
    pose's space; without it they stay in it. None are targets.
    """
    heads = np.asarray(pose.heads, dtype=float)
    if heads.ndim != 3 or heads.shape[1:] != (rig.bone_count, 3):
        raise ValueError(f"pose.heads must have shape (F, {rig.bone_count}, 3); got {heads.shape}")
    parts = body_parts(rig, radii)
    a = np.empty((heads.shape[0], len(parts), 3))
    b = np.empty_like(a)
    for k, part in enumerate(parts):
        start = heads[:, rig.index(part.start)]
        if part.name == "head":
            # the head continues the neck: neck joint -> head joint, so a bone's own roll or tail never matters
            neck = start - heads[:, rig.index("neck")]
            length = np.linalg.norm(neck, axis=-1, keepdims=True)
            u = np.where(length > 1e-9, neck / np.maximum(length, 1e-12), UP)
            a[:, k] = start + HEAD_SPAN[0] * part.radius * u
            b[:, k] = start + HEAD_SPAN[1] * part.radius * u
        else:
            a[:, k] = start
            b[:, k] = heads[:, rig.index(part.end)]
    if to_world is not None:
        a, b = to_world.to_world(a), to_world.to_world(b)
    return Capsules(a=a, b=b, radius=np.array([p.radius for p in parts]), is_target=np.zeros(len(parts), bool))


def target_segment(target: Target) -> tuple[np.ndarray, np.ndarray, float]:
    """The target's capsule as a segment and radius (world): it stands on ``position`` and is
    2·``half_height`` tall; a radius above the half height is cut to it (Unreal's rule), so the capsule
    never reaches below its base."""
    if not isinstance(target, Target):
        raise ValueError(f"target must be a solvers.params.Target; got {type(target).__name__}")
    base = np.asarray(target.position, dtype=float)
    r = min(float(target.radius), float(target.half_height))
    return base + r * UP, base + (2.0 * target.half_height - r) * UP, r


def target_capsule(target: Target, frames: int, until: int | None = None) -> Capsules:
    """The target's capsule held still over ``frames`` frames, flagged as a target. With ``until`` (0 to
    ``frames``) it stands only through frame ``until`` − 1 and then sinks ``SUNK`` metres: the chain meets a
    capsule where each substep puts it, and the first substep after that frame already puts it metres down,
    out of reach, so its going moves nothing (and never drags a link with it)."""
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 1:
        raise ValueError(f"frames must be a whole number >= 1; got {frames!r}")
    if until is not None and (
        isinstance(until, bool) or not isinstance(until, int | np.integer) or not 0 <= until <= frames
    ):
        raise ValueError(f"until must be a whole number in 0 to {frames} or None; got {until!r}")
    a, b, r = target_segment(target)
    shape = (int(frames), 1, 3)
    a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
    if until is not None and until < frames:
        a, b = a.copy(), b.copy()
        a[until:, :, 2] -= SUNK
        b[until:, :, 2] -= SUNK
    return Capsules(a=a, b=b, radius=np.array([r]), is_target=np.array([True]))


def join_capsules(*capsules: Capsules) -> Capsules:
    """Capsules side by side (same frames; per-character arrays broadcast against shared ones)."""
    if not capsules or not all(isinstance(c, Capsules) for c in capsules):
        raise ValueError("join_capsules needs one or more Capsules")
    frames = {c.frame_count for c in capsules}
    if len(frames) != 1:
        raise ValueError(f"capsules must all have the same frame count; got {sorted(frames)}")
    lead = np.broadcast_shapes(*(c.a.shape[:-3] for c in capsules))

    def grow(x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(x, lead + x.shape[-3:])

    return Capsules(
        a=np.concatenate([grow(c.a) for c in capsules], axis=-2),
        b=np.concatenate([grow(c.b) for c in capsules], axis=-2),
        radius=np.concatenate([c.radius for c in capsules]),
        is_target=np.concatenate([c.is_target for c in capsules]),
    )
