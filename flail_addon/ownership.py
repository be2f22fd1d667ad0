"""What the add-on made: the custom properties that mark its objects and actions, and finding them again.

Everything the add-on creates carries a mark, so it can find its own work again (and only its own:
never a user's object or action that merely has a similar name).

A flail part (and anything else made for one fighter) names its fighter by an ID pointer, not by name,
so it stays the fighter's whatever happens to names. What Blender does with that pointer, checked on
4.2 and 5.0 (tests/blender/test_flail_identity.py, test_overrides.py):

- renaming the fighter: the pointer follows (it is the object, not its name);
- duplicating fighter and flail together (Shift+D, Alt+D): the copies point at the copied fighter;
  duplicating the flail alone makes a second flail of the same fighter, which ``ensure_flail`` refuses;
- a library override of fighter and flail: at first Blender points the overridden part at the
  overridden fighter, but on reload it takes the pointer back from the library, unless the property is
  library-overridable (``mark`` makes it so); for a part whose pointer still names the linked fighter
  (files from before), ``owner_of`` takes the override of that fighter in the part's own override
  hierarchy. A linked part is never its overriding fighter's, so a flail is never found twice;
- the pointer is a user of the fighter: deleting only the fighter (X) keeps its object, out of every
  scene, until its flail is deleted too.

Files from earlier versions name the fighter in a string (``OWNER_NAME``); it is read when the pointer
is missing, and still written for readers that predate the pointer.
"""

from __future__ import annotations

import bpy

ROLE = "flail_role"  # on an object: handle, link, head, armature, body, target, ...
INDEX = "flail_index"  # on a link: its place in the chain, from the handle
OWNER = "flail_owner_object"  # on a flail part (or a rigid-body bake): the armature object it belongs to
OWNER_NAME = "flail_owner"  # the same by name: what versions before OWNER wrote (a rename breaks it)
FLAIL_ROLES = ("handle", "link", "head")
BAKED = "flail_baked"  # on an action: made by a bake of this add-on (any truthy value)
REPLACED = "flail_previous_action"  # on a baked action: the user's action it replaced, for Clear


def mark_baked(action: bpy.types.Action) -> None:
    """Mark ``action`` as made by a bake, so Clear may take it off again."""
    action[BAKED] = True


def mark_replaced(action: bpy.types.Action, replaced: bpy.types.Action | None) -> None:
    """Note on a baked ``action`` the user's action it replaced, so Clear can give it back (a pointer, so
    a rename keeps it; the user's action also gets a fake user, as it has no other user now)."""
    if replaced is not None:
        action[REPLACED] = replaced
        replaced.use_fake_user = True


def replaced_by_bake(action: bpy.types.Action) -> bpy.types.Action | None:
    """The user's action a baked ``action`` replaced (None when the rig had none)."""
    replaced = action.get(REPLACED)
    if isinstance(replaced, str):  # strikes baked before the pointer: by name
        return bpy.data.actions.get(replaced)
    return replaced if isinstance(replaced, bpy.types.Action) else None


def is_baked(action: bpy.types.Action | None) -> bool:
    """Whether ``action`` was made by a bake of this add-on: by its mark, never by its name (a strike
    baked by 0.x carries only its record, ``flail_decision``)."""
    return action is not None and (bool(action.get(BAKED, False)) or "flail_decision" in action)


# --------------------------------------------------------------------------------------------------
# Objects (and collections, rigid-body bakes) made for one fighter


def mark(block: bpy.types.ID, owner: bpy.types.Object, role: str, index: int | None = None) -> None:
    """Mark ``block`` as made by the add-on for the fighter ``owner``, as its ``role`` (and ``index``)."""
    block[ROLE] = role
    block[OWNER] = owner
    block[OWNER_NAME] = owner.name
    if index is not None:
        block[INDEX] = index
    # An override's custom property is taken back from the library on reload unless it is overridable.
    block.property_overridable_library_set(f'["{OWNER}"]', True)


def owner_of(block: bpy.types.ID, legacy_key: str = OWNER_NAME) -> bpy.types.Object | None:
    """The fighter ``block`` was made for (None when it has none, or it is gone).

    An overridden block belongs to an overridden fighter: a pointer (or a name) that still leads into
    the library leads on to the override of that fighter made beside ``block``."""
    owner = _stored_owner(block, legacy_key)
    override = block.override_library
    if override is None or (owner is not None and owner.library is None):
        return owner
    linked = owner if owner is not None else _stored_owner(override.reference, legacy_key)
    return _override_beside(linked, override) or owner


def _stored_owner(block: bpy.types.ID | None, legacy_key: str) -> bpy.types.Object | None:
    """The owner as ``block`` itself stores it: the pointer, else (older files) the owner's name, looked
    up among the objects of ``block``'s own library (or the local ones)."""
    if block is None:
        return None
    if OWNER in block:
        owner = block[OWNER]
        return owner if isinstance(owner, bpy.types.Object) else None
    name = block.get(legacy_key)
    if not isinstance(name, str):
        return None
    return next((o for o in bpy.data.objects if o.name == name and o.library == block.library), None)


def _override_beside(linked: bpy.types.Object | None, override) -> bpy.types.Object | None:
    """The local override of the linked object ``linked`` in the same override hierarchy as ``override``."""
    if linked is None:
        return None
    found = [
        o
        for o in bpy.data.objects
        if o.override_library is not None
        and o.override_library.reference == linked
        and o.override_library.hierarchy_root == override.hierarchy_root
    ]
    return found[0] if len(found) == 1 else None


def owned(owner: bpy.types.Object, roles, blocks=None) -> list:
    """What the add-on made for ``owner`` among ``blocks`` (bpy.data.objects by default) as one of ``roles``,
    in ``INDEX`` order."""
    blocks = bpy.data.objects if blocks is None else blocks
    found = [b for b in blocks if b.get(ROLE) in roles and owner_of(b) == owner]
    return sorted(found, key=lambda b: b.get(INDEX, 0))


def owned_objects(owner: bpy.types.Object) -> list[bpy.types.Object]:
    """Every object the add-on made for the fighter ``owner`` (flail parts, rigid-body joints, ...)."""
    return [o for o in bpy.data.objects if ROLE in o and owner_of(o) == owner]


def flail_parts(armature: bpy.types.Object) -> dict[str, list[bpy.types.Object]]:
    """The fighter's flail objects by role (handle, link, head); links in chain order."""
    parts: dict[str, list[bpy.types.Object]] = {role: [] for role in FLAIL_ROLES}
    for obj in owned(armature, FLAIL_ROLES):
        parts[obj[ROLE]].append(obj)
    return parts


def fighter_of(obj: bpy.types.Object | None) -> bpy.types.Object | None:
    """The armature ``obj`` is, or the armature it was made for (a flail part, a joint)."""
    if obj is None or obj.type == "ARMATURE":
        return obj
    owner = owner_of(obj) if ROLE in obj else None
    return owner if owner is not None and owner.type == "ARMATURE" else None
