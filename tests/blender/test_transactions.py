"""A bake completes or leaves the scene as it was: data-blocks, the rig's action, rotation modes, the mode.

Each failing case asserts the message the user reads (never a traceback) and a scene unchanged down to the
rotation modes; the succeeding ones assert that the user's own work (Euler keys, their action, Pose Mode)
is kept.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tests.blender.test_bake import addon_module, counts, evaluated_hand, solve_like_the_operator  # noqa: E402


@pytest.fixture
def fighter(empty_scene):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def scene_state(armature) -> dict:
    """What a failed bake must leave as it was."""
    animation = armature.animation_data
    return {
        **counts(),
        "action": animation.action.name if animation and animation.action else None,
        "modes": {b.name: b.rotation_mode for b in armature.pose.bones},
        "fake_users": {a.name: a.use_fake_user for a in bpy.data.actions},
        "mode": bpy.context.mode,
        "active": bpy.context.view_layer.objects.active.name,
        "flail": sorted(
            (o.name, tuple(round(v, 6) for v in o.matrix_world.translation))
            for o in bpy.data.objects
            if o.get("flail_role") in {"handle", "link", "head"}
        ),
    }


def user_euler_action(armature, bones=("upperarm_r", "lowerarm_r", "spine_01")) -> bpy.types.Action:
    """An animator's own action: a few bones in Euler XYZ / ZXY, keyed over frames 1-20."""
    action = bpy.data.actions.new("MyEulerWave")
    armature.animation_data_create().action = action
    for k, name in enumerate(bones):
        bone = armature.pose.bones[name]
        bone.rotation_mode = "XYZ" if k % 2 == 0 else "ZXY"
        for frame, angle in ((1, 0.0), (10, 0.6), (20, -0.3)):
            bone.rotation_euler = (angle, 0.5 * angle, -angle)
            bone.keyframe_insert("rotation_euler", frame=frame)
    return action


def posed_matrices(armature, frame: int) -> dict[str, np.ndarray]:
    bpy.context.scene.frame_set(frame)
    return {b.name: np.array(b.matrix) for b in armature.pose.bones}


def _fail_after_the_keys(monkeypatch):
    """A failure after the armature is keyed and the flail built: the net must undo all of it."""
    bake = addon_module("flail_addon.bake")

    def broken_record(*args, **kwargs):
        raise RuntimeError("the disk is on fire")

    monkeypatch.setattr(bake, "_record", broken_record)


def test_a_failure_after_the_first_key_leaves_nothing(fighter, monkeypatch):
    user_euler_action(fighter)
    before = scene_state(fighter)
    _fail_after_the_keys(monkeypatch)
    with pytest.raises(RuntimeError, match="disk is on fire.*details in the console"):
        bpy.ops.flail.bake_strike()
    assert scene_state(fighter) == before


def test_a_failure_on_a_rig_without_a_flail_removes_the_flail_it_built(empty_scene, monkeypatch):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    fighter = bpy.context.view_layer.objects.active
    for obj in [o for o in bpy.data.objects if o.get("flail_role") in {"handle", "link", "head"}]:
        bpy.data.objects.remove(obj)
    before = scene_state(fighter)
    _fail_after_the_keys(monkeypatch)
    with pytest.raises(RuntimeError, match="disk is on fire"):
        bpy.ops.flail.bake_strike()
    assert scene_state(fighter) == before


def test_a_start_frame_beyond_the_timeline_is_refused_with_its_range(fighter):
    settings = fighter.flail_strike
    settings.use_current_frame = False
    settings.start_frame = 2147483647
    before = scene_state(fighter)
    with pytest.raises(RuntimeError, match=r"Start Frame = 2147483647 is out of range.*allowed range: -1048574 to"):
        bpy.ops.flail.bake_strike()
    assert scene_state(fighter) == before
    settings.start_frame = 1048574 - 20  # the strike's last frames would fall off the end
    with pytest.raises(RuntimeError, match="must fit on Blender's timeline"):
        bpy.ops.flail.bake_strike()
    assert scene_state(fighter) == before


def test_the_flail_not_matching_the_weapon_settings_is_refused_before_any_change(fighter):
    """Links changed in the Weapon panel after the flail was built: refused by name, nothing changes."""
    fighter.flail_strike.link_count = 3
    before = scene_state(fighter)
    with pytest.raises(RuntimeError, match="Link Count is 3 but the flail was built with 10") as error:
        bpy.ops.flail.bake_strike()
    assert "Traceback" not in str(error.value)
    assert scene_state(fighter) == before


