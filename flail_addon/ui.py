"""The sidebar panel: View3D ▸ Sidebar ▸ Flail."""

from __future__ import annotations

import bpy


class FLAIL_PT_main(bpy.types.Panel):
    bl_label = "Flail Strike"
    bl_idname = "FLAIL_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Flail"

    def draw(self, context):
        layout = self.layout
        layout.operator("flail.add_fighter", icon="ARMATURE_DATA")
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            layout.label(text="Select an armature to set up a strike", icon="INFO")
            return
        settings = obj.flail_strike
        layout.prop(settings, "target")
        layout.prop(settings, "bone_map")
        layout.prop(settings, "strike_type")
        layout.prop(settings, "chain_mode")


classes = (FLAIL_PT_main,)
register, unregister = bpy.utils.register_classes_factory(classes)
