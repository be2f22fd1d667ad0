"""The add-on's batch bake (flail_addon.batch), in this process: what scripts/bake.py runs for each batch."""

from __future__ import annotations

import importlib

import pytest

bpy = pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE  # noqa: E402


@pytest.fixture
def fighter(empty_scene):
    """The built-in fighter, added as a user adds it, in a scene of its own."""
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def addon_module(name: str):
    """A module of the installed extension (the code a user runs, not this checkout's)."""
    return importlib.import_module(f"{MODULE}.{name}")


@pytest.mark.slow
def test_a_batch_stacks_its_strikes_on_the_nla_and_skips_a_bad_one(fighter):
    batch_file, batch = addon_module("solvers.batch_file"), addon_module("flail_addon.batch")
    strikes = batch_file.parse_batch(
        {
            "gap_frames": 5,
            "strike": [
                {"name": "own target"},  # the fighter's own target, 1.5 m in front
                {"name": "bad", "parameters": {"swing_angle": 1e40}},
                {"name": "by_position", "target": [0.0, -1.5, 0.0]},  # the same place: the same strike
            ],
        }
    )
    objects = {o.name for o in bpy.data.objects}
    lines = []
    entries = batch.bake_batch(bpy.context, strikes, fighter, first_frame=1, log=lines.append)

    first, bad, third = entries
    assert set(bad) == {"name", "error"} and "swing_angle" in bad["error"]
    assert first["name"] == "own_target" and first["frames"][0] == 1
    assert third["frames"][0] == first["frames"][1] + 1 + 5  # the failed strike took no frames
    assert (third["decision"], third["impact_frame"] - third["frames"][0]) == (
        first["decision"],
        first["impact_frame"] - first["frames"][0],
    )
    tracks = fighter.animation_data.nla_tracks
    assert [t.name for t in tracks] == ["own_target", "by_position"]
    assert all(s.extrapolation == "NOTHING" and s.action.name == s.name for t in tracks for s in t.strips)
    assert fighter.animation_data.action is None
    assert {o.name for o in bpy.data.objects} - objects == {"by_position_Target", "by_position_TargetBody"}
    assert fighter.flail_strike.start_frame == 1 and not fighter.flail_strike.use_swing_angle  # as it was
    assert lines[1].startswith("bake: [2/3] bad: FAILED: ") and len(lines) == 3
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, third["frames"][1])


@pytest.mark.slow
def test_the_strikes_in_a_file_are_found_by_their_record(fighter):
    batch_file, batch = addon_module("solvers.batch_file"), addon_module("flail_addon.batch")
    ownership = addon_module("flail_addon.ownership")
    batch.bake_batch(bpy.context, batch_file.Batch([batch_file.StrikeSpec("one", "one")]), fighter, log=print)
    (found,) = ownership.scene_strikes(bpy.context.scene)
    assert (found.name, found.track, found.armature) == ("one", "one", fighter)
    assert found.target == fighter.flail_strike.target and found.first <= found.impact <= found.follow_end
    assert batch.existing_strikes(bpy.context.scene) == ({"one"}, found.last)
