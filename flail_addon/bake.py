"""Baking a strike: read the scene, call the solvers, write a new action and key the flail.

Everything the user could have got wrong is checked before anything is created, so a failed bake
leaves the scene exactly as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..solvers.aim import best_aimed_strike
from ..solvers.chain import link_frames
from ..solvers.footwork import strike_footwork
from . import keys, rigid_chain
from .fighter import ensure_flail
from .properties import strike_params_from, weapon_from
from .scene_io import (
    SceneError,
    check_armature,
    flail_parts,
    missing_roles,
    read_rig,
    read_target,
    role_map,
    world_matrix,
)


@dataclass
class BakeResult:
    action: bpy.types.Action
    strike: object
    frame_start: int
    chain_actions: list


def scene_fps(scene) -> float:
    """The scene's frame rate as Blender plays it: fps / fps_base (the 23.98 preset: 24 / 1.001)."""
    return scene.render.fps / scene.render.fps_base


def prepare(context, armature):
    """Every input the solver needs, or a SceneError naming what is wrong. Creates nothing."""
    check_armature(armature)
    settings = armature.flail_strike
    target = settings.target
    if target is None:
        raise SceneError("No target: pick the object to strike at in the Flail panel (Target)")
    if target == armature:
        raise SceneError("The target must be another object, not the fighter itself")
    missing = missing_roles(settings, armature)
    if missing:
        raise SceneError(f"Bone map '{settings.bone_map}' cannot find: {', '.join(missing)}")
    rig = read_rig(armature, role_map(settings, armature))
    params = strike_params_from(settings, scene_fps(context.scene))
    weapon = weapon_from(settings)
    return rig, weapon, read_target(target), world_matrix(armature), params


def _key_armature(armature, strike, frames: np.ndarray, name: str) -> bpy.types.Action:
    for bone_name in strike.bone_names:
        armature.pose.bones[bone_name].rotation_mode = "QUATERNION"
    action = keys.assign_new_action(armature, name)
    channels = keys.pose_bone_channels(strike.bone_names, frames, strike.local_quats, strike.local_locations)
    keys.write_channels(action, armature, channels)
    return action


def _key_chain(armature, strike, frames: np.ndarray, name: str, weapon) -> list:
    """Key the link and head objects from the solver's chain (Solver mode)."""
    parts = ensure_flail(armature, strike.strike_side, weapon)
    links, (head,) = parts["link"], parts["head"]
    centres, rotations = link_frames(strike.chain)
    if centres.shape[1] != len(links):
        raise SceneError(
            f"The flail has {len(links)} links but the weapon settings say {centres.shape[1]}: "
            "set Links in the Weapon panel to match"
        )
    from scipy.spatial.transform import Rotation

    keyed = []
    for i, obj in enumerate(links):
        quats = Rotation.from_matrix(rotations[:, i]).as_quat()[:, [3, 0, 1, 2]]
        keyed.append((obj, _key_object(obj, frames, centres[:, i], quats, f"{name}_{obj.name}")))
    head_quats = np.tile([1.0, 0.0, 0.0, 0.0], (len(frames), 1))
    keyed.append((head, _key_object(head, frames, strike.chain.positions[:, -1], head_quats, f"{name}_{head.name}")))
    return keyed


def _key_object(obj, frames, locations, quats, name) -> bpy.types.Action:
    obj.parent = None
    obj.rotation_mode = "QUATERNION"
    obj.scale = (1.0, 1.0, 1.0)
    action = keys.assign_new_action(obj, name)
    keys.write_channels(action, obj, keys.object_channels(frames, locations, _continuous(quats)))
    return action


def _continuous(quats: np.ndarray) -> np.ndarray:
    """Flip quaternions into one hemisphere frame to frame, so linear keys never spin the long way."""
    q = np.array(quats, dtype=float)
    for f in range(1, len(q)):
        if np.dot(q[f], q[f - 1]) < 0:
            q[f] = -q[f]
    return q


def impact_index(strike) -> int:
    """The frame (from the strike's first) where the head meets the target, else the planned impact."""
    return int(strike.impact_frame if getattr(strike, "impact_frame", None) is not None else strike.phases["impact"])


