"""Build the built-in fighter in the scene (armature, skinned body, flail and target), and give any
fighter the flail its strike needs (``ensure_flail``).

Geometry, proportions and where the hand holds the handle come from ``solvers`` (fighter_rig, meshes,
strike.rest_grip); this module only creates data-blocks from those arrays and places them.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..solvers.params import Weapon
from ..solvers.rig import Rig
from ..solvers.scene import meshes, target_shape
from ..solvers.scene.fighter_rig import FIGHTER_HEIGHT, fighter_body, fighter_bones
from ..solvers.strike import rest_grip
from . import ownership
from .ownership import BUILT_SIZES, record_sizes
from .scene_io import SceneError, read_rig, role_map, world_matrix

TARGET_DISTANCE = 1.5  # metres in front of the fighter: inside striking distance of the default flail


def _mesh(name: str, data: meshes.MeshData) -> bpy.types.Mesh:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(data.vertices.tolist(), [], data.faces)
    mesh.validate()
    mesh.update()
    return mesh


def _new_object(collection: bpy.types.Collection, name: str, data, role: str) -> bpy.types.Object:
    obj = bpy.data.objects.new(name, data)
    collection.objects.link(obj)
    obj[ownership.ROLE] = role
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
    """The fighter's body mesh (``solvers.scene.fighter_rig.fighter_body``), each part weighted fully to its bone."""
    body, owners = fighter_body(height)
    obj = _new_object(collection, f"{prefix}_Body", _mesh(f"{prefix}_Body", body), "body")
    for name, start, stop in owners:
        group = obj.vertex_groups.new(name=name)
        group.add(list(range(start, stop)), 1.0, "REPLACE")
    obj.parent = armature
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = armature
    return obj


def _build_flail(collection, prefix: str, armature: bpy.types.Object, size: Weapon, seat: tuple[str, Matrix]) -> dict:
    """A new flail of ``size`` for ``armature``, marked as its own, held at ``seat`` (see ``_rest_seat``);
    returns its parts by role."""
    shapes = meshes.flail_meshes(size.handle_length, size.chain_length, size.link_count, size.head_radius)
    handle = _new_object(collection, f"{prefix}_Handle", _mesh(f"{prefix}_Handle", shapes["handle"]), "handle")
    ownership.mark(handle, armature, "handle")
    record_sizes(handle, size)
    link_mesh = _mesh(f"{prefix}_Link", shapes["link"])
    links = []
    for i in range(size.link_count):
        link = _new_object(collection, f"{prefix}_Link_{i:02d}", link_mesh, "link")
        ownership.mark(link, armature, "link", i)
        links.append(link)
    head = _new_object(collection, f"{prefix}_Head", _mesh(f"{prefix}_Head", shapes["head"]), "head")
    ownership.mark(head, armature, "head")
    head[ownership.HEAD_MASS] = size.head_mass
    parts = {"handle": [handle], "link": links, "head": [head]}
    _place(armature, parts, seat, size)
    return parts


def build_target(
    collection: bpy.types.Collection,
    prefix: str,
    location,
    radius: float = target_shape.RADIUS,
    half_height: float = target_shape.HALF_HEIGHT,
) -> bpy.types.Object:
    """A target to strike at: an empty on the ground at ``location`` carrying its capsule's size, and the
    capsule drawn as a wire mesh that cannot be selected."""
    target = _new_object(collection, f"{prefix}_Target", None, "target")
    target.empty_display_type = "SINGLE_ARROW"
    target.empty_display_size = 0.3
    target.location = location
    ownership.mark_target(target, radius, half_height)
    shape = target_shape.target_mesh(radius, half_height)
    visual = _new_object(collection, f"{prefix}_TargetBody", _mesh(f"{prefix}_TargetBody", shape), "target_body")
    visual.parent = target
    visual.display_type = "WIRE"
    visual.hide_select = True
    return target


def build_fighter(context, height: float = FIGHTER_HEIGHT, size: Weapon | None = None) -> dict[str, bpy.types.Object]:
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
    flail = _build_flail(collection, prefix, armature, size, _rest_seat(armature, "r"))
    target = build_target(collection, prefix, cursor + Vector((0.0, -TARGET_DISTANCE, 0.0)))
    return {"collection": collection, "armature": armature, "body": body, "flail": flail, "target": target}


def build_flail_for(
    context,
    armature: bpy.types.Object,
    size: Weapon,
    side: str = "r",
    rig: Rig | None = None,
    world: np.ndarray | None = None,
) -> dict:
    """Give any armature a flail in its ``side`` hand (at its weapon socket where the bone map has one),
    marked like the built-in fighter's; returns its parts by role (``rig``, ``world``: see ``_rest_seat``)."""
    seat = _rest_seat(armature, side, rig, world)  # first: a rig that cannot hold a flail gets no half-built one
    collection = bpy.data.collections.new(f"{armature.name}_Flail")
    context.scene.collection.children.link(collection)
    return _build_flail(collection, collection.name, armature, size, seat)


