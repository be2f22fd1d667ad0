"""Operators for the Rigid Body chain mode: build the rigid-body flail, bake it to keys, free the bake."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, IntProperty

from ..solvers.rigid_body_chain import chain_stretched
from .armature_operator import ArmatureOperator
from .ownership import RIGID_FRAMES, RIGID_SEGMENT, active_fighter
from .rigid_chain import (
    QUALITY,
    bake_actions,
    bake_rigid_chain,
    build_rigid_chain,
    chain_bodies,
    free_rigid_chain_bake,
)

QUALITY_ITEMS = [
    (name, name.title(), f"{substeps} substeps per frame × {iterations} solver iterations")
    for name, (substeps, iterations) in QUALITY.items()
]
NO_ARMATURE = "Select a fighter's armature, or a part of its flail"


class _OnFighter(ArmatureOperator):
    """An operator on a fighter's rigid-body chain: the active armature, or the one whose flail part is
    active, with every part of its flail."""

    no_armature = NO_ARMATURE

    def find_armature(self, context) -> bpy.types.Object | None:
        armature = active_fighter(context)
        if armature is not None:
            chain_bodies(armature)  # its ValueError names the part that is missing
        return armature


class FLAIL_OT_build_rigid_chain(_OnFighter, bpy.types.Operator):
    """Make the flail a chain of Blender rigid bodies hanging from the handle, which follows the hand"""

    bl_idname = "flail.build_rigid_chain"
    bl_label = "Build Rigid-Body Chain"
    bl_options = {"REGISTER", "UNDO"}

    quality: EnumProperty(name="Quality", items=QUALITY_ITEMS, default="MEDIUM")
    frame_start: IntProperty(name="Start Frame", default=1, description="First frame of the strike")
    frame_end: IntProperty(name="End Frame", default=250, description="Last frame of the strike")

    def run(self, context, armature):
        # Unless given, take the fighter's chain quality and the scene's frame range.
        settings = getattr(armature, "flail_strike", None)
        if not self.properties.is_property_set("quality") and getattr(settings, "chain_quality", None) in QUALITY:
            self.quality = settings.chain_quality
        if not self.properties.is_property_set("frame_start"):
            self.frame_start = context.scene.frame_start
        if not self.properties.is_property_set("frame_end"):
            self.frame_end = context.scene.frame_end
        try:
            built = build_rigid_chain(context, armature, self.quality, self.frame_start, self.frame_end)
        except (ValueError, RuntimeError) as error:
            self.report({"ERROR"}, f"Could not build the rigid-body chain: {error}")
            return {"CANCELLED"}
        self.report(
            {"INFO"},
            f"{len(built['bodies'])} rigid bodies, {len(built['joints'])} joints, frames "
            f"{built['frame_start']}-{built['frame_end']} at {built['substeps']}×{built['iterations']}",
        )
        return {"FINISHED"}


class FLAIL_OT_bake_rigid_chain(_OnFighter, bpy.types.Operator):
    """Simulate the rigid-body chain over its frames and key the links and the head, so the keys drive them"""

    bl_idname = "flail.bake_rigid_chain"
    bl_label = "Bake Rigid-Body Chain"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, armature):
        frame_start, frame_end = armature.get(RIGID_FRAMES, (0, 0))
        wm = context.window_manager
        wm.progress_begin(0, max(frame_end - frame_start + 1, 1))
        try:
            baked = bake_rigid_chain(context, armature, progress=wm.progress_update)
        except (ValueError, RuntimeError) as error:
            self.report({"ERROR"}, f"Could not bake the rigid-body chain: {error}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        gap_mm = 1000 * baked["max_gap"]
        self.report(
            {"INFO"},
            f"Baked {len(baked['frames'])} frames of {len(baked['actions'])} parts; joints opened up to "
            f"{gap_mm:.1f} mm; {baked['ms_per_frame']:.1f} ms per frame",
        )
        if chain_stretched(baked["max_gap"], armature.get(RIGID_SEGMENT, 0.0)):
            self.report({"WARNING"}, f"The chain stretched by {gap_mm:.0f} mm at a joint: build it at a higher quality")
        return {"FINISHED"}


class FLAIL_OT_free_rigid_chain(_OnFighter, bpy.types.Operator):
    """Delete the rigid-body chain's baked keys and let the simulation move the chain again"""

    bl_idname = "flail.free_rigid_chain"
    bl_label = "Free Rigid-Body Bake"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, armature):
        if not bake_actions(armature):
            self.report({"ERROR"}, f"{armature.name}'s rigid-body chain has no bake to free")
            return {"CANCELLED"}
        freed = free_rigid_chain_bake(context, armature)
        self.report({"INFO"}, f"Freed {len(freed['removed'])} baked actions: the simulation drives the chain again")
        return {"FINISHED"}


classes = (FLAIL_OT_build_rigid_chain, FLAIL_OT_bake_rigid_chain, FLAIL_OT_free_rigid_chain)
register, unregister = bpy.utils.register_classes_factory(classes)
