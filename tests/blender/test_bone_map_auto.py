"""The AUTO bone map in Blender, with the default settings: a Mixamo-named rig and the Rigify metarig bake
and say which convention was found (the action, Check Rig, the batch report); a Rigify-generated rig is
recognised and refused saying why; a role AUTO cannot find is named with the bones closest to it."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

from solvers.scene import bone_maps  # noqa: E402
from tests.blender.ext_tools import MODULE  # noqa: E402
from tests.blender.rigs import PREFIX, mixamo_rig, select_only  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def addon_module(name: str):
    return importlib.import_module(f"{MODULE}.flail_addon.{name}")


def aim(armature, distance: float = 1.6) -> None:
    target = bpy.data.objects.new("Target", None)
    bpy.context.scene.collection.objects.link(target)
    target.location = armature.matrix_world.translation + Vector((0.0, -distance, 0.0))
    armature.flail_strike.target = target
    select_only(armature)


def bake(armature):
    assert armature.flail_strike.bone_map == "AUTO"  # nothing chosen: the default
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    return armature.animation_data.action


def test_the_setting_defaults_to_auto_and_keeps_the_numbers_files_stored(empty_scene):
    prop = bpy.types.Object.bl_rna.properties["flail_strike"].fixed_type.properties["bone_map"]
    assert prop.default == "AUTO"
    assert [item.identifier for item in prop.enum_items] == list(bone_maps.CHOICES)
    # a .blend stores the number: those of the maps before AUTO are the ones they had
    assert {i.identifier: i.value for i in prop.enum_items} == {
        "AUTO": 4,
        "FIGHTER": 0,
        "RIGIFY": 1,
        "MIXAMO": 2,
        "CUSTOM": 3,
    }


@pytest.mark.slow
def test_a_mixamo_rig_bakes_with_the_default_map_and_says_so(empty_scene):
    armature = mixamo_rig()
    aim(armature)
    found = f"AUTO: found Mixamo (prefix '{PREFIX}')"
    level, message = addon_module("operators").rig_check(armature)
    assert level == "INFO" and message.startswith(f"{found}: all required roles found"), message
    action = bake(armature)
    assert action["flail_bone_map"] == found
    assert f"{PREFIX}RightHand" in action["flail_bones"] and f"{PREFIX}LeftHandIndex1" not in action["flail_bones"]
    # the keys move the mapped hand where the solver put it
    strike, _, _ = addon_module("bake").solve_strike(bpy.context, armature)
    index = addon_module("bake").impact_index(strike)
    bpy.context.scene.frame_set(action["flail_impact_frame"])
    hand = armature.matrix_world @ armature.pose.bones[f"{PREFIX}RightHand"].head
    assert (Vector(strike.hand_path[index]) - hand).length < 1e-3


def test_the_rigify_metarig_bakes_with_the_default_map_and_says_so(rigify_metarig):
    metarig = rigify_metarig
    aim(metarig)
    level, message = addon_module("operators").rig_check(metarig)
    assert level == "INFO" and message.startswith("AUTO: found the Rigify metarig: all required roles found"), message
    action = bake(metarig)
    assert action["flail_bone_map"] == "AUTO: found the Rigify metarig"
    assert "hand.R" in action["flail_bones"]


def test_a_missing_role_is_named_with_the_closest_bones(empty_scene):
    armature = mixamo_rig(renamed={"hand_r": f"{PREFIX}RightHand_old"})
    aim(armature)
    actions = len(bpy.data.actions)
    expected = (
        rf"AUTO: found Mixamo \(prefix '{PREFIX}'\), but it cannot find: hand_r \(closest: '{PREFIX}RightHand_old'"
    )
    with pytest.raises(RuntimeError, match=expected):
        bpy.ops.flail.bake_strike()
    assert len(bpy.data.actions) == actions
    level, message = addon_module("operators").rig_check(armature)
    assert level == "WARNING" and f"hand_r (closest: '{PREFIX}RightHand_old'" in message


@pytest.mark.slow
def test_a_rigify_generated_rig_is_recognised_and_baked_on_its_controls(rigify_metarig):
    """Its ORG bones carry the roles; the strike is keyed on the controls an animator edits, none on ORG,
    MCH or DEF bones. Without its controls it is refused, saying which."""
    bpy.ops.pose.rigify_generate()
    rig = bpy.context.view_layer.objects.active
    assert rig.name == "rig" and len(rig.data.bones) > 500
    aim(rig)
    level, message = addon_module("operators").rig_check(rig)
    assert level == "INFO", message
    assert message.startswith("AUTO: found a Rigify-generated rig (its ORG- bones): all required roles found")
    assert "keyed on its" in message and "FK/IK controls" in message
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    action = rig.animation_data.action
    keyed = {c.data_path.split('"')[1] for c in addon_module("keys").action_fcurves(action, rig)}
    assert {"torso", "upper_arm_fk.R", "hand_fk.R", "foot_ik.L", "upper_arm_parent.R"} <= keyed
    assert not any(name.startswith(("ORG-", "MCH-", "DEF-")) for name in keyed), sorted(keyed)

    bpy.ops.object.mode_set(mode="EDIT")
    rig.data.edit_bones["torso"].name = "body_main"  # a rig edited after generating: no torso control
    bpy.ops.object.mode_set(mode="OBJECT")
    level, message = addon_module("operators").rig_check(rig)
    assert level == "WARNING" and "must hang below" in message and "lacks some of them (torso" in message
    actions = len(bpy.data.actions)
    with pytest.raises(
        RuntimeError, match=r"AUTO: found a Rigify-generated rig \(its ORG- bones\): rig: .* hang below"
    ):
        bpy.ops.flail.bake_strike()
    assert len(bpy.data.actions) == actions


BATCH = """
[[strike]]
name = "flagged"
target = [0.0, -1.6, 0.0]

