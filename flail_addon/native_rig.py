"""Blender's own way to the same strike, for the benchmarks to measure against: the built-in fighter with an
IK constraint (and a pole) on the striking arm following the strike's hand path, evaluated frame by frame
and baked with Bake Action (``nla.bake``). Nothing here is part of a bake, and the extension's package
leaves it out (blender_manifest.toml), as it leaves out ``solvers.bench``."""

from __future__ import annotations

import bpy
import numpy as np

from ..solvers.bench.clock import per_frame_ms, timed
from ..solvers.strike import Strike
from . import keys

__all__ = ["fresh_fighter", "native_ik_bake"]


def fresh_fighter() -> bpy.types.Object:
    """An empty file with the add-on's built-in fighter in it (the add-on registered), its armature active."""
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def native_ik_bake(strike: Strike, repeats: int) -> dict:
    """The user's way: IK with a pole on the arm, following ``strike``'s hand path over its frames, timed
    evaluated frame by frame and baked with Bake Action (in a fresh file: the open one is replaced)."""
    armature = fresh_fighter()
    scene = bpy.context.scene
    frames = strike.frame_count
    scene.frame_start, scene.frame_end = 1, frames
    goal = bpy.data.objects.new("IKGoal", None)
    pole = bpy.data.objects.new("IKPole", None)
    for obj in (goal, pole):
        scene.collection.objects.link(obj)
    pole.location = (-0.5, 0.6, 1.0)
    frame_numbers = np.arange(1, frames + 1, dtype=float)
    action = keys.assign_new_action(goal, "IKGoalPath")
    keys.write_channels(
        action, goal, keys.object_channels(frame_numbers, strike.hand_path, np.tile([1.0, 0, 0, 0], (frames, 1)))
    )
    ik = armature.pose.bones["lowerarm_r"].constraints.new("IK")
    ik.target, ik.pole_target, ik.chain_count, ik.pole_angle = goal, pole, 2, -1.5708
    for name in ("spine_01", "spine_02", "spine_03"):
        track = armature.pose.bones[name].constraints.new("DAMPED_TRACK")
        track.target, track.track_axis, track.influence = goal, "TRACK_Y", 0.1

    def evaluate() -> None:
        for f in range(1, frames + 1):
            scene.frame_set(f)

    evaluation = timed(evaluate, repeats)
    hand = armature.pose.bones["hand_r"]
    off = []  # how closely the rig follows: its wrist against the hand path, before any bake (each bake keys the
    for f in range(1, frames + 1):  # constrained pose, and the next one's constraints act on top of those keys)
        scene.frame_set(f)
        off.append(float(np.linalg.norm(np.array(armature.matrix_world @ hand.head) - strike.hand_path[f - 1])))
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj == armature)
    bpy.context.view_layer.objects.active = armature

    def bake_action() -> None:
        bpy.ops.nla.bake(frame_start=1, frame_end=frames, only_selected=False, visual_keying=True, bake_types={"POSE"})

    bake = timed(bake_action, repeats)
    return {
        "frames": frames,
        "bones": len(armature.pose.bones),
        "hand_off_path_m": {"median": float(np.median(off)), "max": max(off)},
        "evaluate_ms_per_frame": per_frame_ms(evaluation, frames),
        "bake_action_ms": {k: v * 1000 for k, v in bake.items() if k != "repeats"},
        "bake_action_ms_per_frame": per_frame_ms(bake, frames),
    }
