"""The check every operator on an armature starts with, written once: a mixin for ``bpy.types.Operator``."""

from __future__ import annotations

import bpy

from .ownership import active_armature


class ArmatureOperator:
    """Mixin for an operator on one armature, ``class X(ArmatureOperator, bpy.types.Operator)``: ``execute``
    finds it (``find_armature``) and calls ``run(context, armature)``, or reports why there is none and
    cancels, so that no operator writes that check out again."""

    no_armature = "Select an armature first"  # the report when there is none

    def find_armature(self, context) -> bpy.types.Object | None:
        """The armature to work on (the active one), or None; a ValueError says what keeps it from the job."""
        return active_armature(context)

    def run(self, context, armature: bpy.types.Object) -> set[str]:
        raise NotImplementedError

    def execute(self, context) -> set[str]:
        try:
            armature = self.find_armature(context)
        except ValueError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if armature is None:
            self.report({"ERROR"}, self.no_armature)
            return {"CANCELLED"}
        return self.run(context, armature)
