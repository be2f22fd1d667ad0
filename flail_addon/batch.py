"""Baking a batch of strikes one after another on the timeline, as scripts/bake.py does: each strike on
the shared fighter, a new one or one named in the file, at a position, an object or the fighter's own
target, named after the strike, stacked on the NLA, and reported. A strike that fails is taken back and
reported, and the others are baked.

Ctrl-C (``INTERRUPTS``, which the command line installs) stops the run between strikes, and waits for a
Blender operator to return: an operator turns an exception into a printed traceback, and the glTF
exporter's bare ``except:`` clauses swallow it.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import bpy

from ..solvers.batch_file import EXTRA_PARAMETERS, NEW_FIGHTER_OPERATOR, Batch, StrikeSpec
from ..solvers.phases import phase_frames
from ..solvers.quality.chain import chain_length_error
from ..solvers.scene.fighter_rig import FIGHTER_HEIGHT
from ..solvers.validation import same_float32
from . import bake, ownership
from .fighter import build_target
from .properties import STRIKE_FIELDS, WEAPON_FIELDS, strike_params_from
from .transaction import all_or_nothing

TARGETS_COLLECTION = "Flail Targets"


class StrikeError(Exception):
    """One strike cannot be baked; it is reported and skipped."""


class Interrupts:
    """Ctrl-C (SIGINT) stops the run. Outside Blender's operators it raises KeyboardInterrupt at once,
    as Python's own handler does; inside one (``held``) it is only noted and raised when the operator
    returns, because an operator turns an exception into a printed traceback, and the glTF exporter's
    bare ``except:`` clauses swallow it and export on."""

    def __init__(self) -> None:
        self.requested = False
        self._holding = 0

    def install(self) -> None:
        signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, signum, frame) -> None:
        self.requested = True
        if not self._holding:
            raise KeyboardInterrupt

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed since the run began."""
        if self.requested:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Run a Blender operator with Ctrl-C held back until it returns, then act on it."""
        self._holding += 1
        try:
            yield
        finally:
            self._holding -= 1
        self.check()


INTERRUPTS = Interrupts()


@contextlib.contextmanager
def stderr_into_stdout() -> Iterator[None]:
    """Send what the block writes to the process's stderr to stdout instead. When an operator's Python
    raises, Blender prints the traceback on stderr before raising its RuntimeError; the run keeps stderr
    for its own one-line messages, and the detail stays in the log on stdout."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        os.dup2(1, 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def add_fighter(
    context, origin=(0.0, 0.0, 0.0), height: float = FIGHTER_HEIGHT, sizes: dict | None = None
) -> bpy.types.Object:
    """A new built-in fighter (with its flail and a target in front) standing at ``origin``."""
    cursor = context.scene.cursor
    previous = cursor.location.copy()
    cursor.location = origin
    try:
        with INTERRUPTS.held(), stderr_into_stdout():
            result = bpy.ops.flail.add_fighter(height=height, **(sizes or {}))
    finally:
        cursor.location = previous
    if result != {"FINISHED"}:
        raise StrikeError("could not build a new fighter")
    return context.view_layer.objects.active


def _same_value(given, stored) -> bool:
    """Whether Blender stored ``given`` as given (a float to float32 rounding, a choice in any case)."""
    if isinstance(given, str):
        return str(stored).upper() == given.upper()
    if isinstance(given, list | tuple):
        return len(given) == len(stored) and all(_same_value(a, b) for a, b in zip(given, stored, strict=True))
    if isinstance(given, float) and not isinstance(stored, bool):
        return same_float32(given, float(stored))
    return given == stored


def changed_values(settings, wanted: dict) -> list[str]:
    """``name = wanted (stored as ...)`` for each setting Blender did not store as given (a property's
    hard limit clamps in silence)."""
    return [
        f"{name} = {value!r} (Blender stored {getattr(settings, name)!r})"
        for name, value in wanted.items()
        if not _same_value(value, getattr(settings, name))
    ]


def remove_fighter(armature) -> None:
    """Take a fighter made for a strike that failed out of the file again (its data has no users
    left, so it is not saved either)."""
    collections = list(armature.users_collection)
    doomed = {armature, *armature.children_recursive}
    doomed |= set(ownership.owned_objects(armature))
    for collection in collections:
        doomed |= set(collection.all_objects)
    for obj in doomed:
        bpy.data.objects.remove(obj)
    for collection in collections:
        bpy.data.collections.remove(collection)


