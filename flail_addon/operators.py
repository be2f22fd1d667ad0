"""Operators: add the built-in fighter (the bake operators join in later issues)."""

from __future__ import annotations

import bpy
from bpy.props import FloatProperty, IntProperty

from ..solvers.params import Weapon
from .fighter import build_fighter
from .properties import set_weapon


class FLAIL_OT_add_fighter(bpy.types.Operator):
    """Add a Mannequin-like fighter with a flail, and a target in front of it, at the 3D cursor"""

    bl_idname = "flail.add_fighter"
    bl_label = "Add Fighter"
    bl_options = {"REGISTER", "UNDO"}

    height: FloatProperty(name="Height", default=1.8, min=1.0, max=2.5, unit="LENGTH")
    handle_length: FloatProperty(name="Handle Length", default=0.5, min=0.1, max=2.0, unit="LENGTH")
    chain_length: FloatProperty(name="Chain Length", default=0.4, min=0.05, max=3.0, unit="LENGTH")
    link_count: IntProperty(name="Links", default=10, min=2, max=64)
    head_radius: FloatProperty(name="Head Radius", default=0.04, min=0.01, max=0.3, unit="LENGTH")
    head_mass: FloatProperty(name="Head Mass", default=1.5, min=0.1, max=10.0, unit="MASS")

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        try:
            size = Weapon(
                handle_length=self.handle_length,
                chain_length=self.chain_length,
                link_count=self.link_count,
                head_radius=self.head_radius,
                head_mass=self.head_mass,
            )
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


def menu_add_fighter(self, context):
    self.layout.operator(FLAIL_OT_add_fighter.bl_idname, text="Flail Fighter", icon="ARMATURE_DATA")


classes = (FLAIL_OT_add_fighter,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.VIEW3D_MT_armature_add.append(menu_add_fighter)


def unregister() -> None:
    bpy.types.VIEW3D_MT_armature_add.remove(menu_add_fighter)
    _unregister_classes()
