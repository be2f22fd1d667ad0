"""The AUTO bone map: rigs named in each convention, built here from a role skeleton, are recognised with
every role mapped, whatever their prefix, bone order and extra bones (fingers, twist bones, props)."""

from __future__ import annotations

import random
import string
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.rig import REQUIRED_ROLES, Rig
from solvers.scene import bone_maps
from solvers.scene.fighter_rig import FIGHTER_ROLES, fighter_rig
from solvers.strike import check_rig

# role → the role it hangs from (a humanoid's skeleton)
SKELETON: dict[str, str | None] = {
    "root": None,
    "pelvis": "root",
    "spine_01": "pelvis",
    "spine_02": "spine_01",
    "spine_03": "spine_02",
    "neck": "spine_03",
    "head": "neck",
    **{
        role: parent
        for s in ("l", "r")
        for role, parent in (
            (f"clavicle_{s}", "spine_03"),
            (f"upperarm_{s}", f"clavicle_{s}"),
            (f"lowerarm_{s}", f"upperarm_{s}"),
            (f"hand_{s}", f"lowerarm_{s}"),
            (f"thigh_{s}", "pelvis"),
            (f"calf_{s}", f"thigh_{s}"),
            (f"foot_{s}", f"calf_{s}"),
            (f"ball_{s}", f"foot_{s}"),
        )
    },
}
PARTS = ("clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot", "ball")

Format = Callable[[list[str], str], str]  # (words, side "l"/"r"/"") → a bone name


def _title(words: list[str]) -> str:
    return "".join(w[:1].upper() + w[1:] for w in words)


# A DCC naming style: how a name is spelled from words and a side, and the words of each part.
STYLES: dict[str, tuple[Format, dict[str, list[list[str]] | list[str]]]] = {
    "upper_arm.L": (
        lambda w, s: "_".join(w) + {"l": ".L", "r": ".R", "": ""}[s],
        {
            "pelvis": ["hips"],
            "spine": [["spine"], ["chest"], ["upper", "chest"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (["shoulder"], ["upper", "arm"], ["forearm"], ["hand"], ["thigh"], ["shin"], ["foot"], ["toe"]),
                    strict=True,
                )
            ),
        },
    ),
    "LeftUpperArm": (
        lambda w, s: {"l": "Left", "r": "Right", "": ""}[s] + _title(w),
        {
            "pelvis": ["hips"],
            "spine": [["spine"], ["chest"], ["upper", "chest"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (
                        ["shoulder"],
                        ["upper", "arm"],
                        ["lower", "arm"],
                        ["hand"],
                        ["upper", "leg"],
                        ["lower", "leg"],
                        ["foot"],
                        ["toes"],
                    ),
                    strict=True,
                )
            ),
        },
    ),
    "Arm_L": (
        lambda w, s: _title(w) + {"l": "_L", "r": "_R", "": ""}[s],
        {
            "pelvis": ["hips"],
            "spine": [["spine"], ["spine", "1"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (["shoulder"], ["arm"], ["fore", "arm"], ["hand"], ["up", "leg"], ["leg"], ["foot"], ["toe"]),
                    strict=True,
                )
            ),
        },
    ),
    "l_upperarm": (
        lambda w, s: {"l": "l_", "r": "r_", "": ""}[s] + "".join(w),
        {
            "pelvis": ["pelvis"],
            "spine": [["spine", "1"], ["spine", "2"], ["spine", "3"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (["clavicle"], ["upperarm"], ["forearm"], ["hand"], ["thigh"], ["calf"], ["foot"], ["toe"]),
                    strict=True,
                )
            ),
        },
    ),
    "UpperArm_L": (
        lambda w, s: "_".join(_title([x]) for x in w) + {"l": "_L", "r": "_R", "": ""}[s],
        {
            "pelvis": ["hips"],
            "spine": [["spine", "01"], ["spine", "02"], ["chest"]],
            "neck": ["neck", "01"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (["shoulder"], ["upperArm"], ["lowerArm"], ["hand"], ["upperLeg"], ["lowerLeg"], ["foot"], ["toe"]),
                    strict=True,
                )
            ),
        },
    ),
    "Bip01 L UpperArm": (
        lambda w, s: "Bip01 " + {"l": "L ", "r": "R ", "": ""}[s] + _title(w),
        {
            "pelvis": ["pelvis"],
            "spine": [["spine"], ["spine1"], ["spine2"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (["clavicle"], ["upper", "arm"], ["forearm"], ["hand"], ["thigh"], ["calf"], ["foot"], ["toe0"]),
                    strict=True,
                )
            ),
        },
    ),
    "J_Bip_L_UpperArm": (
        lambda w, s: "J_Bip_" + {"l": "L_", "r": "R_", "": "C_"}[s] + _title(w),
        {
            "pelvis": ["hips"],
            "spine": [["spine"], ["chest"], ["upper", "chest"]],
            "neck": ["neck"],
            "head": ["head"],
            **dict(
                zip(
                    PARTS,
                    (
                        ["shoulder"],
                        ["upper", "arm"],
                        ["lower", "arm"],
                        ["hand"],
                        ["upper", "leg"],
                        ["lower", "leg"],
                        ["foot"],
                        ["toe", "base"],
                    ),
                    strict=True,
                )
            ),
        },
    ),
}


