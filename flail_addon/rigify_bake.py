"""Keying a strike on a Rigify-generated rig's controls, with the rig's own constraints evaluated.

``solvers.rigify_controls`` says where each control must be (armature space, per frame). Rigify hangs most
controls from MCH bones that its constraints move, so a control's keys cannot be worked out from the matrices
alone: for each frame the controls are pinned there by temporary Copy Transforms constraints, the rig is
evaluated once, and each control's local transform is read against its evaluated parent (what Blender's
"visual keying" does). The constraints and their empties are removed afterwards, and the switches
(arms FK, legs IK) are keyed over the baked range, the values the user had set left as they were.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence

import bpy
import numpy as np
from mathutils import Matrix

from ..solvers.rig import Rig, continuous_hemisphere
from ..solvers.rigify_controls import SWITCHES, Follower, follower_matrices, posed_matrices
from ..solvers.rotation_modes import quats_from_matrices
from ..solvers.strike import Strike
from . import keys

PIN_NAME = "flail_pin"  # the temporary constraints' and empties' name


def control_channels(
    context,
    armature,
    rig: Rig,
    follow: Sequence[Follower],
    strike: Strike,
    frames: np.ndarray,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[keys.Channel], tuple[str, ...]]:
    """The keys that make ``armature`` play ``strike`` through the controls in ``follow`` (and the rig's
    switches), and the bones they key. Worked out before the bake's action is assigned: the depsgraph
    links a pose bone to its F-curves when the action is assigned, so the keys must be there by then."""
    bones = armature.data.bones
    rest = {name: np.array(bones[name].matrix_local) for f in follow for name in (f.control, f.bone)}
    posed = posed_matrices(rig, strike.bone_names, strike.local_quats, strike.local_locations)
    world = np.array(armature.matrix_world) @ follower_matrices(rig, posed, rest, follow)
    switches = [(armature.pose.bones[b], prop, value) for b, prop, value in SWITCHES if b in armature.pose.bones]
    switches = [(bone, prop, value) for bone, prop, value in switches if prop in bone]
    with _action_off(armature):  # what plays under the bake's action: the stored pose and the NLA
        local = _pinned_locals(context, armature, follow, world, switches, progress)
    controls = [f.control for f in follow]
    modes = [armature.pose.bones[c].rotation_mode for c in controls]
    rotations = local[..., :3, :3].reshape(-1, 3, 3)
    quats = continuous_hemisphere(quats_from_matrices(rotations).reshape(*local.shape[:2], 4))
    connected = [bones[c].use_connect for c in controls]
    locations = np.where(np.array(connected)[None, :, None], 0.0, local[..., :3, 3])  # Blender ignores them
    channels = keys.pose_bone_channels(controls, frames, quats, locations, modes=modes)
    ends = frames[[0, -1]]
    for bone, prop, value in switches:
        path = f'pose.bones["{bpy.utils.escape_identifier(bone.name)}"]["{prop}"]'
        channels.append(keys.Channel(path, 0, bone.name, ends, np.full(2, value)))
    return channels, tuple(controls) + tuple(dict.fromkeys(bone.name for bone, _, _ in switches))


@contextlib.contextmanager
def _action_off(armature) -> Iterator[None]:
    """The armature without its action for the block (its slot kept, on Blender 4.4+)."""
    animation = armature.animation_data
    action = animation.action if animation is not None else None
    if action is None:
        yield
        return
    slot = getattr(animation, "action_slot", None)
    animation.action = None
    try:
        yield
    finally:
        animation.action = action
        if slot is not None:
            animation.action_slot = slot


def _pinned_locals(context, armature, follow, world, switches, progress) -> np.ndarray:
    """Each control's local matrix (F, C, 4, 4) when pinned at ``world`` (F, C, 4, 4) with the switches
    set; everything made for it is removed and the switches restored, whatever happens."""
    pose_bones = [armature.pose.bones[f.control] for f in follow]
    saved = [(bone, prop, bone[prop]) for bone, prop, _ in switches]
    empties, pins = [], []
    try:
        for bone, prop, value in switches:
            bone[prop] = type(bone[prop])(value)
        armature.update_tag()  # a custom property set from Python does not re-run the drivers that read it
        for pose_bone in pose_bones:
            empty = bpy.data.objects.new(PIN_NAME, None)
            context.scene.collection.objects.link(empty)
            empties.append(empty)
            pin = pose_bone.constraints.new("COPY_TRANSFORMS")
            pin.name = PIN_NAME
            pin.target = empty
            pins.append((pose_bone, pin))
        out = np.empty(world.shape)
        for f in range(world.shape[0]):
            for c, empty in enumerate(empties):
                empty.matrix_world = Matrix(world[f, c].tolist())
            context.view_layer.update()
            for c, pose_bone in enumerate(pose_bones):
                out[f, c] = armature.convert_space(
                    pose_bone=pose_bone, matrix=pose_bone.matrix, from_space="POSE", to_space="LOCAL"
                )
            if progress is not None:
                progress(f + 1, world.shape[0])
        return out
    finally:
        for pose_bone, pin in pins:
            pose_bone.constraints.remove(pin)
        for empty in empties:
            bpy.data.objects.remove(empty)
        for bone, prop, value in saved:
            bone[prop] = value
        armature.update_tag()
        context.view_layer.update()
