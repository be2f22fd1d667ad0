"""Role → bone-name presets for common humanoid rigs, and resolving a map against a rig's bones.

- FIGHTER: the built-in fighter, Unreal Mannequin names (``fighter_rig.FIGHTER_ROLES``).
- RIGIFY: Rigify's human metarig (``rigify/metarigs/human.py``): spine (hips) → spine.001..003, the
  neck spine.004 (spine.005 its upper part) and the head spine.006; shoulder/upper_arm/forearm/hand and
  thigh/shin/foot/toe with .L/.R. The metarig has no root and no weapon socket.
- MIXAMO: ``mixamorig:`` names; other prefixes (``mixamorig1:``, none) resolve by the part after ':'.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .fighter_rig import FIGHTER_ROLES
from .rig import OPTIONAL_ROLES, REQUIRED_ROLES

FIGHTER: dict[str, str] = dict(FIGHTER_ROLES)


def _sided(template: Mapping[str, str], left: str, right: str) -> dict[str, str]:
    out = {}
    for part, name in template.items():
        out[f"{part}_l"] = name.format(side=left)
        out[f"{part}_r"] = name.format(side=right)
    return out


RIGIFY: dict[str, str] = {
    "pelvis": "spine",
    "spine_01": "spine.001",
    "spine_02": "spine.002",
    "spine_03": "spine.003",
    "neck": "spine.004",
    "head": "spine.006",
    **_sided(
        {
            "clavicle": "shoulder.{side}",
            "upperarm": "upper_arm.{side}",
            "lowerarm": "forearm.{side}",
            "hand": "hand.{side}",
            "thigh": "thigh.{side}",
            "calf": "shin.{side}",
            "foot": "foot.{side}",
            "ball": "toe.{side}",
        },
        "L",
        "R",
    ),
}

MIXAMO: dict[str, str] = {
    "pelvis": "mixamorig:Hips",
    "spine_01": "mixamorig:Spine",
    "spine_02": "mixamorig:Spine1",
    "spine_03": "mixamorig:Spine2",
    "neck": "mixamorig:Neck",
    "head": "mixamorig:Head",
    **_sided(
        {
            "clavicle": "mixamorig:{side}Shoulder",
            "upperarm": "mixamorig:{side}Arm",
            "lowerarm": "mixamorig:{side}ForeArm",
            "hand": "mixamorig:{side}Hand",
            "thigh": "mixamorig:{side}UpLeg",
            "calf": "mixamorig:{side}Leg",
            "foot": "mixamorig:{side}Foot",
            "ball": "mixamorig:{side}ToeBase",
        },
        "Left",
        "Right",
    ),
}

PRESETS: dict[str, dict[str, str]] = {"FIGHTER": FIGHTER, "RIGIFY": RIGIFY, "MIXAMO": MIXAMO}


@dataclass(frozen=True)
class Resolved:
    """A bone map matched against a rig: the roles found, and the roles missing."""

    roles: dict[str, str]  # role → bone name actually in the rig
    missing_required: list[str]
    missing_optional: list[str]

    @property
    def complete(self) -> bool:
        return not self.missing_required


def _tail(name: str) -> str:
    return name.rsplit(":", 1)[-1].lower()


def resolve(bone_map: Mapping[str, str], bone_names: Iterable[str]) -> Resolved:
    """Match ``bone_map`` (role → name) against a rig's bone names.

    An exact name wins; otherwise a unique case-insensitive match of the part after the last ':' (so
    ``mixamorig:Hips`` finds ``mixamorig1:Hips`` or ``Hips``). Roles whose bone is absent are listed.
    """
    names = list(bone_names)
    exact = set(names)
    by_tail: dict[str, list[str]] = {}
    for n in names:
        by_tail.setdefault(_tail(n), []).append(n)
    roles: dict[str, str] = {}
    for role, wanted in bone_map.items():
        if wanted in exact:
            roles[role] = wanted
            continue
        candidates = by_tail.get(_tail(wanted), [])
        if len(candidates) == 1:
            roles[role] = candidates[0]
    missing_required = [r for r in REQUIRED_ROLES if r not in roles]
    missing_optional = [r for r in OPTIONAL_ROLES if r not in roles]
    return Resolved(roles=roles, missing_required=missing_required, missing_optional=missing_optional)


def require(bone_map: Mapping[str, str], bone_names: Iterable[str]) -> dict[str, str]:
    """Like :func:`resolve`, but raise ValueError listing the missing required roles."""
    res = resolve(bone_map, bone_names)
    if res.missing_required:
        wanted = ", ".join(f"{r} ({bone_map.get(r, 'unmapped')})" for r in res.missing_required)
        raise ValueError(f"bone map: the rig lacks bones for the required roles {wanted}")
    return res.roles