def style_names(style: str) -> dict[str, str]:
    """role → bone name in a DCC style (the spine bones it has, no root)."""
    fmt, parts = STYLES[style]
    names = {"pelvis": fmt(parts["pelvis"], ""), "neck": fmt(parts["neck"], ""), "head": fmt(parts["head"], "")}
    for role, words in zip(("spine_01", "spine_02", "spine_03"), parts["spine"], strict=False):
        names[role] = fmt(words, "")
    for part in PARTS:
        for side in ("l", "r"):
            names[f"{part}_{side}"] = fmt(parts[part], side)
    return names


def table_names(table: dict[str, str], prefix: str) -> dict[str, str]:
    return {role: prefix + name for role, name in table.items()}


MIXAMO_BARE = {role: name.removeprefix("mixamorig:") for role, name in bone_maps.MIXAMO.items()}


def skeleton(names: dict[str, str]) -> dict[str, str | None]:
    """bone → parent bone for the roles named (a role whose parent role is absent hangs from the next above)."""
    parents = {}
    for role, bone in names.items():
        up = SKELETON[role]
        while up is not None and up not in names:
            up = SKELETON[up]
        parents[bone] = names[up] if up is not None else None
    return parents


def extras(names: dict[str, str], fmt: Format, parts: dict) -> dict[str, str]:
    """Bones a real rig has beside the roles: fingers, twist bones, ends, IK helpers, props, a duplicate."""
    out = {}
    for side in ("l", "r"):
        hand = names[f"hand_{side}"]
        for finger in ("thumb", "index", "middle", "ring", "pinky"):
            for k in ("1", "2", "3"):
                out[fmt(["hand", finger, k], side)] = hand
                out[fmt(["f", finger, "0" + k], side)] = hand
        for part in ("upperarm", "lowerarm", "thigh", "calf"):
            bone = names[f"{part}_{side}"]
            out[fmt([*parts[part], "twist"], side)] = bone
            out[fmt([*parts[part], "twist", "01"], side)] = bone
            out[fmt([*parts[part], "roll"], side)] = bone
        out[fmt([*parts["ball"], "end"], side)] = names[f"ball_{side}"]
        out[fmt(["ik", *parts["hand"]], side)] = None
        out[fmt(["ik", *parts["foot"]], side)] = None
        out[fmt(["eye"], side)] = names["head"]
        out[fmt(["breast"], side)] = names[f"clavicle_{side}"]
        out[fmt(parts["hand"], side) + ".001"] = hand  # Blender's copy of the hand, below it
    out[fmt(["head", "top", "end"], "")] = names["head"]
    out[fmt(["jaw"], "")] = names["head"]
    out[fmt(["prop"], "")] = None
    out[fmt(["ik", "foot", "root"], "")] = None
    return {k: v for k, v in out.items() if k not in names.values()}


def _plain(words: list[str], side: str) -> str:
    return "_".join(words) + (f"_{side}" if side else "")


PLAIN_PARTS = {p: [p] for p in ("pelvis", "neck", "head", *PARTS)}


def shuffled(parents: dict[str, str | None], seed: int) -> dict[str, str | None]:
    items = list(parents.items())
    random.Random(seed).shuffle(items)
    return dict(items)


