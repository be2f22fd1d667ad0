"""Writing and reading keyframes on Blender 4.2 (``Action.fcurves``) and 4.4+ (layered actions).

Blender 4.4 introduced layered actions (slots, layers, keyframe strips, channelbags) and 5.0 removed
``Action.fcurves``; everything here goes through the one API each version has. Keys are written in
bulk (``keyframe_points.add`` + ``foreach_set``), never one ``keyframe_insert`` at a time.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import bpy
import numpy as np

from ..solvers.rotation_modes import quats_in_mode
from .ownership import mark_baked

LAYERED_ACTIONS = bpy.app.version >= (4, 4, 0)


@dataclass(frozen=True)
class Channel:
    """One F-curve's worth of keys: ``values[k]`` at ``frames[k]``."""

    data_path: str
    index: int
    group: str
    frames: np.ndarray
    values: np.ndarray


def assign_new_action(id_owner, name: str) -> bpy.types.Action:
    """Give ``id_owner`` a brand-new action; a previous one is kept (fake user), never edited."""
    animation = id_owner.animation_data or id_owner.animation_data_create()
    previous = animation.action
    if previous is not None:
        previous.use_fake_user = True
    action = bpy.data.actions.new(name)
    mark_baked(action)
    animation.action = action
    return action


def _ensure_fcurve(action, id_owner, data_path: str, index: int, group: str):
    if LAYERED_ACTIONS:
        return action.fcurve_ensure_for_datablock(id_owner, data_path, index=index, group_name=group)
    fcurve = action.fcurves.find(data_path, index=index)
    return fcurve or action.fcurves.new(data_path, index=index, action_group=group)


def write_channels(action, id_owner, channels: Iterable[Channel]) -> int:
    """Write every channel into ``action`` (already assigned to ``id_owner``); returns the key count."""
    total = 0
    for channel in channels:
        frames = np.asarray(channel.frames, dtype=np.float32)
        values = np.asarray(channel.values, dtype=np.float32)
        fcurve = _ensure_fcurve(action, id_owner, channel.data_path, channel.index, channel.group)
        points = fcurve.keyframe_points
        if len(points):
            points.clear()
        points.add(len(frames))
        points.foreach_set("co", np.column_stack([frames, values]).ravel())
        points.foreach_set("interpolation", np.full(len(frames), 1, dtype=np.int32))  # LINEAR: keys every frame
        fcurve.update()
        total += len(frames)
    return total


def action_fcurves(action, id_owner=None) -> list:
    """All F-curves of ``action`` (for ``id_owner``'s slot where there are several)."""
    if not LAYERED_ACTIONS:
        return list(action.fcurves)
    slot = None
    animation = id_owner.animation_data if id_owner is not None else None
    if animation is not None and animation.action == action:
        slot = animation.action_slot
    curves = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                if slot is None or bag.slot == slot:
                    curves.extend(bag.fcurves)
    return curves


def rotation_path(mode: str) -> str:
    """The pose bone or object property that holds a rotation in ``mode``."""
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")


def pose_bone_channels(
    bone_names: Sequence[str],
    frames: np.ndarray,
    quats: np.ndarray | None = None,
    locations: np.ndarray | None = None,
    modes: Sequence[str] | None = None,
) -> list[Channel]:
    """Channels for pose bones: ``quats`` (F, B, 4) w-first and ``locations`` (F, B, 3) per bone.

    ``modes`` (one per bone, default quaternion) keys each bone in the rotation mode it already has.
    """
    modes = list(modes) if modes is not None else ["QUATERNION"] * len(bone_names)
    rotations: dict[int, np.ndarray] = {}
    if quats is not None:
        for mode in set(modes):
            bones = [b for b, m in enumerate(modes) if m == mode]
            values = quats_in_mode(quats[:, bones], mode)
            rotations.update({b: values[:, k] for k, b in enumerate(bones)})
    channels = []
    for b, name in enumerate(bone_names):
        base = f'pose.bones["{bpy.utils.escape_identifier(name)}"]'
        if b in rotations:
            path = f"{base}.{rotation_path(modes[b])}"
            channels += [Channel(path, i, name, frames, rotations[b][:, i]) for i in range(rotations[b].shape[1])]
        if locations is not None:
            for i in range(3):
                channels.append(Channel(f"{base}.location", i, name, frames, locations[:, b, i]))
    return channels


def object_channels(frames: np.ndarray, locations: np.ndarray, quats: np.ndarray) -> list[Channel]:
    """Channels for an object's own transform: ``locations`` (F, 3) and ``quats`` (F, 4) w-first."""
    group = "Object Transforms"
    return [Channel("location", i, group, frames, locations[:, i]) for i in range(3)] + [
        Channel("rotation_quaternion", i, group, frames, quats[:, i]) for i in range(4)
    ]
