"""Getting baked strikes into game engines: the flail as bones of the fighter's skeleton, and the
settings Blender's own glTF and FBX exporters need so that Unreal, Unity and Godot import them.

Why the flail becomes bones. In the .blend the solver keys each link and the head as an object of its
own. Engines play *skeletal* clips: Unreal's animation sequences carry bones only, Unity and Godot play
one clip per skeleton; and Blender's FBX exporter writes one take per NLA strip *per object*, so keyed
link objects would land in takes of their own, apart from the body's. So for export the flail's links
and head get bones in the fighter's armature (a chain hanging from the weapon socket, the way an
engine's chain physics wants it), their motion is baked onto those bones by Blender's own constraint
evaluation, and the link and head meshes are skinned rigidly to them. Each strike is then one action on
one skeleton: one glTF animation and one FBX take, named after the strike, with the flail in it.

This works on the scene in memory; the command-line scripts export from a freshly opened copy of the
saved .blend and never save it again, so the .blend keeps the add-on's own layout.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from ..solvers.scene import meshes
from . import keys
from .ownership import (
    flail_parts,
    is_strike,
    strike_armatures,  # noqa: F401  (the export scripts find the fighters to export here)
    strike_tracks,
)
from .properties import weapon_from

FLAIL_BONE_PREFIX = "flail_"

# Godot, Unity and Unreal read glTF as it is: +Y up, metres. Each NLA track (= strike) becomes one glTF
# animation named after the track, with the tracks of the same name on other objects merged into it.
GLTF_SETTINGS = {
    "export_format": "GLB",
    "use_selection": True,
    "export_apply": False,  # keep the Armature modifiers: the meshes stay skinned
    "export_yup": True,
    "export_skins": True,
    "export_def_bones": False,
    "export_rest_position_armature": True,
    "export_reset_pose_bones": True,
    "export_animations": True,
    "export_animation_mode": "NLA_TRACKS",
    "export_merge_animation": "NLA_TRACK",  # Blender 4.5+; 4.2 always merges tracks by name
    "export_anim_slide_to_zero": True,  # every strike starts at t = 0 in the engine
    "export_force_sampling": True,
    "export_frame_step": 1,
    "export_optimize_animation_size": False,  # a key per frame, as baked
    "export_bake_animation": False,
    "export_current_frame": False,
    "export_cameras": False,
    "export_lights": False,
    "export_extras": False,
}

# Unreal and Unity: metres in Blender, the 1 m = 100 cm conversion written as the FBX unit scale (so the
# armature keeps scale 1 in Unity and comes in at true size in Unreal); Blender's −Z forward, +Y up,
# which both importers convert to their own axes; no leaf bones; every non-muted NLA strip one take.
FBX_SETTINGS = {
    "use_selection": True,
    "object_types": {"ARMATURE", "MESH"},
    "global_scale": 1.0,
    "apply_unit_scale": True,
    "apply_scale_options": "FBX_SCALE_UNITS",
    "axis_forward": "-Z",
    "axis_up": "Y",
    "use_space_transform": True,
    "bake_space_transform": False,
    "use_mesh_modifiers": True,
    "mesh_smooth_type": "FACE",  # Unreal warns about missing smoothing groups otherwise
    "add_leaf_bones": False,
    "primary_bone_axis": "Y",
    "secondary_bone_axis": "X",
    "use_armature_deform_only": True,
    "armature_nodetype": "NULL",
    "bake_anim": True,
    "bake_anim_use_all_bones": True,
    "bake_anim_use_nla_strips": True,
    "bake_anim_use_all_actions": False,
    "bake_anim_force_startend_keying": True,
    "bake_anim_step": 1.0,
    "bake_anim_simplify_factor": 0.0,  # exact: a key per frame
    "path_mode": "AUTO",
    "embed_textures": False,
}


def operator_settings(operator, wanted: dict) -> dict:
    """The settings this Blender's exporter knows (4.2 lacks some of 5.0's); the rest are dropped."""
    known = operator.get_rna_type().properties.keys()
    return {name: value for name, value in wanted.items() if name in known}


def gltf_settings() -> dict:
    return operator_settings(bpy.ops.export_scene.gltf, GLTF_SETTINGS)


def fbx_settings() -> dict:
    return operator_settings(bpy.ops.export_scene.fbx, FBX_SETTINGS)


def _flail_owners(armature) -> list:
    parts = flail_parts(armature)
    return parts["link"] + parts["head"]


def keep_strikes(armature, names: set[str]) -> None:
    """Drop every strike track but ``names`` from the fighter and its flail (for one file per strike)."""
    for obj in [armature, *_flail_owners(armature)]:
        animation = obj.animation_data
        if animation is None:
            continue
        for track in list(animation.nla_tracks):
            if track.name not in names:
                animation.nla_tracks.remove(track)


def export_objects(armature) -> list:
    """What goes into the file for one fighter: its armature and every mesh that hangs on it."""
    return [armature, *(o for o in armature.children_recursive if o.type == "MESH")]


def select_only(context, objects) -> None:
    for obj in context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.hide_set(False)
        obj.select_set(True)
    if objects:
        context.view_layer.objects.active = objects[0]


def _socket_name(armature, parts: dict) -> str:
    handle = parts["handle"][0] if parts["handle"] else None
    if handle is not None and handle.parent == armature and handle.parent_type == "BONE" and handle.parent_bone:
        return handle.parent_bone
    bones = armature.data.bones
    name = next((n for n in ("weapon_r", "hand_r") if n in bones), None)
    if name is None:
        raise ValueError(f"'{armature.name}' has no weapon socket bone to hang the flail's bones from")
    return name


def _add_flail_bones(context, armature, socket: str, links: list, weapon) -> list[str]:
    """Edit-mode bones for the links (a chain from the socket) and the head, resting as the flail is
    built: hanging from the handle's tip in the armature's rest pose."""
    bone = armature.data.bones[socket]
    layout = meshes.flail_rest_layout(
        np.array(bone.head_local),
        np.array(bone.matrix_local.to_3x3()),
        weapon.handle_length,
        weapon.chain_length,
        len(links),
    )
    seg = weapon.chain_length / len(links)
    rests = [
        (f"{FLAIL_BONE_PREFIX}link_{i:02d}", Matrix.Translation(c.tolist()) @ Matrix(r.tolist()).to_4x4(), seg)
        for i, (c, r) in enumerate(zip(layout.link_centres, layout.link_rotations, strict=True))
    ]
    rests.append((f"{FLAIL_BONE_PREFIX}head", Matrix.Translation(layout.head_centre.tolist()), 2 * weapon.head_radius))
    view_layer = context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = armature
    armature.hide_set(False)  # edit mode needs the armature visible
    bpy.ops.object.mode_set(mode="EDIT")
    edit_bones = armature.data.edit_bones
    parent = edit_bones[socket]
    for name, rest, length in rests:
        eb = edit_bones.new(name)
        eb.head = (0.0, 0.0, 0.0)
        eb.tail = (0.0, length, 0.0)
        eb.matrix = rest
        eb.parent = parent
        eb.use_connect = False
        eb.use_deform = True
        parent = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = previous
    return [name for name, _, _ in rests]


def solo_track(owners: list, track_name: str | None) -> list:
    """Play only the track ``track_name`` of ``owners`` (muting the others, taking off their active
    actions); with None, play only the active actions. Returns what :func:`unsolo` puts back."""
    saved = []
    for obj in owners:
        animation = obj.animation_data
        if animation is None:
            continue
        saved.append((animation, animation.action, [(t, t.mute) for t in animation.nla_tracks]))
        if track_name is not None:
            animation.action = None
        for track in animation.nla_tracks:
            track.mute = track.name != track_name
    return saved


def unsolo(saved: list) -> None:
    for animation, action, mutes in saved:
        for track, mute in mutes:
            track.mute = mute
        animation.action = action


def _sample_bones(context, armature, bone_names: list[str], frames: range) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's local location (F, B, 3) and rotation (F, B, 4, w first) per frame, as Blender
    evaluates them (with the constraints that copy the flail objects)."""
    scene = context.scene
    bones = [armature.pose.bones[n] for n in bone_names]
    locations = np.zeros((len(frames), len(bones), 3))
    quats = np.zeros((len(frames), len(bones), 4))
    previous = [None] * len(bones)
    for f, frame in enumerate(frames):
        scene.frame_set(frame)
        for b, pose_bone in enumerate(bones):
            local = armature.convert_space(
                pose_bone=pose_bone, matrix=pose_bone.matrix, from_space="POSE", to_space="LOCAL"
            )
            # Reading the scene: Blender's own float32 rotation of its matrix (solvers.rotation_modes'
            # quats_from_matrices + continuous_hemisphere would move these keys by up to 4e-6).
            quat = local.to_quaternion()
            if previous[b] is not None:
                quat.make_compatible(previous[b])
            previous[b] = quat
            locations[f, b] = local.to_translation()
            quats[f, b] = quat
    return locations, quats