[[strike]]
name = "own_map"
target = [0.0, -1.6, 0.0]
[strike.parameters]
bone_map = "RIGIFY"
"""


@pytest.mark.slow
def test_bake_py_takes_bone_map_and_reports_what_it_found(empty_scene, tmp_path):
    """scripts/bake.py on a saved Mixamo rig: its default AUTO names what it found in the report;
    --bone-map sets the map, a batch entry's own bone_map wins over it."""
    armature = mixamo_rig()
    aim(armature)
    blend = tmp_path / "mixamo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "home"))

    def run(*args: str) -> tuple[subprocess.CompletedProcess, dict]:
        out = tmp_path / f"out{len(list(tmp_path.glob('out*')))}"
        proc = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "bake.py"), "--blend", str(blend), "--out", str(out), *args],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            cwd=str(tmp_path),
        )
        report = out / "strikes_report.json"
        assert report.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
        return proc, {e["name"]: e for e in json.loads(report.read_text())}

    proc, report = run("--target", "0", "-1.6", "0")
    assert proc.returncode == 0, proc.stderr
    assert report["strike_01"]["bone_map"] == f"AUTO: found Mixamo (prefix '{PREFIX}')"
    assert f"AUTO: found Mixamo (prefix '{PREFIX}')" in proc.stdout  # the progress line says it too

    batch = tmp_path / "batch.toml"
    batch.write_text(BATCH)
    proc, report = run("--batch", str(batch), "--bone-map", "mixamo")
    assert proc.returncode == 1  # the RIGIFY strike fails
    assert report["flagged"]["bone_map"] == "Bone map 'MIXAMO'"
    assert report["own_map"]["error"].startswith("Bone map 'RIGIFY' cannot find: ")

    bad = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bake.py"), "--target", "0", "-1.6", "0", "--out", str(tmp_path)]
        + ["--bone-map", "MANNEQUIN"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=str(tmp_path),
    )
    assert bad.returncode == 2 and "--bone-map" in bad.stderr and "AUTO" in bad.stderr