def detect(parents: dict[str, str | None]) -> bone_maps.BoneMap:
    return bone_maps.detect(list(parents), parents)


# -- the conventions -----------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    style=st.sampled_from(sorted(STYLES)),
    namespace=st.sampled_from(["", "rig:", "Armature|", "Character1_"]),
    seed=st.integers(0, 2**16),
    with_extras=st.booleans(),
)
def test_dcc_styles_map_every_role(style: str, namespace: str, seed: int, with_extras: bool) -> None:
    fmt, parts = STYLES[style]
    names = style_names(style)
    bones = skeleton(names)
    if with_extras:
        bones.update(extras(names, fmt, parts))
    bones = shuffled({namespace + b: (namespace + p if p else None) for b, p in bones.items()}, seed)
    found = detect(bones)
    assert found.convention == "DCC", found.summary()
    assert found.roles == {role: namespace + bone for role, bone in names.items()}
    assert found.complete and not found.breaks
    assert found.summary().startswith("AUTO: found common DCC names (like '")


@settings(max_examples=60, deadline=None)
@given(
    prefix=st.one_of(
        st.sampled_from(["mixamorig:", "mixamorig1:", "mixamorig12:", ""]),
        st.text(string.ascii_letters + string.digits + "_:|-", max_size=12),
    ),
    seed=st.integers(0, 2**16),
    with_extras=st.booleans(),
)
def test_mixamo_with_any_prefix(prefix: str, seed: int, with_extras: bool) -> None:
    names = table_names(MIXAMO_BARE, prefix)
    bones = skeleton(names)
    if with_extras:  # Mixamo's own extras: fingers (LeftHandIndex1), HeadTop_End, LeftToe_End
        fmt = lambda w, s: prefix + {"l": "Left", "r": "Right", "": ""}[s] + _title(w)  # noqa: E731
        bones.update(
            extras(
                {r: n.removeprefix(prefix) for r, n in names.items()} | names,
                fmt,
                {
                    "upperarm": ["arm"],
                    "lowerarm": ["fore", "arm"],
                    "thigh": ["up", "leg"],
                    "calf": ["leg"],
                    "hand": ["hand"],
                    "foot": ["foot"],
                    "ball": ["toe"],
                },
            )
        )
    found = detect(shuffled(bones, seed))
    assert found.convention == "MIXAMO", found.summary()
    assert found.roles == names
    assert found.summary() == ("AUTO: found Mixamo " + (f"(prefix '{prefix}')" if prefix else "(no prefix)"))


@settings(max_examples=30, deadline=None)
@given(prefix=st.sampled_from(["", "SK_Mannequin:", "Game|"]), seed=st.integers(0, 2**16), with_extras=st.booleans())
def test_mannequin_names(prefix: str, seed: int, with_extras: bool) -> None:
    names = table_names(FIGHTER_ROLES, prefix)
    bones = skeleton({r: n for r, n in names.items() if r in SKELETON})
    bones.update(
        {n: names["hand_r" if r == "weapon_r" else "hand_l"] for r, n in names.items() if r.startswith("weapon")}
    )
    if with_extras:
        bones.update(extras(names, lambda w, s: prefix + _plain(w, s), PLAIN_PARTS))
    found = detect(shuffled(bones, seed))
    assert found.convention == "FIGHTER"
    assert found.roles == names
    assert "UE Mannequin" in found.summary()


def test_the_built_in_fighter_is_found_and_poses() -> None:
    rig = fighter_rig()
    parents = {n: (rig.names[p] if p >= 0 else None) for n, p in zip(rig.names, rig.parents, strict=True)}
    found = bone_maps.detect(rig.names, parents)
    assert found.roles == dict(rig.roles) and found.missing_optional == ()
    check_rig(Rig(rig.names, rig.parents, rig.heads, rig.tails, rig.rest_rotations, found.roles))