def ensure_flail(
    armature: bpy.types.Object,
    side: str,
    weapon: Weapon,
    rig: Rig | None = None,
    world: np.ndarray | None = None,
) -> dict:
    """The fighter's flail parts by role, with the handle in the ``side`` hand as the solver holds it.
    ``rig`` and ``world``: the rig and world matrix the bake read (so the bone map is not resolved
    again); without them they are read from the armature.

    A rig without a flail gets one. A flail the bake cannot use as it is (a part missing or doubled, a
    size other than the Weapon settings, linked from a library) is refused with a SceneError that says
    what to do, before anything is changed: nothing of the user's is deleted to build another. Otherwise
    the flail is seated on the striking hand (moved over from the other hand if it was there) and hung
    from it in the rig's rest pose, whatever pose or action the rig has now."""
    parts = ownership.flail_parts(armature)
    if not any(parts.values()):
        return build_flail_for(bpy.context, armature, weapon, side, rig, world)
    seat = _rest_seat(armature, side, rig, world)
    try:
        ownership.check_complete(armature, parts)
    except ValueError as error:
        raise SceneError(str(error)) from error
    _check_sizes(armature, parts, weapon)
    _check_editable(parts)
    # Checked: from here on the flail is changed, never refused.
    for obj in (o for objs in parts.values() for o in objs):
        _make_editable(obj)
        if ownership.OWNER not in obj and obj.override_library is None:  # marked by an earlier version
            ownership.mark(obj, armature, obj[ownership.ROLE], obj.get(ownership.INDEX))
    handle = parts["handle"][0]
    if BUILT_SIZES["handle_length"] not in handle and handle.override_library is None:
        record_sizes(handle, weapon)  # an earlier version's flail, taken to be as the settings say
    _place(armature, parts, seat, weapon)  # the sizes it was built with: checked above
    return parts


# --------------------------------------------------------------------------------------------------
# Where the flail sits: the solver's grip, in the rig's rest pose


def _rest_seat(
    armature: bpy.types.Object, side: str, rig: Rig | None = None, world: np.ndarray | None = None
) -> tuple[str, Matrix]:
    """The bone that carries the handle and the grip's world matrix (metres, no scale, +Y along the
    handle) in the rig's rest pose: ``solvers.strike.rest_grip`` of ``rig`` (the armature's rest pose
    under its roles) placed by ``world`` (the armature's world matrix). A bake passes the ones it read;
    without them they are read here, through the fighter's bone map."""
    try:
        if rig is None:
            rig = read_rig(armature, role_map(armature.flail_strike, armature))
        grip = rest_grip(rig, world_matrix(armature) if world is None else world, side)
    except (ValueError, KeyError) as error:
        raise SceneError(f"'{armature.name}' cannot hold a flail in its {side} hand: {error}") from error
    bone = rig.names[rig.index(grip.role)]
    return bone, Matrix.Translation(grip.position.tolist()) @ Matrix(grip.rotation.tolist()).to_4x4()


def _bone_rest_world(armature: bpy.types.Object, bone_name: str) -> Matrix:
    """The world matrix a child parented to the bone follows, with the rig in its rest pose: Blender
    hangs a bone's children from its tail."""
    bone = armature.data.bones[bone_name]
    return armature.matrix_world @ bone.matrix_local @ Matrix.Translation((0.0, bone.length, 0.0))


def _place(armature: bpy.types.Object, parts: dict, seat: tuple[str, Matrix], size: Weapon) -> None:
    """Put the handle in the hand at ``seat`` (parented to that bone) and hang the chain and head
    straight down from its tip, all as in the rig's rest pose; ``size`` is the flail's."""
    bone, grip = seat
    (handle,) = parts["handle"]
    handle.parent = armature
    handle.parent_type = "BONE"
    handle.parent_bone = bone
    handle.matrix_parent_inverse = Matrix.Identity(4)
    handle.matrix_basis = _bone_rest_world(armature, bone).inverted() @ grip
    layout = meshes.flail_rest_layout(
        np.array(grip.translation),
        np.array(grip.to_3x3()),
        size.handle_length,
        size.chain_length,
        len(parts["link"]),
    )
    for link, centre, rot in zip(parts["link"], layout.link_centres, layout.link_rotations, strict=True):
        link.matrix_world = Matrix.Translation(centre.tolist()) @ Matrix(rot.tolist()).to_4x4()
    parts["head"][0].matrix_world = Matrix.Translation(layout.head_centre.tolist())


# --------------------------------------------------------------------------------------------------
# What the flail was built as, and the checks before it is used


SIZE_TOLERANCE = 1e-6  # m: the panel and the record hold the same float32 value; this only absorbs noise


def _names(objects: list) -> str:
    return ", ".join(o.name for o in objects)


def _check_sizes(armature: bpy.types.Object, parts: dict, weapon: Weapon) -> None:
    """The Weapon settings must be what the flail was built with: the chain hangs from the handle's tip."""
    handle = parts["handle"][0]
    built = {"link_count": len(parts["link"])}
    for field in ("handle_length", "chain_length"):
        if BUILT_SIZES[field] in handle:
            built[field] = float(handle[BUILT_SIZES[field]])
    settings = armature.flail_strike.bl_rna.properties
    wrong = [
        f"{settings[field].name} is {_size(getattr(weapon, field))} but the flail was built with {_size(value)}"
        for field, value in built.items()
        if abs(getattr(weapon, field) - value) > SIZE_TOLERANCE
    ]
    if wrong:
        everything = [o for objs in parts.values() for o in objs]
        raise SceneError(
            f"The flail of '{armature.name}' does not match the Weapon settings: {'; '.join(wrong)}. Set them "
            f"back, or delete the flail and bake again to build one to the new settings (its parts: "
            f"{_names(everything)})"
        )


def _size(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:.3f}"


def _check_editable(parts: dict) -> None:
    """A part linked from a library cannot be keyed; its library override can."""
    linked = [o for objs in parts.values() for o in objs if o.library is not None]
    if linked:
        raise SceneError(
            f"The flail parts {_names(linked)} are linked from a library: override them with the fighter "
            "(Object ▸ Library Override ▸ Make), then bake the override"
        )


def _make_editable(obj: bpy.types.Object) -> None:
    """A part Blender overrode only to carry the fighter's hierarchy (a system override) must become an
    editable override to take keys that stay (what the Outliner's Library Override ▸ Make does)."""
    if obj.override_library is not None and obj.override_library.is_system_override:
        obj.override_library.is_system_override = False