def make_target(context, name: str, position, radius: float | None, half_height: float | None) -> bpy.types.Object:
    """A target for one strike at ``position``, as the built-in one is, in the batch's targets collection."""
    scene = context.scene
    collection = bpy.data.collections.get(TARGETS_COLLECTION)
    if collection is None:
        collection = bpy.data.collections.new(TARGETS_COLLECTION)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    sizes = {k: v for k, v in (("radius", radius), ("half_height", half_height)) if v is not None}
    return build_target(collection, name, position, **sizes)


def remove_target(target) -> None:
    for obj in [*target.children, target]:
        data = obj.data
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


def snapshot_settings(settings) -> dict:
    """Every setting a batch may change, to start each strike from the fighter's own (the custom bone
    map, a collection, is never changed)."""
    names = [
        p.identifier
        for p in settings.bl_rna.properties
        if not p.is_readonly and p.identifier != "name" and p.type in ("BOOLEAN", "INT", "FLOAT", "ENUM", "POINTER")
    ]
    values = {}
    for name in names:
        value = getattr(settings, name)
        values[name] = tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
    return values


def restore_settings(settings, values: dict) -> None:
    for name, value in values.items():
        setattr(settings, name, value)


def apply_parameters(settings, parameters: dict, fields: dict) -> None:
    """Set the strike's parameters on the fighter's settings; optional ones switch themselves on."""
    for name, value in parameters.items():
        spec = fields.get(name)
        try:
            if spec is not None and spec.optional:
                setattr(settings, f"use_{name}", True)
            if (spec is not None and spec.choices) or name in EXTRA_PARAMETERS:
                value = str(value).upper()
            if isinstance(value, list):
                value = tuple(value)
            setattr(settings, name, value)
        except (TypeError, ValueError, AttributeError) as error:
            raise StrikeError(f"parameter {name} = {value!r}: {error}") from None
        changed = changed_values(settings, {name: value})
        if changed:
            raise StrikeError(f"parameter {changed[0]}: not baked with a value other than the one given")


def chain_stretch(strike) -> float | None:
    """The largest relative length error of any link over the strike (None without a solver chain)."""
    chain = strike.chain
    if chain is None:
        return None
    return float(chain_length_error(chain, chain.spec)["max_per_link"])


def progress(line: str) -> None:
    """The run's log line, on stdout at once (a batch in a pipe or a test reads it as it goes)."""
    print(line, flush=True)


def _operator_message(error: Exception) -> str:
    """The message of an error, without the "Error: " a failed operator's RuntimeError starts with."""
    text = str(error).strip()
    return text.removeprefix("Error: ").strip() or type(error).__name__


def strike_message(error: Exception) -> str:
    """Why a strike failed: the message of the errors a bake is expected to raise, else with the error's
    type too (a bug's message alone rarely says much)."""
    if isinstance(error, StrikeError | ValueError | TypeError | RuntimeError):
        return str(error)
    return f"{type(error).__name__}: {error}"


def _optional(value) -> float | None:
    return None if value is None else float(value)