def _key_into(action, armature, channels) -> None:
    """Write channels into ``action`` (an NLA strip's), which must be assigned while keys go in."""
    animation = armature.animation_data
    previous = animation.action
    animation.action = action
    try:
        keys.write_channels(action, armature, channels)
    finally:
        animation.action = previous


def _skin_rigidly(obj, armature, bone_name: str) -> None:
    """Make ``obj`` a mesh skinned with weight 1 to one bone, resting where that bone rests."""
    if obj.data.users > 1:
        obj.data = obj.data.copy()  # links share a mesh; each gets its own joint in the file
    obj.animation_data_clear()
    obj.parent = armature
    obj.parent_type = "OBJECT"
    obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.rotation_mode = "QUATERNION"
    obj.matrix_basis = armature.data.bones[bone_name].matrix_local
    obj.vertex_groups.clear()
    group = obj.vertex_groups.new(name=bone_name)
    group.add(list(range(len(obj.data.vertices))), 1.0, "REPLACE")
    for modifier in [m for m in obj.modifiers if m.type == "ARMATURE"]:
        obj.modifiers.remove(modifier)
    obj.modifiers.new("Armature", "ARMATURE").object = armature


def _skin_handle(context, armature, handle, socket: str) -> None:
    """The handle rides the socket bone: skin it to that bone at its rest-pose placement."""
    armature.data.pose_position = "REST"
    context.view_layer.update()
    rest = handle.matrix_world.copy()
    armature.data.pose_position = "POSE"
    handle.parent = armature
    handle.parent_type = "OBJECT"
    handle.matrix_parent_inverse = Matrix.Identity(4)
    handle.matrix_world = rest
    handle.vertex_groups.clear()
    group = handle.vertex_groups.new(name=socket)
    group.add(list(range(len(handle.data.vertices))), 1.0, "REPLACE")
    handle.modifiers.new("Armature", "ARMATURE").object = armature
    context.view_layer.update()


