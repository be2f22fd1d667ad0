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

It is also the one home of the other facts the add-on keeps on Blender data: which armature is the
fighter, which actions are baked strikes and what a strike's record on its action holds, when a fighter's
parts make one whole flail and what it was built with, what a target's capsule is, and how a baked action
goes onto the NLA.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import bpy

from ..solvers.quality.report import strike_report
from ..solvers.strike import Strike, impact_index

ROLE = "flail_role"  # on an object: handle, link, head, armature, body, target, ...
INDEX = "flail_index"  # on a link: its place in the chain, from the handle
OWNER = "flail_owner_object"  # on a flail part (or a rigid-body bake): the armature object it belongs to
OWNER_NAME = "flail_owner"  # the same by name: what versions before OWNER wrote (a rename breaks it)
FLAIL_ROLES = ("handle", "link", "head")
BAKED = "flail_baked"  # on an action: made by a bake of this add-on (any truthy value)
REPLACED = "flail_previous_action"  # on a baked action: the user's action it replaced, for Clear
STRIKE = "flail_decision"  # on a rig's baked action: the first field of its strike record (chain actions lack it)
BONE_MAP = "flail_bone_map"  # on a rig's baked action: which bone map found the bones it keys
RIGID_FRAMES = "flail_rigid_frames"  # on an armature: the frames its rigid-body chain was built for
RIGID_SEGMENT = "flail_rigid_segment"  # on an armature: its rigid-body chain's link length (m)
BUILT_SIZES = {  # Weapon field → the mark on the handle recording what the flail was built with
    "handle_length": "flail_built_handle_length",
    "chain_length": "flail_built_chain_length",
    "link_count": "flail_built_link_count",
}
HEAD_MASS = "flail_mass"  # on the head: its mass (kg), for the rigid-body chain
TARGET_HALF_HEIGHT = "flail_half_height"  # on a target: its capsule's half height (m)
TARGET_RADIUS = "flail_radius"  # on a target: its capsule's radius (m)


# --------------------------------------------------------------------------------------------------
# The fighter


def active_armature(context) -> bpy.types.Object | None:
    """The active object when it is an armature (what the panel and the bake work on)."""
    obj = context.active_object
    return obj if obj is not None and obj.type == "ARMATURE" else None


def active_fighter(context) -> bpy.types.Object | None:
    """The active armature, or the armature the active flail part (or joint) was made for."""
    return fighter_of(context.active_object)


def scene_armature(scene, active: bpy.types.Object | None, name: str | None = None) -> bpy.types.Object | None:
    """The fighter of a file: the armature named ``name``, else the scene's only armature, else ``active``
    if it is one; None when the scene has none. LookupError saying why when there is no telling which."""
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "ARMATURE":
            raise LookupError(f"no armature named '{name}' in the file")
        return obj
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    if len(armatures) == 1:
        return armatures[0]
    if active is not None and active.type == "ARMATURE":
        return active
    if not armatures:
        return None
    names = ", ".join(sorted(a.name for a in armatures))
    raise LookupError(f"the file has several armatures ({names}): choose one with --armature")


# --------------------------------------------------------------------------------------------------
# Baked strikes: the actions, their record, the NLA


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
    return action is not None and (bool(action.get(BAKED, False)) or STRIKE in action)


def is_strike(action: bpy.types.Action | None) -> bool:
    """Whether ``action`` is a rig's baked strike (it carries the strike's record), not a chain's."""
    return action is not None and STRIKE in action


def strike_tracks(obj: bpy.types.Object) -> list:
    """The NLA tracks of ``obj`` whose strips hold baked strike actions, bottom to top."""
    animation = obj.animation_data
    if animation is None:
        return []
    return [t for t in animation.nla_tracks if any(is_strike(s.action) for s in t.strips)]


def strike_armatures(scene) -> list[bpy.types.Object]:
    """Armatures in ``scene`` with at least one baked strike on their NLA."""
    return [o for o in scene.objects if o.type == "ARMATURE" and strike_tracks(o)]


def last_strike(armature: bpy.types.Object) -> bpy.types.Action | None:
    """The armature's baked strike: the active action, else the last one pushed to the NLA."""
    animation = armature.animation_data
    if animation is None:
        return None
    if is_strike(animation.action):
        return animation.action
    for track in reversed(animation.nla_tracks):
        for strip in track.strips:
            if is_strike(strip.action):
                return strip.action
    return None


