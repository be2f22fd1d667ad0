"""What the add-on made: the custom properties that mark its objects and actions, and finding them again.

Everything the add-on creates carries a mark, so it can find its own work again (and only its own:
never a user's object or action that merely has a similar name).
"""

from __future__ import annotations

import bpy

ROLE = "flail_role"  # on an object: handle, link, head, armature, body, target, ...
INDEX = "flail_index"  # on a link: its place in the chain, from the handle
OWNER = "flail_owner"  # on a flail part: the armature it belongs to
BAKED = "flail_baked"  # on an action: made by a bake of this add-on (any truthy value)


def mark_baked(action: bpy.types.Action) -> None:
    """Mark ``action`` as made by a bake, so Clear may take it off again."""
    action[BAKED] = True


def is_baked(action: bpy.types.Action | None) -> bool:
    """Whether ``action`` was made by a bake of this add-on (by its mark, never by its name)."""
    return action is not None and bool(action.get(BAKED, False))