class Baker:
    """Bakes a batch's strikes one after another on the timeline."""

    def __init__(self, context, shared_armature, gap: int, first_frame: int) -> None:
        self.context = context
        self.shared = shared_armature
        self.gap = gap
        self.next_frame = first_frame
        self.fields = {s.name: s for s in STRIKE_FIELDS + WEAPON_FIELDS}
        self.snapshots: dict[str, dict] = {}
        self.baked_frames: list[tuple[int, int]] = []

    def _fighter(self, spec: StrikeSpec):
        """(armature, made_for_this_strike)."""
        if spec.fighter == "shared":
            return self.shared, False
        if spec.fighter == "new":
            sizes = {k: spec.parameters[k] for k in NEW_FIGHTER_OPERATOR if k in spec.parameters}
            try:
                armature = add_fighter(self.context, spec.origin, spec.height, sizes)
            except (TypeError, ValueError, RuntimeError) as error:  # an operator's error is a RuntimeError
                raise StrikeError(f"new fighter: {_operator_message(error)}") from None
            changed = changed_values(armature.flail_strike, sizes)
            if changed:  # the operator's own limits clamp in silence: never bake another size than asked
                remove_fighter(armature)
                raise StrikeError(f"new fighter: {', '.join(changed)}: not built with another size than given")
            return armature, True
        armature = bpy.data.objects.get(spec.fighter)
        if armature is None or armature.type != "ARMATURE":
            raise StrikeError(f"no armature named '{spec.fighter}' (fighter = \"{spec.fighter}\")")
        return armature, False

    def _target(self, spec: StrikeSpec, armature):
        """(target object, made_for_this_strike)."""
        if spec.target is None:
            target = armature.flail_strike.target
            if target is None:
                raise StrikeError(f"no target given and '{armature.name}' has none set")
            return target, False
        if isinstance(spec.target, str):
            target = bpy.data.objects.get(spec.target)
            if target is None:
                raise StrikeError(f"no object named '{spec.target}' to strike at")
            return target, False
        target = make_target(self.context, spec.name, spec.target, spec.target_radius, spec.target_half_height)
        return target, True

    def bake_one(self, spec: StrikeSpec) -> dict:
        """Bake one strike; on failure raise StrikeError with the scene as it was."""
        if spec.problem:
            raise StrikeError(spec.problem)
        armature, new_fighter = self._fighter(spec)
        settings = armature.flail_strike
        snapshot = self.snapshots.setdefault(armature.name, snapshot_settings(settings))
        target = made_target = None
        try:
            target, made = self._target(spec, armature)
            made_target = target if made else None
            restore_settings(settings, snapshot)
            settings.target = target
            settings.strike_type = spec.strike_type.upper()
            settings.use_current_frame = False
            settings.start_frame = self.next_frame
            settings.push_to_nla = False
            apply_parameters(
                settings,
                {k: v for k, v in spec.parameters.items() if k not in NEW_FIGHTER_OPERATOR or not new_fighter},
                self.fields,
            )
            self._check_frames(settings)
            self.context.view_layer.update()
            with all_or_nothing(self.context, ownership.fighter_and_flail(armature)):  # recorded, or not at all
                result = bake.bake_strike(self.context, armature)
                restore_settings(settings, snapshot)
                entry = self._record(spec, armature, target, result)
        except Exception as error:  # whatever the cause, this strike only fails (SceneError is a ValueError)
            message = strike_message(error)
            problem = self._undo(settings, snapshot, made_target, armature if new_fighter else None)
            if problem:
                message += f"; taking it back failed too ({problem}): the .blend may keep part of it"
            raise StrikeError(message) from None
        last = entry["frames"][1]
        self.baked_frames.append((entry["frames"][0], last))
        self.next_frame = last + 1 + self.gap
        return entry

    def _undo(self, settings, snapshot: dict, made_target, new_armature) -> str | None:
        """Take back what a failed strike made. A failure doing so is returned, not raised, so that it
        never hides why the strike failed, nor stops the batch."""
        try:
            restore_settings(settings, snapshot)
            if made_target is not None:
                remove_target(made_target)
            if new_armature is not None:
                remove_fighter(new_armature)
        except Exception as error:
            return strike_message(error)
        return None

    def _check_frames(self, settings) -> None:
        """StrikeError when the strike would run past Blender's last frame, where keys collapse and the
        marker is clamped, as far as it is known before solving: the thesis's phase times at the scene's
        rate. Steps lengthen a clip (issue 16); the bake then refuses it by its solved length, keying nothing."""
        start = settings.start_frame
        if start > bake.LAST_FRAME:
            raise StrikeError(
                f"it would start at frame {start}, beyond Blender's last frame {bake.LAST_FRAME} "
                "(the strikes before it and gap_frames take the timeline that far)"
            )
        try:
            params = strike_params_from(settings, bake.scene_fps(self.context.scene))
        except ValueError:
            return  # a parameter the solver refuses: the bake says which
        last = start + phase_frames(params).frame_count - 1
        if last > bake.LAST_FRAME:
            raise StrikeError(
                f"it would run from frame {start} to {last}, beyond Blender's last frame {bake.LAST_FRAME} "
                "(the strikes before it and gap_frames take the timeline that far)"
            )

    def _record(self, spec: StrikeSpec, armature, target, result) -> dict:
        """Name the action, marker and tracks after the strike, stack it on the NLA, report it."""
        action, strike, start = result.action, result.strike, result.frame_start
        old_name = action.name
        action.name = spec.name
        ownership.record_batch_strike(action, spec.name, target, {k: int(start + v) for k, v in strike.phases.items()})
        record = ownership.read_record(action)
        count = int(record.frame_count)
        for marker in self.context.scene.timeline_markers:
            if marker.name == f"{old_name} impact":
                marker.name = f"{spec.name} impact"
        ownership.push_to_nla(armature, action, spec.name, start, hold=False)
        for obj, chain_action in result.chain_actions:
            chain_action.name = f"{spec.name}_{obj.name}"
            ownership.push_to_nla(obj, chain_action, spec.name, start, hold=False)
        last = start + count - 1
        entry = {
            "name": spec.name,
            "decision": record.decision,
            "zone": record.zone,
            "impact_frame": int(record.impact_frame),
            "miss_m": _optional(strike.miss_m),
            "head_speed_mps": _optional(strike.head_speed),
            "chain_stretch_max": chain_stretch(strike),
            "frames": [start, last],
            "frame_count": count,
            "fps": bake.scene_fps(self.context.scene),
            "action": action.name,
            "fighter": armature.name,
            "target": target.name,
            "strike_type": spec.strike_type,
            "flail_keyed": bool(result.chain_actions),
            "warnings": list(strike.warnings),
            "bone_map": record.bone_map,
        }
        if spec.given_name != spec.name:
            entry["given_name"] = spec.given_name
        return entry

    def finish(self, keep_start: bool) -> None:
        """The scene's frame range covers every strike (``keep_start``: strikes from before come first)."""
        if self.baked_frames:
            scene = self.context.scene
            if not keep_start:
                scene.frame_start = min(a for a, _ in self.baked_frames)
            scene.frame_end = max(b for _, b in self.baked_frames)
            scene.frame_set(scene.frame_start)


