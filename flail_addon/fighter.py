"""Build the built-in fighter in the scene: armature, skinned body, flail and target.

Geometry and proportions come from ``solvers`` (fighter_rig, meshes); this module only creates
data-blocks from those arrays.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..solvers import meshes
from ..solvers.fighter_rig import fighter_bones
from ..solvers.params import Weapon
from .scene_io import SceneError, flail_parts, role_map

ROLE = "flail_role"
INDEX = "flail_index"

TARGET_DISTANCE = 1.5  # metres in front of the fighter: inside striking distance of the default flail
TARGET_HALF_HEIGHT = 0.9
TARGET_RADIUS = 0.3


def _mesh(name: str, data: meshes.MeshData) -> bpy.types.Mesh:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(data.vertices.tolist(), [], data.faces)
    mesh.validate()
    mesh.update()
    return mesh


def _new_object(collection: bpy.types.Collection, name: str, data, role: str) -> bpy.types.Object:
    obj = bpy.data.objects.new(name, data)
    collection.objects.link(obj)
    obj[ROLE] = role
    return obj


def _build_armature(context, collection, prefix: str, height: float) -> bpy.types.Object:
    arm = bpy.data.armatures.new(f"{prefix}_Rig")
    obj = _new_object(collection, f"{prefix}_Armature", arm, "armature")
    obj.show_in_front = True
    view_layer = context.view_layer
    previous_active = view_layer.objects.active
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for spec in fighter_bones(height):
        bone = arm.edit_bones.new(spec.name)
        bone.head = spec.head
        bone.tail = spec.tail
        bone.align_roll(Vector(spec.z_hint))
        if spec.parent:
            bone.parent = arm.edit_bones[spec.parent]
            bone.use_connect = (Vector(spec.head) - bone.parent.tail).length < 1e-6
    bpy.ops.object.mode_set(mode="OBJECT")
    if previous_active is not None:
        view_layer.objects.active = previous_active
    return obj


def _build_body(collection, prefix: str, armature: bpy.types.Object, height: float) -> bpy.types.Object:
    """One mesh of capsules, each weighted fully to its bone: crude, but it reads the pose in a render."""
    body = meshes.MeshData(np.zeros((0, 3)), [])
    owners: list[tuple[str, int, int]] = []
    for spec in fighter_bones(height):
        if spec.body_radius <= 0:
            continue
        part = meshes.capsule(np.array(spec.head), np.array(spec.tail), spec.body_radius)
        if spec.name == "head":
            centre = (np.array(spec.head) + np.array(spec.tail)) / 2 + [0, 0, 0.02]
            part = meshes.sphere(centre, spec.body_radius * 1.05)
        start = len(body.vertices)
        body = body.merged(part)
        owners.append((spec.name, start, len(body.vertices)))
    obj = _new_object(collection, f"{prefix}_Body", _mesh(f"{prefix}_Body", body), "body")
    for name, start, stop in owners:
        group = obj.vertex_groups.new(name=name)
        group.add(list(range(start, stop)), 1.0, "REPLACE")
    obj.parent = armature
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = armature
    return obj


def _build_flail(
    context, collection, prefix: str, armature: bpy.types.Object, size: Weapon, socket_name: str = "weapon_r"
) -> list:
    socket = armature.data.bones[socket_name]
    world = armature.matrix_world
    socket_rot = np.array(socket.matrix_local.to_3x3())
    layout = meshes.flail_rest_layout(
        np.array(socket.head_local), socket_rot, size.handle_length, size.chain_length, size.link_count
    )
    grip = 0.015
    handle_mesh = meshes.cylinder([0, -0.03, 0], [0, size.handle_length, 0], grip)
    handle = _new_object(collection, f"{prefix}_Handle", _mesh(f"{prefix}_Handle", handle_mesh), "handle")
    handle.parent = armature
    handle.parent_type = "BONE"
    handle.parent_bone = socket_name
    context.view_layer.update()
    handle.matrix_world = world @ Matrix.Translation(layout.handle_base) @ Matrix(socket_rot.tolist()).to_4x4()

    seg = size.chain_length / size.link_count
    link_mesh = _mesh(
        f"{prefix}_Link", meshes.torus([0, 0, 0], [1, 0, 0], [0, 1, 0], seg * 1.45, seg * 0.9, seg * 0.22)
    )
    objects = [handle]
    for i, (centre, rot) in enumerate(zip(layout.link_centres, layout.link_rotations, strict=True)):
        link = _new_object(collection, f"{prefix}_Link_{i:02d}", link_mesh, "link")
        link[INDEX] = i
        link.matrix_world = world @ Matrix.Translation(centre) @ Matrix(rot.tolist()).to_4x4()
        objects.append(link)
    head_mesh = meshes.spiked_ball([0, 0, 0], size.head_radius)
    head = _new_object(collection, f"{prefix}_Head", _mesh(f"{prefix}_Head", head_mesh), "head")
    head["flail_mass"] = size.head_mass
    head.matrix_world = world @ Matrix.Translation(layout.head_centre)
    objects.append(head)
    for obj in objects:
        obj["flail_owner"] = armature.name
    return objects


def _build_target(collection, prefix: str, location: Vector) -> bpy.types.Object:
    target = _new_object(collection, f"{prefix}_Target", None, "target")
    target.empty_display_type = "SINGLE_ARROW"
    target.empty_display_size = 0.3
    target.location = location
    target["flail_half_height"] = TARGET_HALF_HEIGHT
    target["flail_radius"] = TARGET_RADIUS
    r = TARGET_RADIUS
    capsule = meshes.capsule([0, 0, r], [0, 0, 2 * TARGET_HALF_HEIGHT - r], r, segments=16)
    visual = _new_object(collection, f"{prefix}_TargetBody", _mesh(f"{prefix}_TargetBody", capsule), "target_body")
    visual.parent = target
    visual.display_type = "WIRE"
    visual.hide_select = True
    return target


def build_fighter(context, height: float = 1.8, size: Weapon | None = None) -> dict[str, bpy.types.Object]:
    """Create a new collection holding the fighter at the 3D cursor, its flail and a target in front."""
    size = size or Weapon()
    collection = bpy.data.collections.new("Fighter")
    context.collection.children.link(collection)
    prefix = collection.name  # "Fighter", "Fighter.001", …: unique, so a second fighter does not clash
    cursor = context.scene.cursor.location.copy()
    armature = _build_armature(context, collection, prefix, height)
    armature.location = cursor
    context.view_layer.update()
    body = _build_body(collection, prefix, armature, height)
    flail = _build_flail(context, collection, prefix, armature, size)
    target = _build_target(collection, prefix, cursor + Vector((0.0, -TARGET_DISTANCE, 0.0)))
    return {"collection": collection, "armature": armature, "body": body, "flail": flail, "target": target}


def build_flail_for(context, armature: bpy.types.Object, size: Weapon, socket_name: str | None = None) -> dict:
    """Give any armature a flail at its weapon socket (or at its hand, where it has no socket), tagged
    like the built-in fighter's; returns its parts by role."""
    bones = armature.data.bones
    socket_name = socket_name or next((n for n in ("weapon_r", "hand_r") if n in bones), None)
    if socket_name is None or socket_name not in bones:
        raise ValueError(f"'{armature.name}' has no bone to hold a flail: map its hand (hand_r) in the bone map")
    collection = bpy.data.collections.new(f"{armature.name}_Flail")
    context.scene.collection.children.link(collection)
    objects = _build_flail(context, collection, collection.name, armature, size, socket_name)
    return {
        "handle": [o for o in objects if o[ROLE] == "handle"],
        "link": [o for o in objects if o[ROLE] == "link"],
        "head": [o for o in objects if o[ROLE] == "head"],
    }


def ensure_flail(armature, side: str, weapon) -> dict:
    """The armature's flail parts; any rig without one gets one at its mapped weapon socket or hand."""
    parts = flail_parts(armature)
    if parts["link"] and parts["head"]:
        return parts
    roles = role_map(armature.flail_strike, armature)
    socket = next(
        (roles[r] for r in (f"weapon_{side}", f"hand_{side}") if roles.get(r, "") in armature.data.bones), None
    )
    try:
        return build_flail_for(bpy.context, armature, weapon, socket)
    except ValueError as error:
        raise SceneError(str(error)) from error