@dataclass(frozen=True)
class BakedStrike:
    """A baked strike as its record places it: where it is (an NLA track, or the armature's active action),
    its frames on the timeline, and what it struck at."""

    name: str
    armature: bpy.types.Object
    action: bpy.types.Action
    track: str | None  # NLA track name, or None for the armature's active action
    first: int
    last: int
    impact: int
    follow_end: int
    target: bpy.types.Object | None


def scene_strikes(scene) -> list[BakedStrike]:
    """Every baked strike in ``scene`` (NLA tracks first, active actions too), by start frame."""
    found = []
    for armature in (o for o in scene.objects if o.type == "ARMATURE"):
        candidates = []
        for track in strike_tracks(armature):
            strip = next(s for s in track.strips if is_strike(s.action))
            candidates.append((track.name, strip.action, track.name))
        active = armature.animation_data.action if armature.animation_data else None
        if is_strike(active) and all(active != c[1] for c in candidates):
            candidates.append((active.name, active, None))
        for name, action, track in candidates:
            record = read_record(action)
            first = int(action.frame_range[0] if record.frame_start is None else record.frame_start)
            frames = action.frame_range[1] - action.frame_range[0] + 1
            count = int(frames if record.frame_count is None else record.frame_count)
            last = first + count - 1
            impact = int((first + last) // 2 if record.impact_frame is None else record.impact_frame)
            phases = record.phase_frames
            follow_end = int(phases["follow_end"]) if phases and "follow_end" in phases else last
            target = bpy.data.objects.get(record.target or "")
            if target is None and hasattr(armature, "flail_strike"):
                target = armature.flail_strike.target
            found.append(BakedStrike(name, armature, action, track, first, last, impact, follow_end, target))
    return sorted(found, key=lambda s: (s.first, s.name))


def write_record(
    action: bpy.types.Action, strike: Strike, frame_start: int, bones: Sequence[str] | None = None
) -> None:
    """Record on a rig's baked ``action`` what the strike was: the panel, Clear, the read-back report and
    the batch report read it there. ``bones`` are the keyed bones where they are not the strike's own
    (a connected pelvis's parent carries its location: ``solvers.connected_bones``)."""
    plan = strike.plan
    action[STRIKE] = plan.decision
    action["flail_zone"] = plan.zone
    action["flail_impact_frame"] = int(frame_start + impact_index(strike))
    if strike.miss_m is not None:
        action["flail_miss_m"] = float(strike.miss_m)
    if strike.head_speed is not None:
        action["flail_head_speed"] = float(strike.head_speed)
    action["flail_frame_start"] = int(frame_start)
    action["flail_frame_count"] = int(strike.frame_count)
    action["flail_phase_seconds"] = strike.phase_seconds  # the wind-up is as long as the steps need
    action["flail_bones"] = list(strike.bone_names if bones is None else bones)
    report = strike_report(strike)  # the motion-quality summary the panel shows
    action["flail_quality"] = report.quality
    action["flail_worst_metric"] = report.worst.name if report.worst else ""
    action["flail_quality_metrics"] = report.summary_json()
    if strike.aim_point is not None:  # E, so a read-back report measures the same miss
        action["flail_aim_point"] = [float(v) for v in strike.aim_point]


@dataclass(frozen=True)
class StrikeRecord:
    """What a rig's baked action records of its strike (``write_record``; the batch adds its name, target
    and phases). A field an earlier version did not write is None."""

    decision: str
    zone: str | None
    impact_frame: int | None
    frame_start: int | None
    frame_count: int | None
    bones: list[str]
    miss_m: float | None
    head_speed: float | None
    quality: str | None
    worst_metric: str | None
    bone_map: str | None
    aim_point: tuple[float, ...] | None
    name: str | None  # the batch's
    target: str | None  # the target's name, the batch's
    phase_frames: dict[str, int] | None  # each phase's first frame on the timeline, the batch's


def plain_value(value):
    """A custom property's value detached from the ID (arrays and groups become lists and dicts)."""
    return value.to_dict() if hasattr(value, "to_dict") else value.to_list() if hasattr(value, "to_list") else value


def read_record(action: bpy.types.Action | None) -> StrikeRecord | None:
    """The strike record on ``action``, or None when it is no rig's baked strike."""
    if not is_strike(action):
        return None
    get = action.get
    aim = get("flail_aim_point")
    return StrikeRecord(
        decision=action[STRIKE],
        zone=get("flail_zone"),
        impact_frame=get("flail_impact_frame"),
        frame_start=get("flail_frame_start"),
        frame_count=get("flail_frame_count"),
        bones=list(get("flail_bones", [])),
        miss_m=get("flail_miss_m"),
        head_speed=get("flail_head_speed"),
        quality=get("flail_quality"),
        worst_metric=get("flail_worst_metric"),
        bone_map=get(BONE_MAP),
        aim_point=None if aim is None else tuple(aim[:]),
        name=get("flail_strike"),
        target=get("flail_target"),
        phase_frames=plain_value(get("flail_phase_frames")),
    )


def record_batch_strike(action: bpy.types.Action, name: str, target: bpy.types.Object, phase_frames: dict) -> None:
    """Add to a rig's strike record what a batch knows of it: its name, its target, its phases' frames."""
    action["flail_strike"] = name
    action["flail_target"] = target.name
    action["flail_phase_frames"] = phase_frames


def push_to_nla(
    obj: bpy.types.Object, action: bpy.types.Action, name: str | None = None, start: int | None = None, hold=True
) -> None:
    """Put ``action`` on a new NLA track of ``obj`` (track and strip named ``name``, default the action's)
    starting at ``start`` (default the action's first frame), and take it off as the active action.
    ``hold=False``: nothing is held outside its frames, so stacked strikes never cover each other."""
    name = action.name if name is None else name
    start = int(action.frame_range[0]) if start is None else start
    animation = obj.animation_data or obj.animation_data_create()
    if animation.action == action:
        animation.action = None
    track = animation.nla_tracks.new()
    track.name = name
    strip = track.strips.new(name, start, action)
    strip.name = name
    if not hold:
        strip.extrapolation = "NOTHING"
        track.select = False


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


def check_complete(armature: bpy.types.Object, parts: dict[str, list[bpy.types.Object]]) -> None:
    """A ValueError, saying what to do, unless ``parts`` (``flail_parts``) make one whole flail: one
    handle, one head and the links numbered from the handle, as many as it was built with. The one rule
    for the bake (``fighter.ensure_flail``) and the rigid-body chain alike."""
    everything = [o for objs in parts.values() for o in objs]
    if not everything:
        raise ValueError(
            f"'{armature.name}' has no complete flail (one handle, links and one head): bake a strike to build one"
        )
    for role in ("handle", "head"):
        if len(parts[role]) > 1:
            raise ValueError(
                f"'{armature.name}' has {len(parts[role])} flails ({role}s {_names(parts[role])}): delete all "
                "but one of them, with their links and heads"
            )
    missing = [role for role in FLAIL_ROLES if not parts[role]]
    handle = parts["handle"][0] if parts["handle"] else None
    built = handle.get(BUILT_SIZES["link_count"]) if handle is not None else None
    numbers = [link.get(INDEX) for link in parts["link"]]
    if not missing and numbers != list(range(built if built is not None else len(numbers))):
        missing.append("links (it has links numbered " + ", ".join(str(n) for n in numbers) + ")")
    if missing:
        raise ValueError(
            f"The flail of '{armature.name}' is missing its {' and '.join(missing)}: delete the rest of it and "
            f"bake again to build a new one (what is left: {_names(everything)})"
        )


def complete_flail(armature: bpy.types.Object) -> dict[str, list[bpy.types.Object]]:
    """The fighter's flail parts by role (``flail_parts``) when they make one whole flail, else the
    ValueError of ``check_complete``."""
    parts = flail_parts(armature)
    check_complete(armature, parts)
    return parts


def _names(objects: list) -> str:
    return ", ".join(o.name for o in objects)


def fighter_and_flail(armature: bpy.types.Object) -> list[bpy.types.Object]:
    """The fighter and every part of its flail: what a bake keys, and Clear takes keys off."""
    return [armature, *(o for objs in flail_parts(armature).values() for o in objs)]


def record_sizes(handle: bpy.types.Object, size) -> None:
    """Note on the handle what the flail is built with (a ``Weapon``'s handle, chain and link count)."""
    for field, key in BUILT_SIZES.items():
        handle[key] = getattr(size, field)


def built_size(handle: bpy.types.Object, field: str) -> float | None:
    """A size the flail was built with, as its handle records it (None where it records none)."""
    key = BUILT_SIZES.get(field)
    return float(handle[key]) if key is not None and key in handle else None


def mark_target(target: bpy.types.Object, radius: float, half_height: float) -> None:
    """Give a target its capsule, which ``scene_io.read_target`` reads back."""
    target[TARGET_HALF_HEIGHT] = half_height
    target[TARGET_RADIUS] = radius


def fighter_of(obj: bpy.types.Object | None) -> bpy.types.Object | None:
    """The armature ``obj`` is, or the armature it was made for (a flail part, a joint)."""
    if obj is None or obj.type == "ARMATURE":
        return obj
    owner = owner_of(obj) if ROLE in obj else None
    return owner if owner is not None and owner.type == "ARMATURE" else None
