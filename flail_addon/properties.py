"""Per-armature settings: ``Object.flail_strike``, so several fighters keep their own.

The strike and weapon parameters are generated from the solver's dataclass fields
(``solvers.params.describe_fields``), so units, defaults, ranges and descriptions live in one place.
Ranges become soft limits: a typed value outside them reaches the solver's validation, which names the
parameter and the allowed range in the status bar.
"""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..solvers.params import StrikeParams, Weapon, describe_fields

# The numbers are what a .blend stores: FIGHTER..CUSTOM keep the ones they had before AUTO came first.
BONE_MAPS = [
    (
        "AUTO",
        "Auto",
        "Find the rig's naming from its bone names and hierarchy: UE Mannequin, Rigify, Mixamo with any "
        "prefix, common DCC names (upper_arm.L, LeftArm, Arm_L, l_upperarm, ...)",
        4,
    ),
    ("FIGHTER", "Fighter / UE Mannequin", "The built-in fighter's bone names (Unreal Mannequin)", 0),
    ("RIGIFY", "Rigify", "Rigify's human metarig", 1),
    ("MIXAMO", "Mixamo", "Mixamo's 'mixamorig:' bone names", 2),
    ("CUSTOM", "Custom", "A bone map edited in the panel", 3),
]
CHAIN_MODES = [
    ("SOLVER", "Solver", "The add-on's chain: fast, deterministic and aimed, keyed directly"),
    ("RIGID_BODY", "Rigid Body", "Blender's rigid-body physics, interacting with other rigid bodies"),
]
CHAIN_QUALITY = [
    ("LOW", "Low", "Rigid Body mode: 10 substeps × 10 iterations"),
    ("MEDIUM", "Medium", "Rigid Body mode: 30 substeps × 30 iterations"),
    ("HIGH", "High", "Rigid Body mode: 100 substeps × 100 iterations"),
]
# Every setting may be edited on a library override (a studio's linked character) and keeps its value
# on reload; without the flag Blender takes an override's settings back from the library.
OVERRIDABLE = {"LIBRARY_OVERRIDABLE"}
# Taken from the scene or set elsewhere, so not shown as strike settings.
SKIPPED_FIELDS = {"fps"}
UNIT_SUFFIX = {"m": "m", "deg": "°", "s": "s", "kg": "kg", "rad/s": "rad/s"}


def _label(name: str, unit: str) -> str:
    text = name.replace("_", " ").title()
    suffix = UNIT_SUFFIX.get(unit)
    return f"{text} ({suffix})" if suffix else text


def properties_for(spec) -> dict:
    """Blender properties (name → property) for one solver field; optional fields get a ``use_`` switch."""
    label = _label(spec.name, spec.unit)
    description = f"{spec.description} [{spec.unit}]" if spec.unit not in ("-", "choice", "bool") else spec.description
    props = {}
    if spec.choices:
        items = [(c.upper(), c.replace("_", " ").title(), c) for c in spec.choices]
        props[spec.name] = EnumProperty(
            override=OVERRIDABLE, name=label, items=items, default=str(spec.default).upper()
        )
    elif spec.unit == "bool":
        props[spec.name] = BoolProperty(
            override=OVERRIDABLE, name=label, default=bool(spec.default), description=description
        )
    elif isinstance(spec.default, tuple):
        props[spec.name] = FloatVectorProperty(
            override=OVERRIDABLE,
            name=label,
            size=len(spec.default),
            default=spec.default,
            soft_min=spec.min,
            soft_max=spec.max,
            description=description,
        )
    elif isinstance(spec.default, int) and not isinstance(spec.default, bool):
        props[spec.name] = IntProperty(
            override=OVERRIDABLE,
            name=label,
            default=spec.default,
            soft_min=int(spec.min),
            soft_max=int(spec.max),
            description=description,
        )
    else:
        default = spec.default if spec.default is not None else (spec.min + spec.max) / 2
        props[spec.name] = FloatProperty(
            override=OVERRIDABLE,
            name=label,
            default=float(default),
            soft_min=spec.min,
            soft_max=spec.max,
            description=description,
            precision=3,
        )
    if spec.optional:
        props[f"use_{spec.name}"] = BoolProperty(
            override=OVERRIDABLE, name=f"Set {label}", default=False, description=description
        )
    return props


STRIKE_FIELDS = [s for s in describe_fields(StrikeParams) if s.name not in SKIPPED_FIELDS]
WEAPON_FIELDS = describe_fields(Weapon)


class FLAIL_PG_bone_role(bpy.types.PropertyGroup):
    """One entry of a custom bone map: which bone plays a role."""

    role: StringProperty(override=OVERRIDABLE, name="Role")
    bone: StringProperty(override=OVERRIDABLE, name="Bone")


class FLAIL_PG_settings(bpy.types.PropertyGroup):
    """The strike settings of one fighter."""

    target: PointerProperty(
        override=OVERRIDABLE, name="Target", type=bpy.types.Object, description="The object to strike at"
    )
    bone_map: EnumProperty(override=OVERRIDABLE, name="Bone Map", items=BONE_MAPS, default="AUTO")
    custom_bone_map: CollectionProperty(type=FLAIL_PG_bone_role, override={"LIBRARY_OVERRIDABLE", "USE_INSERTION"})
    chain_mode: EnumProperty(override=OVERRIDABLE, name="Chain", items=CHAIN_MODES, default="SOLVER")
    chain_quality: EnumProperty(override=OVERRIDABLE, name="Chain Quality", items=CHAIN_QUALITY, default="MEDIUM")
    use_current_frame: BoolProperty(
        override=OVERRIDABLE,
        name="Start at Current Frame",
        default=True,
        description="Start the strike at the scene's current frame",
    )
    start_frame: IntProperty(
        override=OVERRIDABLE, name="Start Frame", default=1, description="First frame of the strike"
    )
    push_to_nla: BoolProperty(
        override=OVERRIDABLE,
        name="Push to NLA",
        default=False,
        description="Stack each baked strike as its own NLA strip",
    )


for _spec in STRIKE_FIELDS + WEAPON_FIELDS:
    for _name, _prop in properties_for(_spec).items():
        FLAIL_PG_settings.__annotations__[_name] = _prop


classes = (FLAIL_PG_bone_role, FLAIL_PG_settings)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.Object.flail_strike = PointerProperty(override=OVERRIDABLE, type=FLAIL_PG_settings)


def unregister() -> None:
    del bpy.types.Object.flail_strike
    _unregister_classes()


def _field_value(settings, spec):
    if spec.optional and not getattr(settings, f"use_{spec.name}"):
        return None
    value = getattr(settings, spec.name)
    if spec.choices:
        return value.lower()
    if isinstance(spec.default, tuple):
        return tuple(value)
    return value


def strike_params_from(settings, fps: float) -> StrikeParams:
    """The solver's parameters from the panel settings; raises the solver's ValueError when out of range."""
    values = {spec.name: _field_value(settings, spec) for spec in STRIKE_FIELDS}
    return StrikeParams(fps=fps, **values)


def weapon_from(settings) -> Weapon:
    return Weapon(**{spec.name: _field_value(settings, spec) for spec in WEAPON_FIELDS})


def set_weapon(settings, weapon: Weapon) -> None:
    for spec in WEAPON_FIELDS:
        setattr(settings, spec.name, getattr(weapon, spec.name))
