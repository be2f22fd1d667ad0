"""Baking a strike in Blender: the keys reproduce the solver's strike on any placement of any rig."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Matrix, Vector  # noqa: E402

from tests.blender.ext_tools import MODULE  # noqa: E402
from tests.blender.rigs import to_centimetre_units  # noqa: E402


def addon_module(name: str):
    """A module of the installed extension (the code a user runs, not this checkout's)."""
    return importlib.import_module(f"{MODULE}.{name}")


def counts() -> dict[str, int]:
    return {
        "objects": len(bpy.data.objects),
        "actions": len(bpy.data.actions),
        "meshes": len(bpy.data.meshes),
        "collections": len(bpy.data.collections),
        "markers": len(bpy.context.scene.timeline_markers),
    }


@pytest.fixture
def fighter(empty_scene):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def solve_like_the_operator(armature):
    """The Strike the operator computes, from the same inputs (the solver is deterministic)."""
    strike, _, _ = addon_module("flail_addon.bake").solve_strike(bpy.context, armature)
    return strike


def evaluated_hand(armature, bone: str = "hand_r") -> np.ndarray:
    pose_bone = armature.pose.bones[bone]
    return np.array(armature.matrix_world @ pose_bone.head)


def bake_and_check(armature, hand_bone="hand_r", check_head=True):
    strike = solve_like_the_operator(armature)
    frame_start = bpy.context.scene.frame_current
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    action = armature.animation_data.action
    index = addon_module("flail_addon.bake").impact_index(strike)
    impact = frame_start + index
    assert action["flail_impact_frame"] == impact
    bpy.context.scene.frame_set(impact)
    hand = evaluated_hand(armature, hand_bone)
    expected = strike.hand_path[index]
    assert np.linalg.norm(hand - expected) < 1e-3
    if check_head and strike.chain is not None:
        head = next(
            o for o in bpy.data.objects if o.get("flail_role") == "head" and o.get("flail_owner") == armature.name
        )
        head_pos = np.array(head.matrix_world.translation)
        assert np.linalg.norm(head_pos - strike.chain.positions[index, -1]) < 1e-3
        target = np.array(armature.flail_strike.target.matrix_world.translation)
        assert strike.contact_point is not None or strike.miss_m is not None
        assert strike.miss_m < 0.05, (strike.miss_m, head_pos, target)
    return strike, action


@pytest.mark.slow
def test_bake_on_the_built_in_fighter(fighter):
    strike, action = bake_and_check(fighter)
    assert action.name.startswith("Flail_side_swing_")
    for key in ("flail_decision", "flail_zone", "flail_impact_frame"):
        assert key in action
    markers = [m for m in bpy.context.scene.timeline_markers if m.frame == action["flail_impact_frame"]]
    assert markers


@pytest.mark.parametrize(
    "placement, centimetres",
    [
        (Matrix.Translation((2.0, -1.0, 0.0)), False),
        (Matrix.Translation((0.5, 3.0, 0.0)) @ Matrix.Rotation(math.radians(70), 4, "Z"), False),
        (Matrix.Translation((-1.0, 0.5, 0.0)) @ Matrix.Rotation(math.radians(-120), 4, "Z"), True),
    ],
    ids=["moved", "moved-rotated", "rotated-fbx-0.01"],
)
@pytest.mark.slow
def test_bake_with_the_armature_placed_anywhere(fighter, placement, centimetres):
    target = fighter.flail_strike.target
    offset = fighter.matrix_world.inverted() @ target.matrix_world.translation
    if centimetres:
        to_centimetre_units(fighter)
    fighter.matrix_world = placement @ fighter.matrix_world
    target.location = placement @ offset
    bpy.context.view_layer.update()
    strike, _ = bake_and_check(fighter)
    assert tuple(strike.bone_names) and strike.plan.decision == "in_place"


@pytest.mark.slow
def test_rebake_is_identical_and_ten_bakes_leave_ten_actions(fighter):
    before_objects = len(bpy.data.objects)
    actions = []
    solved = addon_module("flail_addon.bake").SOLVED
    for k in range(10):
        if k in (0, 9):
            solved.clear()  # the first and the last bake solve afresh: the solver, not its cache, is compared
        assert bpy.ops.flail.bake_strike() == {"FINISHED"}
        actions.append(fighter.animation_data.action)
    assert len({a.name for a in actions}) == 10
    assert len(bpy.data.objects) == before_objects
    keys = addon_module("flail_addon.keys")
    first = [np.array([p.co[:] for p in fc.keyframe_points]) for fc in keys.action_fcurves(actions[0], fighter)]
    last = [np.array([p.co[:] for p in fc.keyframe_points]) for fc in keys.action_fcurves(actions[-1], fighter)]
    assert len(first) == len(last) and all(np.array_equal(a, b) for a, b in zip(first, last, strict=True))
    assert all(a.use_fake_user for a in actions[:-1])


@pytest.mark.slow
def test_a_rebake_of_the_same_inputs_reuses_the_solve_and_any_change_solves_again(fighter, monkeypatch):
    bake = addon_module("flail_addon.bake")
    bake.SOLVED.clear()
    calls = []
    real = bake._aimed_strike
    monkeypatch.setattr(bake, "_aimed_strike", lambda *args: calls.append(1) or real(*args))
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert len(calls) == 1
    # the cache's key: any change of what the solver reads is another strike
    keys = {bake.fingerprint(bake.prepare(bpy.context, fighter))}
    fighter.flail_strike.target.location.x += 0.001  # a millimetre
    bpy.context.view_layer.update()
    keys.add(bake.fingerprint(bake.prepare(bpy.context, fighter)))
    fighter.flail_strike.windup_time += 0.01
    keys.add(bake.fingerprint(bake.prepare(bpy.context, fighter)))
    fighter.flail_strike.head_mass += 0.1
    keys.add(bake.fingerprint(bake.prepare(bpy.context, fighter)))
    fighter.location.z += 0.001
    bpy.context.view_layer.update()
    keys.add(bake.fingerprint(bake.prepare(bpy.context, fighter)))
    last = bake.fingerprint(bake.prepare(bpy.context, fighter))
    assert len(keys) == 5 and bake.fingerprint(bake.prepare(bpy.context, fighter)) == last  # reading is stable


def test_saved_file_reopens_with_the_action(fighter, tmp_path):
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    name = fighter.animation_data.action.name
    impact = fighter.animation_data.action["flail_impact_frame"]
    path = tmp_path / "baked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    armature = bpy.data.objects[fighter.name] if False else next(o for o in bpy.data.objects if o.type == "ARMATURE")
    action = armature.animation_data.action
    assert action.name == name and action["flail_impact_frame"] == impact
    assert action["flail_decision"] in {"in_place", "lunge", "step_back"}
    keys = addon_module("flail_addon.keys")
    assert sum(len(fc.keyframe_points) for fc in keys.action_fcurves(action, armature)) > 100


def test_undo_after_a_bake_restores_the_scene(fighter):
    bpy.ops.ed.undo_push(message="before bake")
    before = counts()
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Bake Strike")
    assert counts() != before
    bpy.ops.ed.undo()
    assert counts() == before
    armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    assert armature.animation_data is None or armature.animation_data.action is None


def _no_target(armature):
    armature.flail_strike.target = None


def _missing_bone(armature):
    armature.flail_strike.bone_map = "RIGIFY"


def _target_inside(armature):
    armature.flail_strike.target.matrix_world.translation = armature.matrix_world.translation


def _bad_parameter(armature):
    armature.flail_strike.use_swing_angle = True
    armature.flail_strike.swing_angle = 500.0


def _out_of_reach(armature):
    armature.flail_strike.target.location = armature.matrix_world.translation + Vector((0.0, -40.0, 0.0))


@pytest.mark.parametrize(
    "breakage, message",
    [
        (_no_target, "target"),
        (_missing_bone, "cannot find"),
        (_target_inside, "inside"),
        (_bad_parameter, "swing_angle"),
        (_out_of_reach, "reach"),
    ],
)
def test_errors_report_and_change_nothing(fighter, breakage, message, capsys):
    breakage(fighter)
    bpy.context.view_layer.update()
    before = counts()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.flail.bake_strike()
    assert counts() == before


def test_no_armature_active(fighter):
    bpy.context.view_layer.objects.active = fighter.flail_strike.target
    before = counts()
    with pytest.raises(RuntimeError, match="armature"):
        bpy.ops.flail.bake_strike()
    assert counts() == before


def test_bake_on_rigify_metarig(rigify_metarig):
    metarig = rigify_metarig
    bpy.ops.object.empty_add(location=(0.0, -1.5, 0.0))
    target = bpy.context.view_layer.objects.active
    bpy.context.view_layer.objects.active = metarig
    metarig.flail_strike.target = target
    metarig.flail_strike.bone_map = "RIGIFY"
    assert bpy.ops.flail.check_rig() == {"FINISHED"}
    bake_and_check(metarig, hand_bone="hand.R")
    parts = [o for o in bpy.data.objects if o.get("flail_owner") == metarig.name]
    assert {o["flail_role"] for o in parts} >= {"handle", "link", "head"}


# Zone angles whose bounds the ordering right_min < front_min <= 0 <= front_max < left_max may refuse on its
# own (with its own message), next to the other angles' defaults.
ZONE_ANGLES = {"front_min_angle", "front_max_angle", "left_max_angle", "right_min_angle"}


def test_every_bound_of_the_panel_is_accepted_as_blender_stores_it(fighter):
    """Blender stores the panel's floats as float32 (0.3 reads back as 0.30000001192092896): each field's
    documented min and max, set in the panel, is accepted (as the bound itself where float32 overshoots)."""
    props = addon_module("flail_addon.properties")
    settings = fighter.flail_strike
    weapon_fields = {s.name for s in props.WEAPON_FIELDS}
    checked = []
    for spec in props.STRIKE_FIELDS + props.WEAPON_FIELDS:
        if spec.unit in ("choice", "bool") or spec.min is None:
            continue
        build = props.weapon_from if spec.name in weapon_fields else lambda s: props.strike_params_from(s, 30.0)
        before = getattr(settings, spec.name)
        before = tuple(before) if isinstance(spec.default, tuple) else before
        if spec.optional:
            setattr(settings, f"use_{spec.name}", True)
        for bound in (spec.min, spec.max):
            value = (bound, *spec.default[1:]) if isinstance(spec.default, tuple) else bound
            setattr(settings, spec.name, value)
            try:
                solved = build(settings)
            except ValueError as error:
                assert spec.name in ZONE_ANGLES and "must be ordered" in str(error), (spec.name, bound, error)
                continue
            stored = getattr(solved, spec.name)
            stored = stored[0] if isinstance(stored, tuple) else stored
            # the bound itself where float32 put it outside the range, else the float32 value (inside)
            assert spec.min <= stored <= spec.max and np.float32(stored) == np.float32(bound), (spec.name, stored)
            checked.append(spec.name)
        setattr(settings, spec.name, before)
        if spec.optional:
            setattr(settings, f"use_{spec.name}", False)
    assert {"crouch", "strike_time", "head_radius", "head_mass", "twist_shares", "total_time"} <= set(checked)
    settings.crouch = 0.3
    assert settings.crouch != 0.3 and props.strike_params_from(settings, 30.0).crouch == 0.3  # the case
    # the operator's own limits are the weapon's: the largest head builds a fighter
    assert bpy.ops.flail.add_fighter(head_radius=0.3, head_mass=10.0) == {"FINISHED"}
    added = bpy.context.view_layer.objects.active
    assert added != fighter and added.flail_strike.head_radius == pytest.approx(0.3)
    assert props.weapon_from(added.flail_strike).head_radius == 0.3


def _framerate_presets() -> dict[str, str]:
    """Blender's frame-rate presets (name → file) from 23.98 up: the ones near the solver's range."""
    presets = {}
    for folder in bpy.utils.preset_paths("framerate"):
        for path in sorted(Path(folder).glob("*.py")):
            try:
                rate = float(path.stem)
            except ValueError:
                continue  # Custom
            if rate >= 23.0:
                presets[path.stem] = str(path)
    return presets


@pytest.mark.slow
def test_blender_frame_rate_presets_are_accepted_and_a_23_98_bake_works(fighter):
    bake = addon_module("flail_addon.bake")
    props = addon_module("flail_addon.properties")
    scene = bpy.context.scene
    presets = _framerate_presets()
    assert {"23.98", "24", "25", "29.97", "30", "50", "59.94", "60", "120", "240"} <= set(presets)
    for name, path in presets.items():
        exec(compile(Path(path).read_text(), path, "exec"), {})  # as the Frame Rate menu runs it
        fps = bake.scene_fps(scene)
        assert fps == pytest.approx(float(name), abs=0.01), name
        assert props.strike_params_from(fighter.flail_strike, fps).fps == fps, name
    exec(compile(Path(presets["23.98"]).read_text(), presets["23.98"], "exec"), {})
    assert (scene.render.fps, scene.render.fps_base) == (24, pytest.approx(1.001))
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    action = fighter.animation_data.action
    fps = scene.render.fps / scene.render.fps_base
    times = props.strike_params_from(fighter.flail_strike, fps).phase_times
    assert action["flail_frame_count"] == round(sum(times) * fps) + 1
    assert action["flail_decision"] == "in_place"
