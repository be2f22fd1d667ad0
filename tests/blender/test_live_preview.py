"""Live Preview: its handlers' life cycle, the debounced re-plan, and a bake that writes what it showed.

Blender's ``gpu`` module cannot draw in background mode ("GPU functions for drawing are not available
in background mode"), so the drawing itself is not run here: what it draws (``current_view``: the paths
split at the current frame, the impact, the label) and the colours it takes are.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.blender.test_bake import addon_module, counts  # noqa: E402


@pytest.fixture
def fighter(empty_scene):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    yield bpy.context.view_layer.objects.active
    bpy.context.window_manager.flail_live_preview = False


@pytest.fixture
def preview_module():
    return addon_module("flail_addon.live_preview")


def settle(preview, now: float) -> float:
    """Run the preview's timer past its debounce and until its re-plan is done; returns the new time."""
    module = addon_module("flail_addon.live_preview")
    now += module.DEBOUNCE_S + 0.01
    preview.tick(bpy.context, now)
    if preview.job is not None:
        preview.job.wait(300)
    preview.tick(bpy.context, now)
    return now


def test_turning_it_on_registers_its_handlers_and_off_removes_every_one(fighter, preview_module):
    before = counts()
    assert not preview_module.is_running()
    bpy.context.window_manager.flail_live_preview = True
    assert preview_module.is_running()
    assert preview_module._on_depsgraph_update in bpy.app.handlers.depsgraph_update_post
    assert bpy.app.timers.is_registered(preview_module._tick)
    assert len(preview_module._state.draw_handles) == 2
    bpy.context.window_manager.flail_live_preview = False
    assert not preview_module.is_running()
    assert preview_module.active_preview() is None
    assert counts() == before  # nothing was made in the file


def test_loading_a_file_stops_the_preview(fighter, preview_module):
    bpy.context.window_manager.flail_live_preview = True
    bpy.ops.wm.read_homefile(use_empty=True)
    assert not preview_module.is_running()
    assert not bpy.context.window_manager.flail_live_preview  # the toggle shows it: it stores nothing


@pytest.mark.slow
def test_it_re_plans_once_the_inputs_settle_and_only_when_they_changed(fighter, preview_module):
    bpy.context.window_manager.flail_live_preview = True
    preview = preview_module.active_preview()
    now = settle(preview, time.monotonic())
    first = preview.shown
    assert first is not None and preview.job is None
    view = preview_module.current_view(bpy.context)
    assert view.label.startswith(first.strike().plan.decision.replace("_", " "))
    # a change that is not an input (selection): after the debounce, no re-plan
    preview.note_change(now)
    fighter.select_set(False)
    preview.tick(bpy.context, now + preview_module.DEBOUNCE_S + 0.01)
    assert preview.job is None and preview.shown is first
    # an input the preview cannot plan: the message instead of a stale plan, and the timer keeps going
    fighter.flail_strike.target = None
    preview.note_change(now)
    assert preview.tick(bpy.context, now + preview_module.DEBOUNCE_S + 0.01)
    assert preview.shown is None and "No target" in preview.message
    assert preview_module.current_view(bpy.context) is None
    fighter.flail_strike.target = bpy.data.objects["Fighter_Target"]
    preview.note_change(now)  # what the depsgraph handler does
    now = settle(preview, now)
    first = preview.shown
    assert first is not None
    # the target moves: nothing before the debounce has passed, then one re-plan
    fighter.flail_strike.target.location.x += 0.3
    bpy.context.view_layer.update()
    preview.note_change(now)
    preview.tick(bpy.context, now + 0.5 * preview_module.DEBOUNCE_S)
    assert preview.job is None
    settle(preview, now)
    assert preview.shown is not first and preview.shown.fingerprint != first.fingerprint
    moved = preview.shown.strike()
    assert not np.allclose(moved.hand_path, first.strike().hand_path)


def test_bake_writes_exactly_the_previewed_strike_without_solving_again(fighter, preview_module, monkeypatch):
    bpy.context.window_manager.flail_live_preview = True
    preview = preview_module.active_preview()
    settle(preview, time.monotonic())
    shown = preview.shown.strike()

    def no_second_solve(*args, **kwargs):
        raise AssertionError("the bake solved again instead of taking the preview's plan")

    monkeypatch.setattr(addon_module("flail_addon.bake"), "solve", no_second_solve)
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    action = fighter.animation_data.action
    keys = addon_module("flail_addon.keys")
    curves = {(fc.data_path, fc.array_index): fc for fc in keys.action_fcurves(action, fighter)}
    for b, name in enumerate(shown.bone_names):
        for i in range(4):
            fcurve = curves[(f'pose.bones["{name}"].rotation_quaternion', i)]
            values = np.array([k.co[1] for k in fcurve.keyframe_points])
            assert np.allclose(values, shown.local_quats[:, b, i].astype(np.float32), atol=1e-6), (name, i)
    assert action["flail_impact_frame"] == bpy.context.scene.frame_current + addon_module(
        "flail_addon.bake"
    ).impact_index(shown)


def test_the_previewed_plan_is_not_taken_once_the_inputs_moved_on(fighter, preview_module):
    bpy.context.window_manager.flail_live_preview = True
    preview = preview_module.active_preview()
    settle(preview, time.monotonic())
    inputs = addon_module("flail_addon.bake").prepare(bpy.context, fighter)
    assert preview_module.planned_strike(inputs) is not None
    fighter.flail_strike.target.location.y -= 0.01  # a centimetre: a new plan is needed
    bpy.context.view_layer.update()
    moved = addon_module("flail_addon.bake").prepare(bpy.context, fighter)
    assert preview_module.planned_strike(moved) is None


def test_the_paths_take_the_themes_motion_path_colours(fighter, preview_module):
    before, after, impact = preview_module.path_colours()
    theme = bpy.context.preferences.themes[0].view_3d
    if hasattr(theme, "before_current_frame"):  # 5.0; 4.2's theme has no motion-path colours
        assert before == tuple(theme.before_current_frame) and after == tuple(theme.after_current_frame)
    else:
        assert (before, after) == (preview_module.BEFORE_FRAME, preview_module.AFTER_FRAME)
    assert impact == tuple(theme.vertex_select)