def bake_batch(
    context, batch: Batch, shared_armature, first_frame: int | None = None, log: Callable[[str], None] = progress
) -> list[dict]:
    """Bake every strike of ``batch`` from ``first_frame`` on (default: the scene's start); a failed one
    gets an ``error`` entry and is skipped."""
    first = context.scene.frame_start if first_frame is None else first_frame
    baker = Baker(context, shared_armature, batch.gap_frames, first)
    keep_start = first_frame is not None and first_frame > context.scene.frame_start
    entries = []
    total = len(batch.strikes)
    for i, spec in enumerate(batch.strikes, start=1):
        began = time.perf_counter()
        try:
            entry = baker.bake_one(spec)
        except Exception as error:  # a StrikeError, or a bug of ours naming the strike: the others go on
            message = strike_message(error)
            entries.append({"name": spec.name, "error": message})
            log(f"bake: [{i}/{total}] {spec.name}: FAILED: {message}")
            INTERRUPTS.check()  # a Ctrl-C an operator swallowed fails a strike only; it stops the run here
            continue
        entries.append(entry)
        seconds = time.perf_counter() - began
        log(
            f"bake: [{i}/{total}] {spec.name}: {entry['decision']} ({entry['zone']}), frames "
            f"{entry['frames'][0]}-{entry['frames'][1]}, impact at {entry['impact_frame']} ({seconds:.2f} s); "
            f"{entry['bone_map']}"
        )
    baker.finish(keep_start)
    return entries


def save_blend_copy(temp: Path) -> None:
    """Save a copy of the session as ``temp`` (the session keeps its own file name)."""
    with INTERRUPTS.held():
        bpy.ops.wm.save_as_mainfile(filepath=str(temp), copy=True, check_existing=False)


def existing_strikes(scene) -> tuple[set[str], int | None]:
    """Names of the strikes already on the fighters' NLA, and the last frame they use."""
    names, last = set(), None
    for armature in ownership.strike_armatures(scene):
        for track in ownership.strike_tracks(armature):
            names.add(track.name)
            end = int(math.ceil(max(s.frame_end for s in track.strips)))
            last = end if last is None else max(last, end)
    return names, last