def test_a_users_rotation_modes_are_kept_and_play_the_strike_and_clear_gives_their_action_back(fighter):
    """Euler (two orders) and axis-angle bones are keyed in their own mode, the strike plays as solved, and
    Clear puts back the user's own action (not an earlier bake), which plays as before."""
    mine = user_euler_action(fighter)
    fighter.pose.bones["hand_r"].rotation_mode = "AXIS_ANGLE"
    played = {f: posed_matrices(fighter, f) for f in (1, 7, 15)}
    modes = {b.name: b.rotation_mode for b in fighter.pose.bones}
    strike = solve_like_the_operator(fighter)
    bpy.context.scene.frame_set(1)
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert {b.name: b.rotation_mode for b in fighter.pose.bones} == modes
    keys = addon_module("flail_addon.keys")
    paths = {fc.data_path for fc in keys.action_fcurves(fighter.animation_data.action, fighter)}
    assert {'pose.bones["upperarm_r"].rotation_euler', 'pose.bones["hand_r"].rotation_axis_angle'} <= paths
    assert 'pose.bones["upperarm_r"].rotation_quaternion' not in paths
    index = addon_module("flail_addon.bake").impact_index(strike)
    for frame in (0, index // 2, index):
        bpy.context.scene.frame_set(1 + frame)
        assert np.linalg.norm(evaluated_hand(fighter) - strike.hand_path[frame]) < 1e-3
        socket = fighter.matrix_world @ fighter.pose.bones["weapon_r"].head
        assert np.linalg.norm(np.array(socket) - strike.socket_path[frame]) < 1e-3
    bpy.context.scene.frame_set(1)
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}  # a second bake replaces the first, not mine
    assert bpy.ops.flail.clear_strike() == {"FINISHED"}
    assert fighter.animation_data.action == mine
    for frame, matrices in played.items():
        now = posed_matrices(fighter, frame)
        assert max(np.abs(now[name] - m).max() for name, m in matrices.items()) < 1e-6, frame


def test_clear_never_takes_a_users_action_by_its_name(fighter):
    action = bpy.data.actions.new("Flail_my_own_take")
    fighter.animation_data_create().action = action
    assert bpy.ops.flail.clear_strike() == {"FINISHED"}
    assert fighter.animation_data.action == action


def test_bake_from_pose_mode_in_rigid_body_mode_works_and_returns_to_pose_mode(fighter):
    fighter.flail_strike.chain_mode = "RIGID_BODY"
    fighter.flail_strike.chain_quality = "LOW"
    bpy.ops.object.mode_set(mode="POSE")
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert bpy.context.mode == "POSE"
    assert fighter.animation_data.action is not None
    assert bpy.context.scene.rigidbody_world is not None


@pytest.mark.slow
def test_bake_from_edit_mode_reads_the_edited_bones_and_returns_to_edit_mode(fighter):
    """Edit Mode keeps bone edits out of the armature until it is left: the bake must see them."""
    bpy.ops.object.mode_set(mode="EDIT")
    bones = fighter.data.edit_bones
    along = (bones["lowerarm_r"].tail - bones["lowerarm_r"].head).normalized() * 0.03
    for name in ("hand_r", "weapon_r"):  # a longer forearm: the hand and its socket move out 3 cm
        bones[name].head += along
        bones[name].tail += along
    bones["lowerarm_r"].tail += along
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert bpy.context.mode == "EDIT_ARMATURE"
    bpy.ops.object.mode_set(mode="OBJECT")
    strike = solve_like_the_operator(fighter)  # from the edited bones, as the bake should have read them
    index = addon_module("flail_addon.bake").impact_index(strike)
    bpy.context.scene.frame_set(1 + index)
    assert np.linalg.norm(evaluated_hand(fighter) - strike.hand_path[index]) < 1e-3


@pytest.mark.parametrize(
    "breakage, message",
    [
        (lambda a: setattr(a.flail_strike, "target", None), "No target"),
        (lambda a: setattr(a.flail_strike.target, "location", (0.0, -40.0, 0.0)), "reach"),
    ],
)
def test_bake_chain_reports_the_inner_bakes_errors(fighter, breakage, message):
    for mode in ("SOLVER", "RIGID_BODY"):
        fighter.flail_strike.chain_mode = mode
        breakage(fighter)
        bpy.context.view_layer.update()
        before = scene_state(fighter)
        with pytest.raises(RuntimeError, match=message) as error:
            bpy.ops.flail.bake_chain()
        assert "details in the console" not in str(error.value)
        assert scene_state(fighter) == before


