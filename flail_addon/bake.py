"""Baking a strike: read the scene, call the solvers, write a new action and key the flail.

What the user could have got wrong is checked before anything is created; whatever fails after that
is rolled back (``transaction.all_or_nothing``), so a failed bake leaves the scene as it was. The one
gap is a Rigid Body bake that fails half-way through building the chain: docs/design.md says what stays.
"""

from __future__ import annotations

import contextlib
import hashlib
import pickle
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import bpy
import numpy as np

from ..solvers.chain.links import link_frames
from ..solvers.connected_bones import keys_for_connected
from ..solvers.footwork import strike_footwork
from ..solvers.head_first import plan_head_first_strike
from ..solvers.params import StrikeParams, Target, Weapon
from ..solvers.request import StrikeRequest
from ..solvers.rig import Rig, continuous_hemisphere
from ..solvers.rigify_controls import Follower
from ..solvers.rotation_modes import identity_values, quats_from_matrices, still_quats
from ..solvers.strike import Strike, impact_index
from . import keys, rigid_chain, rigify_bake
from .fighter import ensure_flail
from .ownership import (
    BONE_MAP,
    fighter_and_flail,
    is_baked,
    mark_replaced,
    push_to_nla,
    read_record,
    replaced_by_bake,
)
from .ownership import write_record as _record
from .properties import strike_params_from, weapon_from
from .scene_io import (
    SceneError,
    bone_map,
    check_armature,
    read_target,
    solver_rig,
    world_matrix,
)
from .transaction import all_or_nothing

# Blender's timeline (MINAFRAME..MAXFRAME): keys beyond it collapse, markers are clamped.
FIRST_FRAME = bpy.types.Scene.bl_rna.properties["frame_current"].hard_min
LAST_FRAME = bpy.types.Scene.bl_rna.properties["frame_current"].hard_max


@dataclass
class BakeResult:
    action: bpy.types.Action
    strike: Strike
    frame_start: int
    chain_actions: list


@dataclass(frozen=True)
class SolverInputs:
    """Everything the solver needs, read from the scene; pure data, so it can be solved on another thread."""

    rig: Rig
    weapon: Weapon
    target: Target
    world: np.ndarray
    params: StrikeParams
    followers: tuple[Follower, ...] = ()  # a Rigify-generated rig's controls, keyed instead of its bones
    bone_map: str = ""  # which bone map found the bones (``BoneMap.summary``): the strike's record keeps it


def scene_fps(scene) -> float:
    """The scene's frame rate as Blender plays it: fps / fps_base (the 23.98 preset: 24 / 1.001)."""
    return scene.render.fps / scene.render.fps_base


def prepare(context, armature) -> SolverInputs:
    """Every input the solver needs, or a SceneError naming what is wrong. Creates nothing."""
    check_armature(armature)
    settings = armature.flail_strike
    target = settings.target
    if target is None:
        raise SceneError("No target: pick the object to strike at in the Flail panel (Target)")
    if target == armature:
        raise SceneError("The target must be another object, not the fighter itself")
    mapped = bone_map(settings, armature)  # resolved once: the roles, what is missing, which map found them
    if not mapped.complete:
        raise SceneError(mapped.problem())
    try:  # the solvers' validation of the rig, the target and the settings names the value and its range
        rig, follow = solver_rig(armature, mapped)
        return SolverInputs(
            rig=rig,
            weapon=weapon_from(settings),
            target=read_target(target),
            world=world_matrix(armature),
            params=strike_params_from(settings, scene_fps(context.scene)),
            followers=follow,
            bone_map=mapped.summary(),
        )
    except SceneError:
        raise
    except ValueError as error:
        raise SceneError(str(error)) from error


def fingerprint(inputs: SolverInputs) -> str:
    """A digest of everything the bake read: equal digests, equal strikes (the solver is deterministic)."""
    return hashlib.sha256(pickle.dumps(inputs, protocol=4)).hexdigest()


