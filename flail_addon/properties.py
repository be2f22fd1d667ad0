"""Per-armature settings: ``Object.flail_strike``, so several fighters keep their own."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, PointerProperty

BONE_MAPS = [
    ("FIGHTER", "Fighter / UE Mannequin", "The built-in fighter's bone names (Unreal Mannequin)"),
    ("RIGIFY", "Rigify", "Rigify's human metarig"),
    ("MIXAMO", "Mixamo", "Mixamo's 'mixamorig:' bone names"),
    ("CUSTOM", "Custom", "A bone map edited in the panel"),
]
STRIKE_TYPES = [
    ("SIDE_SWING", "Side Swing", "A horizontal swing at chest height"),
    ("OVERHEAD", "Overhead", "A whip-like blow from behind the back"),
]
CHAIN_MODES = [
    ("SOLVER", "Solver", "The add-on's chain: fast, deterministic and aimed, keyed directly"),
    ("RIGID_BODY", "Rigid Body", "Blender's rigid-body physics, interacting with other rigid bodies"),
]


class FLAIL_PG_settings(bpy.types.PropertyGroup):
    """The strike settings of one fighter."""

    target: PointerProperty(name="Target", type=bpy.types.Object, description="The object to strike at")
    bone_map: EnumProperty(name="Bone Map", items=BONE_MAPS, default="FIGHTER")
    strike_type: EnumProperty(name="Strike", items=STRIKE_TYPES, default="SIDE_SWING")
    chain_mode: EnumProperty(name="Chain", items=CHAIN_MODES, default="SOLVER")


classes = (FLAIL_PG_settings,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.Object.flail_strike = PointerProperty(type=FLAIL_PG_settings)


def unregister() -> None:
    del bpy.types.Object.flail_strike
    _unregister_classes()
