"""All or nothing: a bake that fails part-way puts the scene back exactly as it was.

The bake checks what it can before its first change; this is the net under everything else (a failing
exporter, a rigid-body operator, a bug of ours). It records what a bake may touch and, on any exception,
removes the data-blocks made since and restores the rest, then lets the exception go on to the operator.
Blender's undo is not used for this: it is off in background mode, where batches run.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import bpy

from .ownership import plain_value

# Data-block kinds a bake creates, in the order they are removed (users before what they use).
CREATED_KINDS = ("objects", "meshes", "armatures", "materials", "actions", "collections")
MARK_PREFIX = "flail_"  # the add-on's custom properties on an object all start so (see ownership.py)


@dataclass
class _ObjectState:
    action: object
    action_slot: object
    nla_tracks: int
    parent: object
    parent_type: str
    parent_bone: str
    matrix_world: object
    matrix_parent_inverse: object
    rotation_mode: str
    scale: tuple
    bone_rotation_modes: dict = field(default_factory=dict)
    marks: dict = field(default_factory=dict)  # the add-on's own custom properties (flail_*)
    system_override: bool | None = None  # a library override's "system" flag (None: not an override)


@dataclass
class SceneSnapshot:
    """What a bake may change, recorded before it starts."""

    ids: dict[str, set[int]]
    markers: set[int]
    fake_users: dict[int, bool]
    objects: list[tuple[bpy.types.Object, _ObjectState]]  # by reference: an override shares its name
    selected: set[int]  # as_pointer() of each selected object
    active: bpy.types.Object | None
    had_rigid_world: bool
    frame_current: int

    @classmethod
    def take(cls, context, owners) -> SceneSnapshot:
        view_layer = context.view_layer
        scene = context.scene
        return cls(
            ids={kind: {id_.as_pointer() for id_ in getattr(bpy.data, kind)} for kind in CREATED_KINDS},
            markers={m.as_pointer() for m in scene.timeline_markers},
            fake_users={a.as_pointer(): a.use_fake_user for a in bpy.data.actions},
            objects=[(obj, _object_state(obj)) for obj in owners],
            selected={o.as_pointer() for o in context.selected_objects},
            active=view_layer.objects.active,
            had_rigid_world=scene.rigidbody_world is not None,
            frame_current=scene.frame_current,
        )

    def restore(self, context) -> None:
        """Remove everything made since the snapshot and put back what it recorded."""
        scene = context.scene
        for marker in [m for m in scene.timeline_markers if m.as_pointer() not in self.markers]:
            scene.timeline_markers.remove(marker)
        for obj, state in self.objects:
            _restore_object(obj, state)
        for kind in CREATED_KINDS:
            collection = getattr(bpy.data, kind)
            for id_ in [i for i in collection if i.as_pointer() not in self.ids[kind]]:
                collection.remove(id_)
        for action in bpy.data.actions:
            action.use_fake_user = self.fake_users.get(action.as_pointer(), action.use_fake_user)
        if not self.had_rigid_world and scene.rigidbody_world is not None:
            with context.temp_override(scene=scene):
                bpy.ops.rigidbody.world_remove()
        view_layer = context.view_layer
        for obj in view_layer.objects:
            obj.select_set(obj.as_pointer() in self.selected)
        view_layer.objects.active = self.active
        if scene.frame_current != self.frame_current:
            scene.frame_set(self.frame_current)


def _object_state(obj) -> _ObjectState:
    animation = obj.animation_data
    pose = obj.pose if obj.type == "ARMATURE" else None
    return _ObjectState(
        action=animation.action if animation else None,
        action_slot=getattr(animation, "action_slot", None) if animation else None,
        nla_tracks=len(animation.nla_tracks) if animation else 0,
        parent=obj.parent,
        parent_type=obj.parent_type,
        parent_bone=obj.parent_bone,
        matrix_world=obj.matrix_world.copy(),
        matrix_parent_inverse=obj.matrix_parent_inverse.copy(),
        rotation_mode=obj.rotation_mode,
        scale=tuple(obj.scale),
        bone_rotation_modes={b.name: b.rotation_mode for b in pose.bones} if pose else {},
        marks={key: plain_value(obj[key]) for key in _marks(obj)},
        system_override=obj.override_library.is_system_override if obj.override_library else None,
    )


def _marks(obj) -> list[str]:
    """The add-on's custom properties on ``obj``; not its registered settings (``flail_strike``)."""
    registered = type(obj).bl_rna.properties.keys()
    return [key for key in obj.keys() if key.startswith(MARK_PREFIX) and key not in registered]


def _restore_object(obj, state: _ObjectState) -> None:
    animation = obj.animation_data
    if animation is not None:
        while len(animation.nla_tracks) > state.nla_tracks:
            animation.nla_tracks.remove(animation.nla_tracks[-1])
        animation.action = state.action
        if state.action_slot is not None and animation.action_slot != state.action_slot:
            animation.action_slot = state.action_slot
    obj.parent = state.parent
    obj.parent_type = state.parent_type
    obj.parent_bone = state.parent_bone
    obj.matrix_parent_inverse = state.matrix_parent_inverse
    obj.rotation_mode = state.rotation_mode
    obj.matrix_world = state.matrix_world
    obj.scale = state.scale
    for name, mode in state.bone_rotation_modes.items():
        bone = obj.pose.bones.get(name)
        if bone is not None:
            bone.rotation_mode = mode
    for key in [k for k in _marks(obj) if k not in state.marks]:
        del obj[key]
    for key, value in state.marks.items():
        obj[key] = value
    if state.system_override is not None and obj.override_library is not None:
        obj.override_library.is_system_override = state.system_override  # the flail made editable, undone


@contextlib.contextmanager
def all_or_nothing(context, owners) -> Iterator[SceneSnapshot]:
    """Run the block; if it raises, restore the scene (and ``owners``' state) and re-raise."""
    snapshot = SceneSnapshot.take(context, list(owners))
    try:
        yield snapshot
    except BaseException as error:  # Ctrl-C in a batch too: an interrupted bake leaves nothing behind
        try:
            snapshot.restore(context)
        except Exception as undo_error:  # say so, but keep the reason the bake failed in front
            error.add_note(f"and putting the scene back failed too: {type(undo_error).__name__}: {undo_error}")
        raise