METARIG_EXTRAS = ["spine.005", "face", "breast.L", "breast.R", "pelvis.L", "pelvis.R", "heel.02.L", "heel.02.R"] + [
    f"{finger}.0{k}.{s}"
    for finger in ("thumb", "f_index", "f_middle", "f_ring", "f_pinky", "palm")
    for k in (1, 2, 3)
    for s in "LR"
]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), with_extras=st.booleans())
def test_rigify_metarig(seed: int, with_extras: bool) -> None:
    bones = skeleton(bone_maps.RIGIFY)
    if with_extras:
        bones.update({n: bone_maps.RIGIFY["spine_03"] for n in METARIG_EXTRAS})
    found = detect(shuffled(bones, seed))
    assert (found.convention, found.summary()) == ("RIGIFY", "AUTO: found the Rigify metarig")
    assert found.roles == bone_maps.RIGIFY


def generated_rigify(org_sound: bool, def_sound: bool) -> dict[str, str | None]:
    """A model of a rig Rigify generates from the metarig: controls (torso, tweak_, _fk), MCH- bones, and
    the metarig's bones copied as ORG- and DEF-. As Rigify makes them, the ORG- spine hangs from the tweak
    controls and the DEF- arms from the ORG- shoulders, so neither set hangs as the roles do; ``*_sound``
    rewires a set so that it does."""
    parents: dict[str, str | None] = {"root": None, "MCH-torso.parent": "root", "torso": "MCH-torso.parent"}
    for bone in ("spine", "spine.001", "spine.002", "spine.003", "spine.004"):
        parents[f"MCH-{bone}"] = "torso"
        parents[f"tweak_{bone}"] = f"MCH-{bone}"
    meta = skeleton(bone_maps.RIGIFY)
    for prefix, sound in (("ORG-", org_sound), ("DEF-", def_sound)):
        for bone, parent in meta.items():
            if sound or parent is None:
                up = prefix + parent if parent else "root"
            elif prefix == "ORG-" and bone.startswith("spine"):
                up = f"tweak_{bone}" if f"tweak_{bone}" in parents else f"MCH-{bone}"
            elif prefix == "DEF-" and bone.startswith(("shoulder", "upper_arm")):
                up = "ORG-" + (bone if bone.startswith("shoulder") else parent)
            else:
                up = prefix + parent
            parents[prefix + bone] = up
    for side in "LR":
        parents[f"upper_arm_fk.{side}"] = f"ORG-shoulder.{side}"
        parents[f"hand_ik.{side}"] = "root"
        parents[f"MCH-hand_fk.{side}"] = f"upper_arm_fk.{side}"
    return parents


@pytest.mark.parametrize(
    ("org_sound", "def_sound", "chosen"),
    [(False, False, "ORG-"), (False, True, "DEF-"), (True, False, "ORG-"), (True, True, "ORG-")],
)
def test_a_rigify_generated_rig_maps_the_bone_set_that_hangs_as_the_roles_do(org_sound, def_sound, chosen) -> None:
    found = detect(shuffled(generated_rigify(org_sound, def_sound), 7))
    assert found.convention == "RIGIFY_GENERATED"
    assert found.roles == {role: chosen + bone for role, bone in bone_maps.RIGIFY.items()} | {"root": "root"}
    assert found.summary() == f"AUTO: found a Rigify-generated rig (its {chosen} bones)"
    if org_sound or def_sound:
        assert found.breaks == () and found.note == ""
    else:  # Rigify's own layout: the spine and the arms hang from different controls
        assert ("spine_01", "clavicle_l") in found.breaks and ("pelvis", "spine_01") in found.breaks
        assert "clavicle_l ('ORG-shoulder.L') does not hang below spine_01 ('ORG-spine.001')" in found.hierarchy_text()
        assert "keyed on its controls" in found.note  # shown only where the rig lacks them


# -- what AUTO leaves alone, and what it cannot find ------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(style=st.sampled_from(sorted(STYLES)), seed=st.integers(0, 2**16), data=st.data())
def test_extra_bones_and_order_never_change_the_map(style: str, seed: int, data) -> None:
    fmt, parts = STYLES[style]
    names = style_names(style)
    base = skeleton(names)
    more = extras(names, fmt, parts)
    chosen = data.draw(st.lists(st.sampled_from(sorted(more)), unique=True, max_size=len(more)))
    with_some = shuffled({**base, **{b: more[b] for b in chosen}}, seed)
    assert detect(with_some).roles == detect(base).roles == names


