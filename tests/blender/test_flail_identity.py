"""Which flail is the fighter's, and where it sits: found by a pointer to its fighter (not the fighter's
name), in the striking hand as the solver holds it, at the size it was built with.

The fist tests bake a strike on several rigs and follow the handle and the chain frame by frame.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Matrix, Vector  # noqa: E402

from tests.blender import rigs  # noqa: E402
from tests.blender.ext_tools import MODULE  # noqa: E402

GRIP_TOLERANCE = 0.01  # m: the handle's grip from the solver's, at every frame
TIP_TOLERANCE = 0.002  # m: the chain's first link from the handle's tip, at every frame


def addon_module(name: str):
    return importlib.import_module(f"{MODULE}.flail_addon.{name}")


def counts() -> dict[str, int]:
    return {kind: len(getattr(bpy.data, kind)) for kind in ("objects", "meshes", "collections", "actions")}


@pytest.fixture
def fighter(empty_scene):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def parts_of(armature) -> dict:
    return addon_module("ownership").flail_parts(armature)


def select_only(objects, active) -> None:
    view_layer = bpy.context.view_layer
    for obj in view_layer.objects:
        obj.select_set(obj in objects)
    view_layer.objects.active = active


def flail_objects(armature) -> list:
    return [o for objs in parts_of(armature).values() for o in objs]


# -- identity ------------------------------------------------------------------------------------------


def test_renaming_the_fighter_keeps_its_flail(fighter):
    head = parts_of(fighter)["head"][0]
    fighter.name = "Hero"
    before = counts()["objects"]
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert counts()["objects"] == before  # no second flail
    assert parts_of(fighter)["head"] == [head] and head.animation_data.action is not None


def test_duplicating_fighter_and_flail_together_gives_the_copy_its_own_flail(fighter):
    """Shift+D of the whole fighter: Blender points the copied parts at the copied armature."""
    original = flail_objects(fighter)
    select_only(list(fighter.users_collection[0].objects), fighter)
    assert bpy.ops.object.duplicate() == {"FINISHED"}
    copy = bpy.context.view_layer.objects.active
    assert copy != fighter and copy.type == "ARMATURE"
    copied = flail_objects(copy)
    assert len(copied) == len(original) == 12 and not set(copied) & set(original)
    assert flail_objects(fighter) == original
    assert parts_of(copy)["handle"][0].parent == copy
    before = counts()["objects"]
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert counts()["objects"] == before
    assert all(o.animation_data is None or o.animation_data.action is None for o in parts_of(fighter)["link"])


def test_a_second_flail_of_one_fighter_is_refused_naming_both(fighter):
    """Shift+D of the flail alone makes another flail of the same fighter: which to key is the user's call."""
    select_only(flail_objects(fighter), parts_of(fighter)["handle"][0])
    assert bpy.ops.object.duplicate() == {"FINISHED"}
    select_only([fighter], fighter)
    before = counts()
    with pytest.raises(RuntimeError, match=r"has 2 flails \(handles Fighter_Handle, Fighter_Handle.001\)"):
        bpy.ops.flail.bake_strike()
    assert counts() == before


def test_a_flail_marked_by_an_earlier_version_is_found_and_marked_anew(fighter):
    """Files from before the pointer name the fighter in a string and record no sizes."""
    ownership = addon_module("ownership")
    parts = flail_objects(fighter)
    for obj in parts:
        del obj[ownership.OWNER]
        assert obj[ownership.OWNER_NAME] == fighter.name
    handle = parts_of(fighter)["handle"][0]
    for key in addon_module("fighter").BUILT_SIZES.values():
        del handle[key]
    assert len(flail_objects(fighter)) == 12
    before = counts()["objects"]
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert counts()["objects"] == before
    assert all(obj[ownership.OWNER] == fighter for obj in parts)
    assert handle["flail_built_chain_length"] == pytest.approx(0.4)


@pytest.mark.slow
@pytest.mark.parametrize(
    "setting, value, label",
    [("handle_length", 0.6, "Handle Length"), ("chain_length", 0.8, "Chain Length"), ("link_count", 3, "Link Count")],
)
def test_a_size_other_than_the_built_flail_is_refused_naming_the_setting(fighter, setting, value, label):
    setattr(fighter.flail_strike, setting, value)
    before = counts()
    with pytest.raises(RuntimeError, match=rf"{label}.* is {value}.* but the flail was built with"):
        bpy.ops.flail.bake_strike()
    assert counts() == before


def test_ensure_flail_changes_nothing_when_it_refuses(fighter):
    """The bake calls ensure_flail before any key; when it refuses, it must not have changed a thing."""
    fighter_mod, props = addon_module("fighter"), addon_module("properties")
    handle = parts_of(fighter)["handle"][0]
    fighter.flail_strike.chain_length = 0.8
    placed = (handle.parent_bone, handle.matrix_basis.copy())
    before = counts()
    with pytest.raises(addon_module("scene_io").SceneError, match="Chain Length"):
        fighter_mod.ensure_flail(fighter, "l", props.weapon_from(fighter.flail_strike))
    assert counts() == before and (handle.parent_bone, handle.matrix_basis) == placed


def test_ensure_flail_on_a_rig_that_cannot_hold_one_creates_nothing(empty_scene):
    armature = bpy.data.objects.new("Bare", bpy.data.armatures.new("Bare"))
    empty_scene.collection.objects.link(armature)
    props = addon_module("properties")
    before = counts()
    with pytest.raises(addon_module("scene_io").SceneError, match="cannot hold a flail"):
        addon_module("fighter").ensure_flail(armature, "r", props.weapon_from(armature.flail_strike))
    assert counts() == before


