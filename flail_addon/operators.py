"""Operators: add the built-in fighter, check a rig's bone map, bake and clear strikes."""

from __future__ import annotations

import traceback

import bpy
from bpy.props import FloatProperty

from ..solvers.head_first import HEAD_FIRST_CANDIDATES
from ..solvers.rig import ALL_ROLES
from ..solvers.scene.fighter_rig import FIGHTER_HEIGHT, HEIGHT_RANGE
from .armature_operator import ArmatureOperator
from .bake import bake_strike, clear_strike, enter_object_mode, impact_index, prepare, return_to_mode
from .fighter import build_fighter
from .job import BakeJob, Outcome
from .live_preview import planned_strike
from .ownership import RIGID_FRAMES, active_armature, read_record
from .properties import WEAPON_FIELDS, properties_for, set_weapon, weapon_from
from .scene_io import SceneError, bone_map, check_armature, guess_roles, solver_rig
from .transaction import all_or_nothing


class FLAIL_OT_add_fighter(bpy.types.Operator):
    """Add a Mannequin-like fighter with a flail, and a target in front of it, at the 3D cursor"""

    bl_idname = "flail.add_fighter"
    bl_label = "Add Fighter"
    bl_options = {"REGISTER", "UNDO"}

    # Soft limits only: a value beyond them (a script's, a batch's) is refused by name, never clamped.
    height: FloatProperty(
        name="Height",
        default=FIGHTER_HEIGHT,
        soft_min=HEIGHT_RANGE[0],
        soft_max=HEIGHT_RANGE[1],
        unit="LENGTH",
        description="Top of the fighter's head above its feet",
    )

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        try:
            size = weapon_from(self)
            with all_or_nothing(context, owners=[]):
                parts = build_fighter(context, self.height, size)
        except (ValueError, RuntimeError) as error:
            self.report({"ERROR"}, f"Could not add the fighter: {error}")
            return {"CANCELLED"}
        armature = parts["armature"]
        armature.flail_strike.target = parts["target"]
        set_weapon(armature.flail_strike, size)
        for obj in context.view_layer.objects:
            obj.select_set(False)
        armature.select_set(True)
        context.view_layer.objects.active = armature
        self.report({"INFO"}, f"Added {parts['collection'].name} with a {self.link_count}-link flail")
        return {"FINISHED"}


for _spec in WEAPON_FIELDS:  # the weapon's fields, defaults and ranges, as the Weapon panel has them
    for _name, _prop in properties_for(_spec).items():
        FLAIL_OT_add_fighter.__annotations__[_name] = _prop


def _report_baked(operator: bpy.types.Operator, result) -> None:
    strike = result.strike
    for warning in strike.warnings:
        operator.report({"WARNING"}, warning)
    impact = result.frame_start + impact_index(strike)
    found = read_record(result.action).bone_map or ""
    operator.report(
        {"INFO"},
        f"Baked {result.action.name}: {strike.plan.decision}, impact at frame {impact}"
        + (f" ({found})" if found else ""),
    )


def _report_failure(operator: bpy.types.Operator, error: Exception) -> None:
    """A SceneError is the user's to fix; anything else is a bug of ours, its traceback in the console."""
    if isinstance(error, SceneError):
        operator.report({"ERROR"}, str(error))
        return
    traceback.print_exception(error)
    operator.report({"ERROR"}, f"{operator.bl_label} failed ({type(error).__name__}: {error}); details in the console")


def bake_now(operator: bpy.types.Operator, context) -> set[str]:
    """Bake the active armature's strike in one go (scripts, background mode), with the progress bar."""
    armature = active_armature(context)
    wm = context.window_manager
    wm.progress_begin(0, HEAD_FIRST_CANDIDATES + 1)  # the aim's candidate strikes, then the keys
    try:
        result = bake_strike(
            context, armature, progress=lambda done, most: wm.progress_update(done), planned=planned_strike
        )
    except Exception as error:
        _report_failure(operator, error)
        return {"CANCELLED"}
    finally:
        wm.progress_end()
    _report_baked(operator, result)
    return {"FINISHED"}


def _previewed(context) -> bool:
    """Whether the live preview holds the active armature's strike for its current inputs."""
    armature = active_armature(context)
    try:
        return armature is not None and planned_strike(prepare(context, armature)) is not None
    except SceneError:
        return False


class FLAIL_OT_bake_strike(bpy.types.Operator):
    """Solve a strike at the target and key it into a new action (the previous action is kept).
    Esc cancels a bake that is still solving, and leaves the scene as it was"""

    bl_idname = "flail.bake_strike"
    bl_label = "Bake Strike"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return bake_now(self, context)

    def invoke(self, context, event):
        if context.window is None or _previewed(context):  # nothing to wait for, or no window to keep live
            return self.execute(context)
        self._mode = enter_object_mode(context)
        try:
            self._job = BakeJob(context, active_armature(context))  # reads and checks the scene
        except Exception as error:
            return self._finish(context, error=error)
        self._job.start()
        wm = context.window_manager
        wm.progress_begin(0, HEAD_FIRST_CANDIDATES + 1)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set("Baking the strike… Esc to cancel")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.window_manager.progress_update(self._job.done)
        try:
            outcome = self._job.poll(context)
        except Exception as error:
            return self._finish(context, error=error)
        if outcome is None:
            return {"RUNNING_MODAL"}
        return self._finish(context, outcome=outcome)

    def cancel(self, context) -> None:
        """Blender ends the modal (a file is loaded, the window closes): stop the worker, tidy up."""
        self._job.cancel()
        self._finish(context, outcome=Outcome(message="Bake cancelled: nothing was changed", cancelled=True))

    def _finish(self, context, outcome=None, error=None) -> set[str]:
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
            wm.progress_end()
            context.workspace.status_text_set(None)
        return_to_mode(context, self._mode)
        if error is not None:
            _report_failure(self, error)
            return {"CANCELLED"}
        if outcome.cancelled:
            self.report({"WARNING"}, outcome.message)
            return {"CANCELLED"}
        _report_baked(self, outcome.result)
        return {"FINISHED"}