def _record(action, strike, frame_start: int) -> None:
    plan = strike.plan
    action["flail_decision"] = plan.decision
    action["flail_zone"] = plan.zone
    action["flail_impact_frame"] = int(frame_start + impact_index(strike))
    if getattr(strike, "miss_m", None) is not None:
        action["flail_miss_m"] = float(strike.miss_m)
    if getattr(strike, "head_speed", None) is not None:
        action["flail_head_speed"] = float(strike.head_speed)
    action["flail_frame_start"] = int(frame_start)
    action["flail_frame_count"] = int(strike.frame_count)
    action["flail_bones"] = list(strike.bone_names)
    from ..solvers.quality.report import strike_report  # the motion-quality summary the panel shows

    report = strike_report(strike)
    action["flail_quality"] = report.quality
    action["flail_worst_metric"] = report.worst.name if report.worst else ""
    action["flail_quality_metrics"] = report.summary_json()
    if getattr(strike, "aim_point", None) is not None:  # E, so a read-back report measures the same miss
        action["flail_aim_point"] = [float(v) for v in strike.aim_point]


def _push_to_nla(obj, action) -> None:
    animation = obj.animation_data
    track = animation.nla_tracks.new()
    track.name = action.name
    strip = track.strips.new(action.name, int(action.frame_range[0]), action)
    strip.name = action.name
    animation.action = None


def solve_strike(context, armature, progress=None):
    """The Strike for the armature's settings (creates nothing); SceneError when the inputs are wrong.
    ``progress(done, most)`` hears how far the aim's search is (candidate strikes simulated)."""
    try:
        rig, weapon, target, world, params = prepare(context, armature)
        strike = best_aimed_strike(rig, weapon, target, world, params, footwork=strike_footwork, progress=progress)
        return strike, weapon, params
    except SceneError:
        raise
    except ValueError as error:  # the solvers' validation: names the parameter and the allowed range
        raise SceneError(str(error)) from error


def bake_strike(context, armature, progress=None) -> BakeResult:
    """Solve and key one strike on ``armature``; raises SceneError (nothing changed) when it cannot."""
    strike, weapon, params = solve_strike(context, armature, progress)
    if strike.plan.decision == "out_of_reach":
        raise SceneError(f"Nothing baked: {strike.plan.reason}")
    settings = armature.flail_strike
    scene = context.scene
    start = scene.frame_current if settings.use_current_frame else settings.start_frame
    frames = start + np.arange(strike.frame_count, dtype=float)
    name = f"Flail_{params.strike_type}_{settings.target.name}"
    action = _key_armature(armature, strike, frames, name)
    _record(action, strike, start)
    chain_actions = []
    if settings.chain_mode == "SOLVER" and getattr(strike, "chain", None) is not None:
        chain_actions = _key_chain(armature, strike, frames, name, weapon)
    elif settings.chain_mode == "RIGID_BODY":
        ensure_flail(armature, strike.strike_side, weapon)
        end = int(start + strike.frame_count - 1)
        try:
            rigid_chain.build_rigid_chain(context, armature, settings.chain_quality, int(start), end)
        except (ValueError, RuntimeError) as error:
            raise SceneError(f"the rigid-body chain could not be built: {error}") from error
    marker = scene.timeline_markers.new(f"{action.name} impact", frame=int(start + impact_index(strike)))
    marker.select = False
    if settings.push_to_nla:
        _push_to_nla(armature, action)
        for obj, chain_action in chain_actions:
            _push_to_nla(obj, chain_action)
    return BakeResult(action, strike, start, chain_actions)


def clear_strike(armature) -> int:
    """Unassign the fighter's and its flail's baked strike actions (they stay, with a fake user)."""
    count = 0
    owners = [armature] + [o for objs in flail_parts(armature).values() for o in objs]
    for obj in owners:
        animation = obj.animation_data
        action = animation.action if animation else None
        if action is None or "flail_decision" not in action and not action.name.startswith("Flail_"):
            continue
        for bone_name in action.get("flail_bones", []):
            bone = obj.pose.bones.get(bone_name)
            if bone is not None:
                bone.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
                bone.location = (0.0, 0.0, 0.0)
        action.use_fake_user = True
        animation.action = None
        count += 1
    return count