def test_a_missing_part_is_refused_naming_what_is_left(fighter):
    bpy.data.objects.remove(parts_of(fighter)["head"][0])
    before = counts()
    with pytest.raises(RuntimeError, match=r"missing its head: delete the rest of it .*\(what is left: Fighter_Handle"):
        bpy.ops.flail.bake_strike()
    assert counts() == before


def test_the_bake_and_the_rigid_body_chain_refuse_an_incomplete_flail_alike(fighter):
    """One rule for a whole flail (``ownership.check_complete``): a chain short of the links it was built
    with is refused by the bake and by the rigid-body chain, with the same words."""
    bpy.data.objects.remove(parts_of(fighter)["link"][-1])
    message = r"missing its links \(it has links numbered 0, 1, 2, 3, 4, 5, 6, 7, 8\): delete the rest of it"
    before = counts()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.flail.bake_strike()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.flail.build_rigid_chain()
    assert counts() == before


# -- the flail in the fist ------------------------------------------------------------------------------


def bake_and_follow(armature) -> tuple[float, float]:
    """Bake the armature's strike; the largest distance over its frames of the handle's grip from the
    solver's grip, and of the chain's first link from the handle's tip."""
    strike, weapon, _ = addon_module("bake").solve_strike(bpy.context, armature)  # what the bake solves
    scene = bpy.context.scene
    start = scene.frame_current
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    parts = parts_of(armature)
    (handle,), first_link = parts["handle"], parts["link"][0]
    half_link = weapon.chain_length / weapon.link_count / 2
    grip_error = tip_gap = 0.0
    for f in range(strike.frame_count):
        scene.frame_set(start + f)
        grip = np.array(handle.matrix_world.translation)
        tip = handle.matrix_world @ Vector((0.0, weapon.handle_length, 0.0))
        top = first_link.matrix_world @ Vector((0.0, -half_link, 0.0))  # a link's +Y runs down the chain
        grip_error = max(grip_error, float(np.linalg.norm(grip - strike.socket_path[f])))
        tip_gap = max(tip_gap, (top - tip).length, float(np.linalg.norm(np.array(tip) - strike.handle_tip[f])))
    return grip_error, tip_gap


def pose_away_from_rest(armature, bone: str) -> None:
    """The user's own pose on the rig when baking: the flail must still be built from the rest pose."""
    pose_bone = armature.pose.bones[bone]
    pose_bone.rotation_mode = "XYZ"
    pose_bone.rotation_euler = (0.6, -0.4, 0.9)
    bpy.context.view_layer.update()


@pytest.mark.slow
@pytest.mark.parametrize("sides", ["R", "L", "LR"], ids=["right", "left", "left-then-right"])
def test_the_flail_is_in_the_fist_of_the_built_in_fighter(fighter, sides):
    for side in sides:
        fighter.flail_strike.strike_side = side
        grip_error, tip_gap = bake_and_follow(fighter)
        assert grip_error < GRIP_TOLERANCE and tip_gap < TIP_TOLERANCE, (side, grip_error, tip_gap)
        handle = parts_of(fighter)["handle"][0]
        assert handle.parent_bone == f"weapon_{side.lower()}"
    assert len(flail_objects(fighter)) == 12  # one flail, moved from hand to hand


def aim_target(armature, distance: float = 1.5) -> bpy.types.Object:
    """An empty on the ground ``distance`` in front of the armature (its −Y), set as its target."""
    front = armature.matrix_world.to_3x3().normalized() @ Vector((0.0, -1.0, 0.0))
    front.z = 0.0
    target = bpy.data.objects.new("Target", None)
    bpy.context.scene.collection.objects.link(target)
    target.location = armature.matrix_world.translation + distance * front.normalized()
    armature.flail_strike.target = target
    select_only([armature], armature)
    return target


@pytest.mark.slow
def test_the_flail_is_in_the_fist_of_a_rigify_metarig(rigify_metarig):
    metarig = rigify_metarig
    metarig.flail_strike.bone_map = "RIGIFY"
    aim_target(metarig)
    pose_away_from_rest(metarig, "forearm.R")
    grip_error, tip_gap = bake_and_follow(metarig)
    assert grip_error < GRIP_TOLERANCE and tip_gap < TIP_TOLERANCE, (grip_error, tip_gap)
    assert parts_of(metarig)["handle"][0].parent_bone == "hand.R"


def mixamo_rig(scale: float, turn_deg: float) -> bpy.types.Object:
    """The Mixamo skeleton (``rigs.mixamo_rig``) modelled in 1/``scale`` units (an FBX from a centimetre
    scene: bones in cm, object scale 0.01), turned about Z."""
    armature = rigs.mixamo_rig(prefix="mixamorig:")
    rigs.transform_bones(armature, Matrix.Scale(1.0 / scale, 4))
    armature.matrix_world = (
        Matrix.Translation((0.7, -0.4, 0.0)) @ Matrix.Rotation(math.radians(turn_deg), 4, "Z") @ Matrix.Scale(scale, 4)
    )
    bpy.context.view_layer.update()
    armature.flail_strike.bone_map = "MIXAMO"
    return armature


@pytest.mark.slow
def test_the_flail_is_in_the_fist_of_a_turned_mixamo_rig_in_centimetres(empty_scene):
    armature = mixamo_rig(scale=0.01, turn_deg=40.0)
    aim_target(armature)
    pose_away_from_rest(armature, "mixamorig:RightForeArm")
    grip_error, tip_gap = bake_and_follow(armature)
    assert grip_error < GRIP_TOLERANCE and tip_gap < TIP_TOLERANCE, (grip_error, tip_gap)
    assert parts_of(armature)["handle"][0].parent_bone == "mixamorig:RightHand"
