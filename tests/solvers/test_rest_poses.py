"""Rest poses and conventions (issue 15): the fighter's skeleton rested in a T-pose or another A-pose, its arm
bones rolled any way about their own axes, with or without weapon sockets, and stored Y-up in centimetres
(an FBX import: the object turned 90° about X at scale 0.01), strikes as the plain fighter does: every joint,
the grip and the handle's tip within 1 mm at every frame (solver side; the rig only changes the keys)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.footwork import strike_footwork
from solvers.frame import transform_rig
from solvers.head_first import plan_head_first_strike
from solvers.params import StrikeParams, Target, Weapon
from solvers.request import StrikeRequest
from solvers.rig import Rig
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike

FIGHTER = fighter_rig()
ARM_PARTS = ("upperarm", "lowerarm", "hand", "weapon")
TOLERANCE = 1e-3  # m: the "the same to 1 mm"
Y_UP = Rotation.from_euler("x", 90, degrees=True).as_matrix()
FBX = np.eye(4)
FBX[:3, :3] = 0.01 * Y_UP  # an FBX armature object: turned 90° about X, scale 0.01 (its data Y-up, in centimetres)


def rested(rig: Rig, below_horizontal_deg: float, rolls: np.ndarray | None = None) -> Rig:
    """``rig`` (the fighter: arms 40° below horizontal) with its arms rested ``below_horizontal_deg`` below
    horizontal (0: a T-pose) and arm bone ``k`` of each side rolled ``rolls[k]`` radians about its own Y."""
    heads, tails, rest = rig.heads.copy(), rig.tails.copy(), rig.rest_rotations.copy()
    for side, sign in (("l", 1.0), ("r", -1.0)):
        shoulder = rig.heads[rig.index(f"upperarm_{side}")]
        raise_ = Rotation.from_rotvec([0.0, sign * math.radians(below_horizontal_deg - 40.0), 0.0]).as_matrix()
        for k, part in enumerate(ARM_PARTS):
            if not rig.has_role(f"{part}_{side}"):
                continue
            i = rig.index(f"{part}_{side}")
            roll = Rotation.from_rotvec([0.0, 0.0 if rolls is None else rolls[k], 0.0]).as_matrix()
            heads[i] = shoulder + raise_ @ (rig.heads[i] - shoulder)
            tails[i] = shoulder + raise_ @ (rig.tails[i] - shoulder)
            rest[i] = raise_ @ rig.rest_rotations[i] @ roll
    return Rig(rig.names, rig.parents, heads, tails, rest, rig.roles)


def without_sockets(rig: Rig) -> Rig:
    """``rig`` without its weapon bones (as Mixamo and most imported rigs come): the grip is then in the fist."""
    keep = [i for i, n in enumerate(rig.names) if not n.startswith("weapon_")]
    index = {old: new for new, old in enumerate(keep)}
    parents = np.array([index[rig.parents[i]] if rig.parents[i] >= 0 else -1 for i in keep])
    roles = {r: n for r, n in rig.roles.items() if not r.startswith("weapon_")}
    names = tuple(rig.names[i] for i in keep)
    return Rig(names, parents, rig.heads[keep], rig.tails[keep], rig.rest_rotations[keep], roles)


def world_paths(rig: Rig, world: np.ndarray, target: Target, params: StrikeParams) -> dict[str, np.ndarray]:
    """What a strike puts in the world: every bone's head (by name), the grip and the handle's tip, per frame."""
    s = plan_strike(rig, Weapon(), target, world, params, strike_footwork)
    heads = s.frame.pose_to_world(s.pose).heads
    out = {name: heads[:, i] for i, name in enumerate(s.frame.rig.names)}
    out.update(grip=s.socket_path, tip=s.handle_tip)
    return out


def largest_gap(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    """Metres: the farthest any shared point of ``a`` is from ``b``'s at any frame."""
    shared = sorted(set(a) & set(b))
    assert "hand_r" in shared and "grip" in shared and "tip" in shared
    return max(float(np.linalg.norm(a[k] - b[k], axis=-1).max()) for k in shared)


STRIKES = [
    ("side_swing", (0.3, -1.5, 0.0)),
    ("overhead", (-0.5, -1.2, 0.0)),
    ("side_swing", (1.4, -0.2, 0.0)),  # a lunge to the left
]


@pytest.mark.parametrize("kind, position", STRIKES)
@pytest.mark.parametrize("below", [0.0, 20.0, 60.0])  # a T-pose and two A-poses
@pytest.mark.parametrize("sockets", [True, False])
def test_a_t_pose_or_a_pose_rest_strikes_like_the_fighter(
    kind: str, position: tuple, below: float, sockets: bool
) -> None:
    plain = FIGHTER if sockets else without_sockets(FIGHTER)
    params, target = StrikeParams(strike_type=kind), Target(position=position)
    reference = world_paths(plain, np.eye(4), target, params)
    other = world_paths(rested(plain, below), np.eye(4), target, params)
    assert largest_gap(reference, other) < TOLERANCE


@settings(max_examples=10, deadline=None)
@given(
    below=st.floats(0.0, 70.0),
    rolls=st.lists(st.floats(-math.pi, math.pi), min_size=4, max_size=4),
    sockets=st.booleans(),
)
def test_any_arm_rest_and_bone_roll_stored_y_up_in_centimetres_strikes_like_the_fighter(
    below: float, rolls: list[float], sockets: bool
) -> None:
    """The arms rested anywhere from a T-pose to 70° down, each arm bone rolled, the whole rig stored as an FBX
    import stores it (armature data Y-up in cm under the object's 90° turn about X at scale 0.01)."""
    plain = FIGHTER if sockets else without_sockets(FIGHTER)
    params, target = StrikeParams(), Target(position=(0.3, -1.5, 0.0))
    reference = world_paths(plain, np.eye(4), target, params)
    world_rig = rested(plain, below, np.array(rolls))
    stored = transform_rig(world_rig, Y_UP.T, 100.0, np.zeros(3))  # what the object's matrix puts back
    assert largest_gap(reference, world_paths(stored, FBX, target, params)) < TOLERANCE


@pytest.mark.slow
def test_the_aimed_bake_on_a_t_pose_fbx_rig_without_sockets_hits_as_on_the_fighter() -> None:
    """What Bake runs (the head-first aim, the chain simulated), on a Mixamo-like rig: a T-pose, rolled arm
    bones, no sockets, Y-up in centimetres. The hand stays within 1 mm at every frame and the head up to the
    impact; after it the chain buckles and settles, and rounding decides how (0.85 mm here; the same spread
    as across CPU kernels, test_kernels.py)."""
    plain = without_sockets(FIGHTER)
    target = Target(position=(0.3, -1.5, 0.0))
    ref = plan_head_first_strike(StrikeRequest(plain, Weapon(), target, np.eye(4), StrikeParams(), strike_footwork))
    rig = transform_rig(rested(plain, 0.0, np.array([0.3, -1.0, 2.0, 0.5])), Y_UP.T, 100.0, np.zeros(3))
    other = plan_head_first_strike(StrikeRequest(rig, Weapon(), target, FBX, StrikeParams(), strike_footwork))
    assert other.impact_frame == ref.impact_frame and other.aim_evaluations == ref.aim_evaluations
    assert float(np.linalg.norm(other.hand_path - ref.hand_path, axis=-1).max()) < TOLERANCE
    head_gap = np.linalg.norm(other.chain.positions[:, -1] - ref.chain.positions[:, -1], axis=-1)
    assert float(head_gap[: ref.impact_frame + 1].max()) < TOLERANCE