def bake_flail_to_bones(context, armature) -> list[str]:
    """Give the fighter's flail bones, bake every strike's flail motion onto them and skin the flail's
    meshes to them; returns the new bones' names (none when the fighter has no flail)."""
    parts = flail_parts(armature)
    links, heads = parts["link"], parts["head"]
    if not links or not heads:
        return []
    head = heads[0]
    socket = _socket_name(armature, parts)
    names = _add_flail_bones(context, armature, socket, links, weapon_from(armature.flail_strike))
    owners = [*links, head]
    for name, target in zip(names, owners, strict=True):
        pose_bone = armature.pose.bones[name]
        pose_bone.rotation_mode = "QUATERNION"
        for kind in ("COPY_LOCATION", "COPY_ROTATION"):
            constraint = pose_bone.constraints.new(kind)
            constraint.target = target
            constraint.owner_space = constraint.target_space = "WORLD"
    scene = context.scene
    frame_back = scene.frame_current
    for track in strike_tracks(armature):
        strip = next(s for s in track.strips if is_strike(s.action))
        frames = range(int(round(strip.frame_start)), int(round(strip.frame_end)) + 1)
        saved = solo_track([armature, *owners], track.name)
        try:
            locations, quats = _sample_bones(context, armature, names, frames)
        finally:
            unsolo(saved)
        channels = keys.pose_bone_channels(names, np.array(frames, dtype=float), quats, locations)
        _key_into(strip.action, armature, channels)
    scene.frame_set(frame_back)
    for name in names:
        constraints = armature.pose.bones[name].constraints
        while constraints:
            constraints.remove(constraints[0])
    for name, obj in zip(names, owners, strict=True):
        _skin_rigidly(obj, armature, name)
    for handle in parts["handle"]:
        _skin_handle(context, armature, handle, socket)
    context.view_layer.update()
    return names


def prepare_export(context, armatures: list, keep: set[str] | None = None) -> list:
    """Make ``armatures`` engine-ready (only the strikes in ``keep`` when given) and select what goes
    into the file; returns those objects."""
    objects = []
    for armature in armatures:
        if keep is not None:
            keep_strikes(armature, keep)
        bake_flail_to_bones(context, armature)
        objects.extend(export_objects(armature))
    select_only(context, objects)
    return objects