class _SolvedStrikes:
    """The last few strikes solved, by the fingerprint of their inputs: baking the same inputs again (after
    an undo, a Clear, a batch's repeat) keys the same strike without solving it again."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._strikes: OrderedDict[str, Strike] = OrderedDict()
        self._lock = threading.Lock()  # the modal bake and the live preview solve on worker threads

    def get(self, key: str) -> Strike | None:
        with self._lock:
            strike = self._strikes.get(key)
            if strike is not None:
                self._strikes.move_to_end(key)
            return strike

    def put(self, key: str, strike: Strike) -> None:
        with self._lock:
            self._strikes[key] = strike
            self._strikes.move_to_end(key)
            while len(self._strikes) > self.size:
                self._strikes.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._strikes.clear()


SOLVED = _SolvedStrikes(size=16)  # a strike's arrays are well under a megabyte


def solve(inputs: SolverInputs, progress: Callable[[int, int], None] | None = None) -> Strike:
    """The aimed strike for ``inputs``; touches no Blender data, so it may run on a worker thread.
    Inputs solved before (by their fingerprint) give the same strike at once."""
    key = fingerprint(inputs)
    strike = SOLVED.get(key)
    if strike is None:
        strike = _aimed_strike(inputs, progress)
        SOLVED.put(key, strike)
    return strike


def _aimed_strike(inputs: SolverInputs, progress: Callable[[int, int], None] | None) -> Strike:
    try:
        request = StrikeRequest(inputs.rig, inputs.weapon, inputs.target, inputs.world, inputs.params, strike_footwork)
        return plan_head_first_strike(request, progress=progress)
    except SceneError:
        raise
    except ValueError as error:
        raise SceneError(str(error)) from error


def _key_armature(
    context, armature, strike, inputs: SolverInputs, frames: np.ndarray, name: str
) -> tuple[bpy.types.Action, tuple[str, ...]]:
    """A new action keying each bone in the rotation mode it already has (a user's Euler bones stay Euler),
    and the bones it keys: the mapped bones, or a Rigify-generated rig's controls."""
    if inputs.followers:
        channels, bone_names = rigify_bake.control_channels(
            context, armature, inputs.rig, inputs.followers, strike, frames
        )
    else:
        connected = {bone.name for bone in armature.data.bones if bone.use_connect}
        bone_names, quats, locations = keys_for_connected(strike, connected)  # Blender ignores their locations
        modes = [armature.pose.bones[bone_name].rotation_mode for bone_name in bone_names]
        channels = keys.pose_bone_channels(bone_names, frames, quats, locations, modes=modes)
    animation = armature.animation_data
    replaced = animation.action if animation else None
    users_action = replaced_by_bake(replaced) if is_baked(replaced) else replaced
    action = keys.assign_new_action(armature, name)
    mark_replaced(action, users_action)
    keys.write_channels(action, armature, channels)
    return action, bone_names


def _key_chain(parts: dict, strike: Strike, frames: np.ndarray, name: str) -> list:
    """Key the link and head objects from the solver's chain (Solver mode)."""
    links, (head,) = parts["link"], parts["head"]
    centres, rotations = link_frames(strike.chain)

    keyed = []
    for i, obj in enumerate(links):
        quats = quats_from_matrices(rotations[:, i])
        keyed.append((obj, _key_object(obj, frames, centres[:, i], quats, f"{name}_{obj.name}")))
    head_quats = still_quats(len(frames))
    keyed.append((head, _key_object(head, frames, strike.chain.positions[:, -1], head_quats, f"{name}_{head.name}")))
    return keyed


def _key_object(obj, frames, locations, quats, name) -> bpy.types.Action:
    obj.parent = None
    obj.rotation_mode = "QUATERNION"
    obj.scale = (1.0, 1.0, 1.0)
    action = keys.assign_new_action(obj, name)
    keys.write_channels(action, obj, keys.object_channels(frames, locations, continuous_hemisphere(quats)))
    return action


def solve_strike(context, armature, progress=None) -> tuple[Strike, Weapon, StrikeParams]:
    """The Strike for the armature's settings (creates nothing); SceneError when the inputs are wrong.
    ``progress(done, most)`` hears how far the aim is (candidate strikes simulated)."""
    inputs = prepare(context, armature)
    return solve(inputs, progress), inputs.weapon, inputs.params


def enter_object_mode(context) -> tuple[str, str]:
    """Switch to Object Mode; returns (active object's name, the mode it was in) for :func:`return_to_mode`.

    Edit Mode keeps its bone changes out of the armature until it is left, and the rigid-body chain is
    built by operators that need Object Mode; an animator usually presses Bake in Pose Mode.
    """
    active = context.view_layer.objects.active
    mode = active.mode if active is not None else "OBJECT"
    if mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    return (active.name if active is not None else "", mode)


def return_to_mode(context, saved: tuple[str, str]) -> None:
    """Back to the mode the user was in, if the same object is still active."""
    name, mode = saved
    active = context.view_layer.objects.active
    if mode != "OBJECT" and active is not None and active.name == name:
        bpy.ops.object.mode_set(mode=mode)


@contextlib.contextmanager
def object_mode(context) -> Iterator[None]:
    """Work in Object Mode, then go back to the mode the user was in (Pose, Edit, ...)."""
    saved = enter_object_mode(context)
    try:
        yield
    finally:
        return_to_mode(context, saved)


def bake_strike(
    context,
    armature,
    progress: Callable[[int, int], None] | None = None,
    planned: Callable[[SolverInputs], Strike | None] | None = None,
) -> BakeResult:
    """Solve and key one strike on ``armature``; raises SceneError (nothing changed) when it cannot.
    ``planned(inputs)`` may hand over a strike already solved from exactly these inputs (the live
    preview's), which is then keyed as it is."""
    with object_mode(context):
        inputs = prepare(context, armature)
        strike_start_frame(context.scene, armature.flail_strike)  # a start off the timeline fails at once
        strike = planned(inputs) if planned is not None else None
        if strike is None:
            strike = solve(inputs, progress)
        return write_strike(context, armature, strike, inputs)


def strike_start_frame(scene, settings, frame_count: int = 1) -> int:
    """Where the strike starts on the timeline; a SceneError when its frames do not fit in Blender's
    (with ``frame_count`` 1, before the solve: the start alone)."""
    start = scene.frame_current if settings.use_current_frame else settings.start_frame
    latest = LAST_FRAME - frame_count + 1
    if not FIRST_FRAME <= start <= latest:
        what = "the current frame" if settings.use_current_frame else "Start Frame"
        raise SceneError(
            f"{what} = {start} is out of range: the strike's {frame_count} frames must fit on Blender's "
            f"timeline; allowed range: {FIRST_FRAME} to {latest}"
        )
    return start


def write_strike(context, armature, strike: Strike, inputs: SolverInputs) -> BakeResult:
    """Key a strike solved from ``inputs`` on ``armature`` and its flail: all of it, or (SceneError) nothing
    at all."""
    weapon, params = inputs.weapon, inputs.params
    if strike.plan.decision == "out_of_reach":
        raise SceneError(f"Nothing baked: {strike.plan.reason}")
    settings = armature.flail_strike
    scene = context.scene
    start = strike_start_frame(scene, settings, strike.frame_count)
    frames = start + np.arange(strike.frame_count, dtype=float)
    name = f"Flail_{params.strike_type}_{settings.target.name}"
    keys_chain = settings.chain_mode == "SOLVER" and strike.chain is not None
    with all_or_nothing(context, fighter_and_flail(armature)):
        parts = None
        if keys_chain or settings.chain_mode == "RIGID_BODY":
            # before any key: its rest is the rig's, as the bake read it
            parts = ensure_flail(armature, strike.strike_side, weapon, inputs.rig, inputs.world)
        action, keyed = _key_armature(context, armature, strike, inputs, frames, name)
        _record(action, strike, start, keyed)
        action[BONE_MAP] = inputs.bone_map  # the panel's and the report's
        chain_actions = _key_chain(parts, strike, frames, name) if keys_chain else []
        if settings.chain_mode == "RIGID_BODY":
            end = int(start + strike.frame_count - 1)
            try:
                rigid_chain.build_rigid_chain(context, armature, settings.chain_quality, int(start), end)
            except (ValueError, RuntimeError) as error:
                raise SceneError(f"the rigid-body chain could not be built: {error}") from error
        marker = scene.timeline_markers.new(f"{action.name} impact", frame=int(start + impact_index(strike)))
        marker.select = False
        if settings.push_to_nla:
            push_to_nla(armature, action)
            for obj, chain_action in chain_actions:
                push_to_nla(obj, chain_action)
    return BakeResult(action, strike, start, chain_actions)


def _reset_pose(armature, bone_names) -> None:
    """The rest pose for ``bone_names``, each in its own rotation mode."""
    for bone_name in bone_names:
        bone = armature.pose.bones.get(bone_name)
        if bone is not None:
            setattr(bone, keys.rotation_path(bone.rotation_mode), identity_values(bone.rotation_mode))
            bone.location = (0.0, 0.0, 0.0)


def clear_strike(armature) -> int:
    """Take the baked strike off the fighter and its flail: only actions a bake made (by their mark), which
    stay with a fake user; the fighter gets back the action of the user's that the first bake replaced."""
    count = 0
    for obj in fighter_and_flail(armature):
        animation = obj.animation_data
        action = animation.action if animation else None
        if not is_baked(action):
            continue
        if obj.type == "ARMATURE":
            record = read_record(action)
            _reset_pose(obj, record.bones if record is not None else [])
        action.use_fake_user = True
        animation.action = replaced_by_bake(action)
        count += 1
    return count