@settings(max_examples=40, deadline=None)
@given(
    style=st.sampled_from(["mixamo", *sorted(STYLES)]),
    role=st.sampled_from([r for r in REQUIRED_ROLES if r != "spine_01"]),
)
def test_a_missing_role_is_named_with_the_closest_bones(style: str, role: str) -> None:
    """(spine_01 is left out: a DCC rig's next spine bone takes its place, as it should.)"""
    names = table_names(MIXAMO_BARE, "mixamorig:") if style == "mixamo" else style_names(style)
    typo = names[role] + "_old"  # the role's bone, renamed out of every convention
    found = detect(skeleton({**names, role: typo}))
    assert role in found.missing_required and not found.complete
    assert typo in found.closest[role]
    assert f"{role} (closest: " in found.problem() and repr(typo) in found.problem()
    assert found.summary() in found.problem()
    assert {r: b for r, b in found.roles.items() if r in names} == {r: b for r, b in names.items() if r != role}


def test_no_humanoid_at_all() -> None:
    found = bone_maps.detect(["Bone", "Bone.001", "Wheel_FL"], {"Bone": None, "Bone.001": "Bone", "Wheel_FL": "Bone"})
    assert found.convention == "" and found.roles == {}
    assert found.problem().startswith("AUTO: found no known bone naming; it cannot find: pelvis")


def test_read_name_reads_parts_and_sides() -> None:
    read = bone_maps.read_name
    assert (read("LeftForeArm").part, read("LeftForeArm").side) == ("lowerarm", "l")
    assert (read("mixamorig1:RightUpLeg").part, read("mixamorig1:RightUpLeg").side) == ("thigh", "r")
    assert read("spine.003").number == 3 and read("Bip01 L Toe0").part == "ball"
    for not_a_role in (
        "LeftHandIndex1",
        "upperarm_twist_01_l",
        "HeadTop_End",
        "ik_hand_l",
        "hand",
        "head.L",
        "Arm_L_R",
    ):
        assert read(not_a_role) is None, not_a_role


# -- presets, custom maps and the setting -----------------------------------------------------------


def test_choose_presets_custom_and_bad_input() -> None:
    mixamo1 = table_names(MIXAMO_BARE, "mixamorig1:")
    parents = skeleton(mixamo1)
    preset = bone_maps.choose("MIXAMO", list(parents), parents)
    assert preset.roles == mixamo1 and preset.summary() == "Bone map 'MIXAMO'"
    wrong = bone_maps.choose("RIGIFY", list(parents), parents)
    assert wrong.problem().startswith("Bone map 'RIGIFY' cannot find: ")
    assert "hand_l (closest: 'mixamorig1:LeftHand'" in wrong.problem()  # hand.L's closest bone
    custom = bone_maps.choose("CUSTOM", list(parents), parents, custom={"pelvis": "mixamorig1:Hips", "head": ""})
    assert custom.roles == {"pelvis": "mixamorig1:Hips"} and "head (closest: 'mixamorig1:Head'" in custom.problem()
    with pytest.raises(ValueError, match=r"bone_map = 'MANNEQUIN'; allowed: AUTO, FIGHTER, RIGIFY, MIXAMO, CUSTOM"):
        bone_maps.choose("MANNEQUIN", list(parents), parents)


def test_the_hierarchy_decides_nothing_without_parents() -> None:
    names = list(table_names(MIXAMO_BARE, "mixamorig:").values())
    found = bone_maps.detect(names)
    assert found.convention == "MIXAMO" and found.breaks == ()
    assert bone_maps.hierarchy_breaks({"pelvis": "a", "spine_01": "b"}, {"a": None, "b": None}) == (
        ("pelvis", "spine_01"),
    )


def test_detected_roles_make_a_rig_the_strike_accepts() -> None:
    """AUTO's roles on a Mixamo-named copy of the fighter pass the strike's own hierarchy check."""
    rig = fighter_rig()
    rename = {FIGHTER_ROLES[r]: n for r, n in table_names(MIXAMO_BARE, "mixamorig1:").items()}
    names = tuple(rename.get(n, n) for n in rig.names)
    parents = {n: (names[p] if p >= 0 else None) for n, p in zip(names, rig.parents, strict=True)}
    found = bone_maps.detect(names, parents)
    check_rig(Rig(names, rig.parents, rig.heads, rig.tails, rig.rest_rotations, found.roles))
    assert np.all(found.roles[r] in names for r in REQUIRED_ROLES)
