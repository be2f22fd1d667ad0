"""The quality summary on a baked action, and the report of what Blender plays back against the solver's."""

from __future__ import annotations

import importlib
import json
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Matrix, Vector  # noqa: E402

from tests.blender.ext_tools import MODULE  # noqa: E402
from tests.blender.rigs import to_centimetre_units  # noqa: E402

# How close the read-back values must be: Blender stores the pose in float32 (~1e-7 relative); jerk
# multiplies a third difference of positions by fps³ (27 000 at 30 fps); the chain's particles are rebuilt
# from float32 link midpoints, each carrying the rounding of the links beyond it (~1e-5 of a 4 cm link).
ABS_TOLERANCE = {"deg": 1e-3, "deg/s": 0.05, "m": 1e-5, "-": 2e-4, "m/s": 1e-4, "m/s³": 0.5, "s": 1e-9}
REL_TOLERANCE = 1e-4


def addon_module(name: str):
    """A module of the installed extension (the code a user runs, not this checkout's)."""
    return importlib.import_module(f"{MODULE}.{name}")


@pytest.fixture
def fighter(empty_scene):
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def bake_and_compare(armature):
    """Bake with the operator, read the action back, and compare its report with the Strike's."""
    bake = addon_module("flail_addon.bake")
    report_mod = addon_module("solvers.quality.report")
    strike, _, _ = bake.solve_strike(bpy.context, armature)
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    action = armature.animation_data.action
    names = {m.name for m in report_mod.METRICS}
    assert action["flail_quality"] in ("pass", "fail")
    assert action["flail_worst_metric"] in names
    stored = json.loads(action["flail_quality_metrics"])
    assert set(stored) <= names and "elbow_flexion" in stored

    solver = report_mod.strike_report(strike)
    sample = addon_module("flail_addon.readback").read_motion(bpy.context, armature)
    played = report_mod.motion_report(sample)
    assert sample.frame_count == strike.frame_count and sample.impact == strike.phases["impact"]
    assert [m.name for m in played.metrics] == [m.name for m in solver.metrics]
    for m in solver.metrics:
        back = played[m.name]
        assert back.passed == m.passed, (m.name, m.value, back.value)
        assert back.value == pytest.approx(m.value, rel=REL_TOLERANCE, abs=ABS_TOLERANCE[m.unit]), m.name
        assert stored[m.name][0] == pytest.approx(m.value, rel=1e-5, abs=1e-9), m.name
    assert played.passed == solver.passed and played.quality == action["flail_quality"]
    assert played.worst.name == action["flail_worst_metric"] or played.worst.ratio == pytest.approx(
        solver[action["flail_worst_metric"]].ratio, rel=1e-3
    )
    return strike, action, solver, played


def test_a_bake_carries_its_quality_and_the_played_back_report_agrees(fighter):
    strike, action, solver, played = bake_and_compare(fighter)
    assert strike.plan.decision == "in_place"
    assert action["flail_quality"] == solver.quality
    # the panel shows it
    ui = addon_module("flail_addon.ui")
    assert "flail_quality" in action and callable(ui._draw_last_bake)


@pytest.mark.slow
def test_a_lunge_on_a_turned_centimetre_armature_reads_back_the_same(fighter):
    """A placed, rotated FBX-like armature (0.01 scale) lunging: the solve frame is rebuilt from Blender."""
    target = fighter.flail_strike.target
    to_centimetre_units(fighter)
    placement = Matrix.Translation((1.0, -0.5, 0.0)) @ Matrix.Rotation(math.radians(65.0), 4, "Z")
    fighter.matrix_world = placement @ fighter.matrix_world
    target.location = placement @ Vector((0.35, -2.0, 0.0))  # 2 m ahead, a little left: one lunge
    bpy.context.view_layer.update()
    strike, _, solver, played = bake_and_compare(fighter)
    assert strike.plan.decision == "lunge"
    assert played["foot_slide"].value == pytest.approx(solver["foot_slide"].value, abs=1e-5)
    assert played["pelvis_jerk"].value > 100.0  # the body travels: the lunge is in the read-back motion
    np.testing.assert_allclose(played.details["hand_peak_minus_impact_s"], solver.details["hand_peak_minus_impact_s"])
