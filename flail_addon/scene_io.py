"""Reading the scene into solver inputs: the rig's rest pose, its bone map, the target."""

from __future__ import annotations

import functools

import numpy as np

from ..solvers.params import Target
from ..solvers.rig import Rig, rig_from_arrays
from ..solvers.rigify_controls import Follower, followers, role_tree_rig
from ..solvers.scene import bone_maps
from ..solvers.scene.target_shape import target_size
from ..solvers.strike import check_rig
from .ownership import TARGET_HALF_HEIGHT, TARGET_RADIUS


class SceneError(ValueError):
    """Something in the scene keeps the strike from being baked; the message says what, for the user."""


def check_armature(armature) -> None:
    """Refuse a rig the bake cannot key: none, or one that cannot take a new action of its own.

    A library override can: its action is local, and so are its pose bones' rotation modes, even while
    its armature data is still linked (the bake only reads the bones). A linked rig, or an override that
    Blender made as part of another's hierarchy (a system override, not editable), cannot."""
    if armature is None or armature.type != "ARMATURE":
        raise SceneError("Select an armature (the fighter) to bake a strike")
    if armature.library is not None:
        raise SceneError(
            f"'{armature.name}' is linked from the library '{armature.library.name}' and cannot be keyed: "
            "select it and use Object ▸ Library Override ▸ Make, then bake the override"
        )
    override = armature.override_library
    if override is not None and override.is_system_override:
        raise SceneError(
            f"'{armature.name}' is a library override that is not editable: in the Outliner, right-click it ▸ "
            "Library Override ▸ Make ▸ Selected, then bake"
        )


def _custom_items(settings) -> tuple[tuple[str, str], ...]:
    return tuple((item.role, item.bone) for item in settings.custom_bone_map if item.bone)


@functools.lru_cache(maxsize=32)
def _bone_map_of(choice: str, names: tuple, parents: tuple, custom: tuple) -> bone_maps.BoneMap:
    return bone_maps.choose(choice, names, dict(zip(names, parents, strict=True)), dict(custom))


def bone_map(settings, armature) -> bone_maps.BoneMap:
    """The bone map the settings choose, matched against the armature's bones: AUTO's detection, a preset
    or the custom map edited in the panel, with what is missing (cached: the panel draws it often)."""
    bones = armature.data.bones
    names = tuple(b.name for b in bones)
    parents = tuple(b.parent.name if b.parent else None for b in bones)
    return _bone_map_of(settings.bone_map, names, parents, _custom_items(settings))


def role_map(settings, armature) -> dict[str, str]:
    """Role → the armature's bone, under the map the settings choose (only the roles it finds)."""
    return dict(bone_map(settings, armature).roles)


def guess_roles(armature) -> dict[str, str]:
    """The roles AUTO finds on this armature (a start for a custom map)."""
    bones = armature.data.bones
    return dict(
        bone_maps.detect([b.name for b in bones], {b.name: b.parent.name if b.parent else None for b in bones}).roles
    )


def check_hierarchy(rig: Rig, mapped: bone_maps.BoneMap) -> None:
    """SceneError when the solver cannot pose the mapped bones (their hierarchy is not the chain it needs),
    saying which map found them."""
    try:
        check_rig(rig)
    except ValueError as error:
        note = f" ({mapped.note})" if mapped.note else ""
        raise SceneError(f"{mapped.summary()}: {error}{note}") from error


def solver_rig(armature, mapped: bone_maps.BoneMap) -> tuple[Rig, tuple[Follower, ...]]:
    """The rig the solver poses, and the controls that follow it (none but on a Rigify-generated rig);
    a SceneError when the mapped bones do not hang as the strike needs.

    A Rigify-generated rig's ORG bones hang from its MCH and control bones: the solver poses them as a rig
    of their own (``role_tree_rig``) and the bake keys the controls that move them."""
    rig = read_rig(armature, mapped.roles)
    follow = followers(mapped.roles, rig.names)
    if follow:
        return role_tree_rig(rig), follow
    check_hierarchy(rig, mapped)
    return rig, ()


def read_rig(armature, roles: dict[str, str]) -> Rig:
    """The armature's rest pose (armature space, its own units) with ``roles`` (role → bone name, as
    :func:`role_map` gives them) that name one of its bones."""
    bones = armature.data.bones
    names = [b.name for b in bones]
    index = {name: i for i, name in enumerate(names)}
    parents = [index[b.parent.name] if b.parent else -1 for b in bones]
    heads = np.array([b.head_local[:] for b in bones], dtype=float)
    tails = np.array([b.tail_local[:] for b in bones], dtype=float)
    rest = np.array([np.array(b.matrix_local.to_3x3()) for b in bones], dtype=float)
    present = {role: bone for role, bone in roles.items() if bone in index}
    return rig_from_arrays(names, parents, heads, tails, rest, present)


def world_matrix(obj) -> np.ndarray:
    return np.array(obj.matrix_world, dtype=float)


def read_target(obj) -> Target:
    """The target: its world position as the capsule's base; height and radius from its custom
    properties (the built-in target has them) or from its size."""
    position = tuple(obj.matrix_world.translation)
    dimensions = tuple(obj.dimensions) if obj.type == "MESH" else None
    half_height, radius = target_size(obj.get(TARGET_HALF_HEIGHT), obj.get(TARGET_RADIUS), dimensions)
    facing = tuple(-obj.matrix_world.to_3x3().col[1])  # an object's front is its −Y, as Blender's views
    return Target(position=position, half_height=float(half_height), radius=float(radius), facing=facing)
