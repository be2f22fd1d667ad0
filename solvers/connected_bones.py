"""A strike's keys for a rig whose moved bones are *connected* (Blender's Bone.use_connect).

Blender hangs a connected bone's head at its parent's tail and ignores its location keys. An FBX import
connects a child wherever it sits on its parent's axis at the parent's length (a ``root`` bone whose only
child is the pelvis becomes a bone from the floor to the hips, the pelvis connected to it), so the pelvis's
crouch and sway would be lost: the whole body, flail included, would play centimetres off the solver's.
Here the translation moves up to the nearest ancestor that can take a location key; the strike's pose is
unchanged from that bone down, and the ancestor's other children ride along with it.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from .rig import continuous_hemisphere, local_locations_from_world, local_quats_from_world
from .strike import Strike


def keys_for_connected(strike: Strike, connected: Collection[str]) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """``strike``'s keyed bones, local quaternions and local locations (armature units), with every
    location that a ``connected`` bone would ignore carried by its nearest unconnected ancestor (added to
    the keyed bones if need be). Without such bones, the strike's own keys."""
    names, quats, locations = strike.bone_names, strike.local_quats, strike.local_locations
    moved = [n for b, n in enumerate(names) if n in connected and np.any(locations[:, b] != 0.0)]
    if not moved or strike.frame is None or strike.pose is None:
        return names, quats, locations
    rig, pose = strike.frame.rig, strike.pose  # the solve frame (metres)
    heads = pose.heads.copy()
    carriers: set[int] = set()
    for name in moved:
        bone = rig.names.index(name)
        parent = int(rig.parents[bone])
        gap = pose.heads[:, bone] - pose.tails[:, parent]  # what Blender would close: the head at the tail
        carrier = parent
        while rig.names[carrier] in connected:
            carrier = int(rig.parents[carrier])
        heads[:, carrier] += gap  # the carrier's subtree moves by the gap, so the bone lands where it was
        carriers.add(carrier)
    keyed = sorted({rig.names.index(n) for n in names} | carriers)
    all_quats = continuous_hemisphere(local_quats_from_world(rig, pose.rotations))
    all_locations = strike.frame.location_keys(local_locations_from_world(rig, pose.rotations, heads))
    new_locations = np.zeros((strike.frame_count, len(keyed), 3))
    new_quats = np.empty((strike.frame_count, len(keyed), 4))
    for k, bone in enumerate(keyed):
        name = rig.names[bone]
        old = names.index(name) if name in names else None
        new_quats[:, k] = quats[:, old] if old is not None else all_quats[:, bone]
        if bone in carriers:
            new_locations[:, k] = all_locations[:, bone]
        elif old is not None and name not in connected:
            new_locations[:, k] = locations[:, old]
    return tuple(rig.names[b] for b in keyed), new_quats, new_locations
