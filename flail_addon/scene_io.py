"""Reading the scene into solver inputs: the rig's rest pose, its bone map, the target, the flail parts."""

from __future__ import annotations

import numpy as np

from ..solvers import bone_maps
from ..solvers.params import Target
from ..solvers.rig import Rig, rig_from_arrays
from . import ownership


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


def role_map(settings, armature) -> dict[str, str]:
    """The role → bone map the settings choose (a preset, or the custom map edited in the panel)."""
    if settings.bone_map == "CUSTOM":
        return {item.role: item.bone for item in settings.custom_bone_map if item.bone}
    return dict(bone_maps.PRESETS[settings.bone_map])


def missing_roles(settings, armature) -> list[str]:
    """Required roles the armature's bones do not provide under the chosen map."""
    names = [b.name for b in armature.data.bones]
    return bone_maps.resolve(role_map(settings, armature), names).missing_required


def guess_roles(armature) -> dict[str, str]:
    """The roles of the preset that finds the most bones on this armature (a start for a custom map)."""
    names = [b.name for b in armature.data.bones]
    found = [bone_maps.resolve(preset, names).roles for preset in bone_maps.PRESETS.values()]
    return max(found, key=len)


def read_rig(armature, roles: dict[str, str]) -> Rig:
    """The armature's rest pose (armature space, its own units) with the roles that exist on it."""
    bones = armature.data.bones
    names = [b.name for b in bones]
    index = {name: i for i, name in enumerate(names)}
    parents = [index[b.parent.name] if b.parent else -1 for b in bones]
    heads = np.array([b.head_local[:] for b in bones], dtype=float)
    tails = np.array([b.tail_local[:] for b in bones], dtype=float)
    rest = np.array([np.array(b.matrix_local.to_3x3()) for b in bones], dtype=float)
    present = bone_maps.resolve(roles, names).roles
    return rig_from_arrays(names, parents, heads, tails, rest, present)


def world_matrix(obj) -> np.ndarray:
    return np.array(obj.matrix_world, dtype=float)


def read_target(obj) -> Target:
    """The target: its world position as the capsule's base; height and radius from its custom
    properties (the built-in target has them) or from its size."""
    position = tuple(obj.matrix_world.translation)
    half_height = obj.get("flail_half_height")
    radius = obj.get("flail_radius")
    if half_height is None or radius is None:
        if obj.type == "MESH" and max(obj.dimensions) > 0:
            dims = obj.dimensions
            half_height = half_height or dims.z / 2
            radius = radius or max(dims.x, dims.y) / 2
        else:
            half_height = half_height or 0.9
            radius = radius or 0.3
    facing = tuple(-obj.matrix_world.to_3x3().col[1])  # an object's front is its −Y, as Blender's views
    return Target(position=position, half_height=float(half_height), radius=float(radius), facing=facing)


def flail_parts(armature) -> dict[str, list]:
    """The flail objects that belong to this armature, by role; links sorted by their index."""
    return ownership.flail_parts(armature)