class FLAIL_OT_bake_chain(ArmatureOperator, bpy.types.Operator):
    """Bake the flail's chain: Solver mode re-bakes the strike with its chain keys; Rigid Body mode
    simulates Blender's rigid-body chain over the last strike and keys it"""

    bl_idname = "flail.bake_chain"
    bl_label = "Bake Chain"
    bl_options = {"REGISTER", "UNDO"}
    no_armature = "Select the fighter's armature to bake its chain"

    def run(self, context, armature):
        needs_strike = armature.flail_strike.chain_mode == "SOLVER" or armature.get(RIGID_FRAMES) is None
        if needs_strike and bake_now(self, context) != {"FINISHED"}:
            return {"CANCELLED"}
        if armature.flail_strike.chain_mode == "SOLVER":
            return {"FINISHED"}
        try:
            return bpy.ops.flail.bake_rigid_chain()
        except RuntimeError as error:  # the inner operator's own report, raised by bpy.ops
            self.report({"ERROR"}, str(error).removeprefix("Error: ").strip())
            return {"CANCELLED"}


class FLAIL_OT_clear_strike(ArmatureOperator, bpy.types.Operator):
    """Take the baked strike off the fighter and its flail (the actions are kept with a fake user)"""

    bl_idname = "flail.clear_strike"
    bl_label = "Clear"
    bl_options = {"REGISTER", "UNDO"}

    def find_armature(self, context):
        armature = active_armature(context)
        check_armature(armature)  # its SceneError says why this one cannot lose its keys
        return armature

    def run(self, context, armature):
        count = clear_strike(armature)
        self.report({"INFO"}, f"Cleared {count} baked action(s)")
        return {"FINISHED"}


def rig_check(armature) -> tuple[str, str]:
    """(report level, message) of Check Rig: which convention the bone map found, the roles it cannot find
    with the bones whose names came closest, or why the solver cannot pose the bones it found."""
    mapped = bone_map(armature.flail_strike, armature)
    if not mapped.complete:
        return "WARNING", mapped.problem()
    try:
        _, follow = solver_rig(armature, mapped)
    except SceneError as error:
        return "WARNING", str(error)
    except ValueError as error:  # the rig itself (a zero-length bone, ...), as the solver says it
        return "WARNING", f"{mapped.summary()}: {error}"
    optional = f"; optional roles not found: {', '.join(mapped.missing_optional)}" if mapped.missing_optional else ""
    controls = f"; the strike is keyed on its {len(follow)} FK/IK controls" if follow else ""
    return "INFO", f"{mapped.summary()}: all required roles found{optional}{controls}"


class FLAIL_OT_check_rig(ArmatureOperator, bpy.types.Operator):
    """Say which bone naming the bone map found on this armature, and the roles (pelvis, spine, arms, legs)
    it cannot find, with the bones whose names came closest"""

    bl_idname = "flail.check_rig"
    bl_label = "Check Rig"
    no_armature = "Select an armature to check"

    def run(self, context, armature):
        level, message = rig_check(armature)
        self.report({level}, message)
        return {"FINISHED"}


class FLAIL_OT_init_custom_map(ArmatureOperator, bpy.types.Operator):
    """Fill the custom bone map with every role: the bones the AUTO map finds, to edit from there"""

    bl_idname = "flail.init_custom_map"
    bl_label = "Fill Roles from Auto"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, armature):
        settings = armature.flail_strike
        guess = guess_roles(armature)
        settings.custom_bone_map.clear()
        for role in ALL_ROLES:
            item = settings.custom_bone_map.add()
            item.role = role
            item.bone = guess.get(role, "")
        self.report({"INFO"}, f"Found {len(guess)} of {len(ALL_ROLES)} roles as AUTO does")
        return {"FINISHED"}


def menu_add_fighter(self, context):
    self.layout.operator(FLAIL_OT_add_fighter.bl_idname, text="Flail Fighter", icon="ARMATURE_DATA")


classes = (
    FLAIL_OT_add_fighter,
    FLAIL_OT_bake_strike,
    FLAIL_OT_bake_chain,
    FLAIL_OT_clear_strike,
    FLAIL_OT_check_rig,
    FLAIL_OT_init_custom_map,
)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.VIEW3D_MT_armature_add.append(menu_add_fighter)


def unregister() -> None:
    bpy.types.VIEW3D_MT_armature_add.remove(menu_add_fighter)
    _unregister_classes()