def test_a_cancelled_bake_stops_early_and_changes_nothing(fighter):
    job_module = addon_module("flail_addon.job")
    addon_module("flail_addon.bake").SOLVED.clear()  # a real solve, to be stopped
    fighter.flail_strike.target.location = (0.9, -1.9, 0.0)  # a lunge: a long search
    bpy.context.view_layer.update()
    before = scene_state(fighter)
    job = job_module.BakeJob(bpy.context, fighter)
    job.start()
    while job.done == 0 and job.running:
        time.sleep(0.01)
    job.cancel()
    job.wait(30)
    outcome = job.poll(bpy.context)
    assert outcome.cancelled and "nothing was changed" in outcome.message
    assert job._solve.stopped_early  # the search itself stopped, before it had a strike
    assert scene_state(fighter) == before


@pytest.mark.slow
def test_the_background_job_bakes_exactly_what_the_operator_bakes(fighter):
    job_module = addon_module("flail_addon.job")
    job = job_module.BakeJob(bpy.context, fighter)
    job.start()
    job.wait(300)
    outcome = job.poll(bpy.context)
    assert outcome.result is not None and not outcome.cancelled
    addon_module("flail_addon.bake").SOLVED.clear()  # the operator solves afresh
    keys = addon_module("flail_addon.keys")
    first = {
        (fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
        for fc in keys.action_fcurves(outcome.result.action, fighter)
    }
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    second = {
        (fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
        for fc in keys.action_fcurves(fighter.animation_data.action, fighter)
    }
    assert first == second


def _framerate_preset_files() -> list[str]:
    found = []
    for folder in bpy.utils.preset_paths("framerate"):
        found += [str(p) for p in sorted(Path(folder).glob("*.py")) if p.stem.replace(".", "").isdigit()]
    return found


def _bounded_fields():
    props = addon_module("flail_addon.properties")
    return [
        s for s in props.STRIKE_FIELDS + props.WEAPON_FIELDS if s.unit not in ("choice", "bool") and s.min is not None
    ]


@pytest.mark.slow
@settings(max_examples=5, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(data=st.data())
def test_any_panel_bound_at_any_frame_rate_preset_bakes_reports_or_cancels_cleanly(empty_scene, data):
    """A field at its float32 min or max, at a frame-rate preset: the bake finishes, or names what is wrong,
    or (when it runs long) is cancelled; every way but the first leaves the scene as it was."""
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    armature = bpy.context.view_layer.objects.active
    spec = data.draw(st.sampled_from(_bounded_fields()), label="field")
    bound = data.draw(st.sampled_from([spec.min, spec.max]), label="bound")
    preset = data.draw(st.sampled_from(_framerate_preset_files()), label="frame rate")
    exec(compile(Path(preset).read_text(), preset, "exec"), {})
    settings_ = armature.flail_strike
    if spec.optional:
        setattr(settings_, f"use_{spec.name}", True)
    value = (bound, *spec.default[1:]) if isinstance(spec.default, tuple) else bound
    setattr(settings_, spec.name, value)
    before = scene_state(armature)
    job_module = addon_module("flail_addon.job")
    scene_error = addon_module("flail_addon.scene_io").SceneError
    try:
        job = job_module.BakeJob(bpy.context, armature)
        job.start()
        job.wait(8.0)
        if job.running:
            job.cancel()
            job.wait(60)
        outcome = job.poll(bpy.context)
    except scene_error as error:
        text = str(error)
        assert "allowed range" in text or "must" in text or "reach" in text or "Link" in text, text
        assert scene_state(armature) == before
        return
    if outcome.cancelled:
        assert scene_state(armature) == before
    else:
        assert outcome.result.action == armature.animation_data.action
        assert math.isfinite(outcome.result.action["flail_miss_m"])


@pytest.mark.parametrize(
    "setting, value, message",
    [
        ("chain_length", math.inf, r"chain_length = .* allowed range: 0\.05 to 3\.0"),
        ("link_count", 100, "link_count = 100 .* allowed range: 2 to 64"),
        ("head_mass", 0.0, r"head_mass = 0\.0 .* allowed range: 0\.1 to 10\.0"),
        ("height", 3.0, r"height = 3\.0 .* allowed range: 1\.0 to 2\.5"),
    ],
)
def test_add_fighter_refuses_what_it_would_have_clamped(empty_scene, setting, value, message):
    before = counts()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.flail.add_fighter(**{setting: value})
    assert counts() == before
