"""Keys for a rig whose pelvis is connected to its root (an FBX import's root bone from the floor to the
hips): Blender ignores a connected bone's location, so the translation must ride on an ancestor."""

from __future__ import annotations

import numpy as np
import pytest

from solvers.connected_bones import keys_for_connected
from solvers.footwork import strike_footwork
from solvers.params import StrikeParams, Target, Weapon
from solvers.rig import Rig, forward_kinematics
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike

FIGHTER = fighter_rig()


def with_root_to_hips(rig: Rig, extra_parent: bool = False) -> Rig:
    """``rig`` with its root bone reaching up to the pelvis's head, as the FBX importer builds it; with
    ``extra_parent`` the root hangs, connected too, from one more bone below it (an "Armature" bone)."""
    root, pelvis = rig.index("root"), rig.index("pelvis")
    tails = rig.tails.copy()
    tails[root] = rig.heads[pelvis]
    if not extra_parent:
        return Rig(rig.names, rig.parents, rig.heads, tails, rig.rest_rotations, rig.roles)
    below = np.array([rig.heads[root] - [0.0, 0.0, 0.1]])
    parents = np.concatenate([[-1], np.where(rig.parents < 0, 0, rig.parents + 1)])
    return Rig(
        ("Armature", *rig.names),
        parents,
        np.concatenate([below, rig.heads]),
        np.concatenate([rig.heads[root][None], tails]),
        np.concatenate([rig.rest_rotations[root][None], rig.rest_rotations]),
        rig.roles,
    )


def played(rig: Rig, names, quats, locations, connected) -> np.ndarray:
    """World heads (F, B, 3) as Blender plays the keys: a connected bone's location is ignored."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (quats.shape[0], rig.bone_count, 1))
    loc = np.zeros((quats.shape[0], rig.bone_count, 3))
    for k, name in enumerate(names):
        q[:, rig.names.index(name)] = quats[:, k]
        if name not in connected:
            loc[:, rig.names.index(name)] = locations[:, k]
    return forward_kinematics(rig, q, loc).heads


def strike_on(rig: Rig):
    target = Target(position=(0.3, -1.5, 0.0))
    return plan_strike(rig, Weapon(), target, np.eye(4), StrikeParams(), strike_footwork)


@pytest.mark.parametrize("extra_parent", [False, True], ids=["root-to-hips", "root-connected-too"])
def test_a_connected_pelvis_plays_where_the_solver_put_it(extra_parent):
    rig = with_root_to_hips(FIGHTER, extra_parent)
    strike = strike_on(rig)
    connected = {"pelvis", "root"} if extra_parent else {"pelvis"}
    pelvis = rig.index("pelvis")
    # as keyed, the pelvis's crouch and sway are lost
    naive = played(rig, strike.bone_names, strike.local_quats, strike.local_locations, connected)
    assert np.abs(naive[:, pelvis] - strike.pose.heads[:, pelvis]).max() > 0.01
    names, quats, locations = keys_for_connected(strike, connected)
    heads = played(rig, names, quats, locations, connected)
    below_pelvis = [i for i in range(rig.bone_count) if i >= pelvis]  # the fighter lists parents first
    assert np.abs(heads[:, below_pelvis] - strike.pose.heads[:, below_pelvis]).max() < 1e-9
    carrier = "Armature" if extra_parent else "root"
    assert carrier in names and np.all(locations[:, names.index("pelvis")] == 0.0)


def test_without_connected_moved_bones_the_keys_are_the_strikes():
    strike = strike_on(FIGHTER)
    names, quats, locations = keys_for_connected(strike, {"spine_01", "lowerarm_r"})  # connected, not moved
    assert names == strike.bone_names and quats is strike.local_quats and locations is strike.local_locations
