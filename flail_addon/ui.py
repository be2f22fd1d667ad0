"""The sidebar panel: View3D ▸ Sidebar ▸ Flail, for the active armature."""

from __future__ import annotations

import bpy

from . import live_preview
from .ownership import active_armature, read_record
from .properties import STRIKE_FIELDS, WEAPON_FIELDS
from .scene_io import bone_map

# How the strike parameters are grouped in the panel (fields not listed go under "More").
PARAM_GROUPS = {
    "Timing": ("windup_time", "strike_time", "follow_time", "recovery_time", "total_time", "return_to_stance"),
    "Shape": (
        "swing_angle",
        "windup_deviation",
        "windup_scale",
        "quality",
        "height_coef",
        "elbow_pole_offset",
        "wrist_cone",
    ),
    "Torso": ("twist_limit", "windup_twist", "drive_twist", "twist_shares"),
    "Zones and Radii": (
        "front_min_angle",
        "front_max_angle",
        "left_max_angle",
        "right_min_angle",
        "strike_radius",
        "too_close_radius",
        "lunge_radius",
    ),
    "Footwork": ("step_height", "step_speed", "crouch"),
}
PANEL_FIELDS = {"strike_type", "strike_side"}


def _draw_field(layout, settings, spec) -> None:
    if spec.optional:
        row = layout.row(align=True)
        row.prop(settings, f"use_{spec.name}", text="")
        sub = row.row(align=True)
        sub.active = getattr(settings, f"use_{spec.name}")
        sub.prop(settings, spec.name)
    else:
        layout.prop(settings, spec.name)


class FLAIL_PT_main(bpy.types.Panel):
    bl_label = "Flail Strike"
    bl_idname = "FLAIL_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Flail"

    def draw(self, context):
        layout = self.layout
        layout.operator("flail.add_fighter", icon="ARMATURE_DATA")
        armature = active_armature(context)
        if armature is None:
            layout.label(text="Select an armature to set up a strike", icon="INFO")
            return
        settings = armature.flail_strike
        col = layout.column()
        col.prop(settings, "target")
        row = col.row(align=True)
        row.prop(settings, "bone_map")
        row.operator("flail.check_rig", text="", icon="VIEWZOOM")
        _draw_bone_map(col, settings, armature)
        col.prop(settings, "strike_type")
        col.prop(settings, "strike_side")
        col.prop(settings, "chain_mode")
        if settings.chain_mode == "RIGID_BODY":
            col.prop(settings, "chain_quality")
        row = col.row(align=True)
        row.prop(settings, "use_current_frame")
        sub = row.row()
        sub.enabled = not settings.use_current_frame
        sub.prop(settings, "start_frame", text="")
        col.prop(settings, "push_to_nla")
        _draw_preview(layout, context)
        col = layout.column(align=True)
        col.scale_y = 1.3
        col.operator("flail.bake_strike", icon="ACTION")
        row = layout.row(align=True)
        row.operator("flail.bake_chain", icon="LINKED")
        row.operator("flail.clear_strike", icon="X")
        _draw_last_bake(layout, armature)


def _draw_bone_map(layout, settings, armature) -> None:
    """What the bone map found: the convention (AUTO's), or the roles it cannot find (Check Rig says more)."""
    mapped = bone_map(settings, armature)
    if not mapped.complete:
        missing = ", ".join(mapped.missing_required)
        layout.label(text=f"{mapped.summary()}: missing {missing}", icon="ERROR")
    elif mapped.choice == "AUTO":
        layout.label(text=mapped.summary(), icon="ERROR" if mapped.breaks else "CHECKMARK")


def _draw_preview(layout, context) -> None:
    row = layout.row(align=True)
    row.prop(context.window_manager, "flail_live_preview", toggle=True, icon="HIDE_OFF")
    preview = live_preview.active_preview()
    if preview is None:
        return
    if preview.job is not None:
        layout.label(text="Planning…", icon="SORTTIME")
    elif preview.message:
        layout.label(text=preview.message, icon="ERROR")
    elif preview.shown is not None:
        plan = preview.shown.strike().plan
        layout.label(text=f"Preview: {plan.decision.replace('_', ' ')}, zone {plan.zone}", icon="HIDE_OFF")


def _draw_last_bake(layout, armature) -> None:
    action = armature.animation_data.action if armature.animation_data else None
    record = read_record(action)  # the rig's strike, not a chain's
    if record is None:
        return
    box = layout.box()
    box.label(text=f"Last bake: {action.name}", icon="CHECKMARK")
    box.label(text=f"{record.decision}, zone {record.zone}, impact at {record.impact_frame}")
    if record.miss_m is not None and record.head_speed is not None:
        box.label(text=f"Miss {record.miss_m * 100:.1f} cm, head {record.head_speed:.1f} m/s")
    if record.quality is not None:
        icon = "CHECKMARK" if record.quality == "pass" else "ERROR"
        box.label(text=f"Quality: {record.quality} (worst: {record.worst_metric or '-'})", icon=icon)
    if record.bone_map is not None:
        box.label(text=record.bone_map, icon="BONE_DATA")


class _FighterSubPanel:
    """What the Flail sub-panels share: where they sit, closed by default, shown for an armature."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Flail"
    bl_parent_id = "FLAIL_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return active_armature(context) is not None


class FLAIL_PT_parameters(_FighterSubPanel, bpy.types.Panel):
    bl_label = "Strike Parameters"
    bl_idname = "FLAIL_PT_parameters"

    def draw(self, context):
        settings = active_armature(context).flail_strike
        by_name = {spec.name: spec for spec in STRIKE_FIELDS}
        grouped = {name for names in PARAM_GROUPS.values() for name in names} | PANEL_FIELDS
        for title, names in PARAM_GROUPS.items():
            box = self.layout.box()
            box.label(text=title)
            for name in names:
                if name in by_name:
                    _draw_field(box.column(align=True), settings, by_name[name])
        rest = [spec for spec in STRIKE_FIELDS if spec.name not in grouped]
        if rest:
            box = self.layout.box()
            box.label(text="More")
            for spec in rest:
                _draw_field(box.column(align=True), settings, spec)


class FLAIL_PT_weapon(_FighterSubPanel, bpy.types.Panel):
    bl_label = "Weapon"
    bl_idname = "FLAIL_PT_weapon"

    def draw(self, context):
        settings = active_armature(context).flail_strike
        col = self.layout.column(align=True)
        for spec in WEAPON_FIELDS:
            _draw_field(col, settings, spec)


class FLAIL_PT_bone_map(_FighterSubPanel, bpy.types.Panel):
    bl_label = "Custom Bone Map"
    bl_idname = "FLAIL_PT_bone_map"

    @classmethod
    def poll(cls, context):
        armature = active_armature(context)
        return armature is not None and armature.flail_strike.bone_map == "CUSTOM"

    def draw(self, context):
        armature = active_armature(context)
        settings = armature.flail_strike
        layout = self.layout
        layout.operator("flail.init_custom_map", icon="PRESET")
        col = layout.column(align=True)
        for item in settings.custom_bone_map:
            col.prop_search(item, "bone", armature.data, "bones", text=item.role)


classes = (FLAIL_PT_main, FLAIL_PT_parameters, FLAIL_PT_weapon, FLAIL_PT_bone_map)
register, unregister = bpy.utils.register_classes_factory(classes)
