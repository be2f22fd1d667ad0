"""One strike, end to end: decide, plan the hand, twist the torso, solve the arms, key the bones.

The pipeline follows the thesis's final flowchart (fig. 4.1): measure the target (decision.py), move
the feet if needed (the footwork hook), twist the torso and wind the arm up (torso.py), plan the hand
(trajectory.py), strike and follow through, recover. All planning runs in the solve frame
(frame.py); the upper body is planned in the *body frame* — the fighter as it stands at the impact —
and carried by the footwork's per-frame body transform, so a lunge or a turn moves everything above
the legs rigidly while the legs come from the footwork itself.

``plan_strike`` returns a frozen :class:`Strike` with keys ready for Blender (bone-local quaternions,
armature-unit locations) and world-space paths for the chain solver. Its inputs are a
:class:`solvers.request.StrikeRequest`, checked when it is made; ``strike_planner`` takes one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .chain.spec import Capsules, ChainMotion
from .decision import ARM_USE, Plan, arm_reach, grip_offset, leg_length, plan
from .footwork import footwork_frames
from .footwork_plan import LEG_ROLES, Footwork, FootworkRequest, FootworkResult
from .frame import SolveFrame
from .geometry import FORWARD, SIDES, UP, rot_z, signed_angle, yaw_vectors
from .head_path import TipPath
from .limbs import (
    HAND_TURN_RATE,
    IMPACT_MAX_FLEXION,
    MAX_FLEXION,
    MIN_ARM_FLEXION,
    Limb,
    aim_end,
    arm_turn_bound,
    axis_angle_matrix,
    hip_positions,
    limb_from_rig,
    limit_rotation_rate,
    offset_limb,
    rotate_toward,
    solve_limb,
    solve_limb_path,
)
from .params import StrikeParams, Target, Weapon
from .phases import phase_frames, phase_seconds
from .request import StrikeRequest, check_request
from .rig import (
    Pose,
    Rig,
    continuous_hemisphere,
    forward_kinematics,
    heads_from_world,
    is_ancestor,
    local_locations_from_world,
    local_quats_from_world,
    normalized,
    subtree,
)
from .torso import TWIST_ROLES, look_curve, torso_world_rotations, turn_following, twist_curve
from .trajectory import (
    AimTarget,
    ArmSetup,
    BodyCylinder,
    HandTrajectory,
    body_vector,
    end_point,
    guard_hand,
    hand_trajectory,
)

BACK = -FORWARD
CLAVICLE_SHARE = 0.15  # the clavicle turns this share of the way toward the hand ...
CLAVICLE_MAX = math.radians(12.0)  # ... but no more than this
OFF_CLAVICLE_SHARE = 0.08
RECOVERY_TURN_RATE = math.radians(540.0)  # rad/s the fist turns at most after the follow-through (limbs)
HAND_TWIST_LIMIT = math.radians(90.0)  # forearm pronation/supination carried by the hand's roll
GUARD_BRACE = 0.03  # m the guard hand pulls in toward the chest at the impact
TORSO_SHARE_OF_SHOULDERS = 0.9  # torso radius as a share of half the shoulder width
HAND_CLEARANCE = 0.06  # m kept between a hand's path and the torso
IMPACT_TOLERANCE = 1e-3  # m: the hand reaches the planned impact point within this, or a warning says why
TIP_FLEXION_MARGIN = math.radians(5.0)  # the tip-reaching arm's virtual flexion stays this short of 180°


# --------------------------------------------------------------------------------------------------
# the footwork hook


def leg_limb(rig: Rig, side: str) -> Limb:
    """The leg as a hinge limb: flexing the knee swings the foot backward."""
    return limb_from_rig(rig, f"thigh_{side}", f"calf_{side}", f"foot_{side}", BACK)


def hips_for(rig: Rig, pelvis_rotation: np.ndarray, pelvis_head: np.ndarray, side: str) -> np.ndarray:
    """Thigh heads (F, 3) for a posed pelvis; a thigh not hanging below the pelvis keeps its rest place."""
    if is_ancestor(rig, rig.index("pelvis"), rig.index(f"thigh_{side}")):
        return hip_positions(rig, pelvis_rotation, pelvis_head, side)
    return np.broadcast_to(rig.heads[rig.index(f"thigh_{side}")], pelvis_head.shape).copy()


def planted_legs(
    rig: Rig, pelvis_rotation: np.ndarray, pelvis_head: np.ndarray, feet: Mapping[str, np.ndarray] | None = None
) -> dict[str, np.ndarray]:
    """Leg world rotations that keep each foot where ``feet`` says (default: its rest place), flat.

    Knee IK toward a pole in front of the knee along the foot; usable by a footwork module too.
    """
    out: dict[str, np.ndarray] = {}
    frames = pelvis_head.shape[0]
    for side in SIDES:
        limb = leg_limb(rig, side)
        hip = hips_for(rig, pelvis_rotation, pelvis_head, side)
        ankle = rig.heads[limb.end] if feet is None else feet[side]
        ankle = np.broadcast_to(ankle, hip.shape)
        toe = rig.tails[rig.index(f"ball_{side}")] - rig.heads[limb.end]
        ahead = normalized(toe * [1.0, 1.0, 0.0], fallback=FORWARD)
        pole = 0.5 * (hip + ankle) + ahead * limb.max_reach
        leg = solve_limb(limb, hip, ankle, pole)
        out[f"thigh_{side}"] = leg.upper_rotation
        out[f"calf_{side}"] = leg.lower_rotation
        foot_rest = rig.rest_rotations[limb.end]
        out[f"foot_{side}"] = np.broadcast_to(foot_rest, (frames, 3, 3)).copy()
    return out


def planted_feet(request: FootworkRequest) -> FootworkResult:
    """The default footwork: the feet stay planted where they stand and the body does not travel."""
    frames = request.phases.frame_count
    legs = planted_legs(request.rig, request.pelvis_rotation, request.pelvis_head)
    return FootworkResult(body_transform=np.broadcast_to(np.eye(4), (frames, 4, 4)).copy(), leg_rotations=legs)


# --------------------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True)
class Strike:
    """A solved strike: keys for the animated bones plus world paths of the hand and the weapon socket.

    The chain solver fills ``chain``, ``body_capsules``, ``impact_frame``, ``head_speed``, ``miss_m``,
    ``contact_point``, ``contact_frame`` and ``chain_stretch_max`` with ``dataclasses.replace``
    (:func:`solvers.strike_chain.attach_chain`).
    ``aim_point`` is always set: the point E the blow is meant to land on (formula 3.2's height on the target
    capsule's side facing the shoulder, world; the head-first planner holds its height to the capsule's
    straight side, ``solvers.head_first.on_target``, and turns a side swing's toward the side its head comes
    from, ``solvers.head_path.approach_point``).
    """

    bone_names: tuple[str, ...]
    local_quats: np.ndarray  # (F, B, 4) w-first, bone-local, hemisphere-continuous over frames
    local_locations: np.ndarray  # (F, B, 3) armature units, in each bone's rest frame; 0 but root/pelvis
    fps: float
    frame_count: int
    phases: dict[str, int]
    plan: Plan
    warnings: list[str]
    hand_path: np.ndarray  # (F, 3) world: the striking hand's wrist (hand bone head)
    socket_path: np.ndarray  # (F, 3) world: the weapon socket (or the grip in the hand)
    socket_rotation: np.ndarray  # (F, 3, 3) world: columns are the socket's axes, +Y the handle
    handle_tip: np.ndarray  # (F, 3) world: socket + handle_length along the socket's +Y
    frame: SolveFrame | None = None
    pose: Pose | None = None  # (F, all bones) in the solve frame, from forward kinematics of the keys
    trajectory: HandTrajectory | None = None  # the planned hand, body frame
    planned_hand: np.ndarray | None = None  # (F, 3) planned wrist in the solve frame (the reached one under a tip_path)
    impact_hand_error: float = (
        0.0  # m between the reached and the planned wrist (the tip, under a tip_path) at the impact
    )
    strike_side: str = "r"
    chain: ChainMotion | None = None
    body_capsules: Capsules | None = None  # (F, K) world: the wielder's capsules the chain was simulated against
    impact_frame: int | None = None
    head_speed: float | None = None
    miss_m: float | None = None
    contact_point: np.ndarray | None = field(default=None)
    aim_point: np.ndarray | None = None  # (3,) world: E, where the head should touch the target
    hand_impact_frame: int | None = None  # frame the hand reaches its end point B (the hand plan's impact)
    contact_frame: int | None = None  # first frame of the blow at which the head touches the target
    chain_stretch_max: float | None = None  # worst relative link/total length error over all frames
    aim_evaluations: int = 0  # chain simulations the aimed planner spent (0: not aimed)

    @property
    def phase_seconds(self) -> dict[str, float]:
        """Each phase's length (s): the wind-up waits for the feet, the rest keep the thesis's (issue 16)."""
        return phase_seconds(self.phases, self.fps)

    @property
    def decision(self) -> str:
        return self.plan.decision

    @property
    def speed_into_target(self) -> float | None:
        """m/s the head moves into the target (along the surface's inward normal) as it first touches it in
        the blow (``contact_frame``); None where it does not touch it. The head's speed (``head_speed``) can
        be high while it only brushes the surface: this part is what lands."""
        if self.chain is None or self.contact_frame is None:
            return None
        return float(self.chain.contact_speed[self.contact_frame])


def impact_index(strike: Strike) -> int:
    """The blow's frame (from the strike's first) as the Bake operator marks it: where the chain's head
    meets the target (``impact_frame``, set by ``strike_chain.attach_chain``), else the planned impact."""
    return int(strike.impact_frame if strike.impact_frame is not None else strike.phases["impact"])


# --------------------------------------------------------------------------------------------------
# validation


def _check_tip_path(tip_path: object, frames: int) -> np.ndarray:
    """``tip_path``'s tip (frames, 3), or ValueError naming what is wrong."""
    if not isinstance(tip_path, TipPath):
        raise ValueError(f"tip_path must be a solvers.head_path.TipPath; got {type(tip_path).__name__}")
    tip = np.asarray(tip_path.tip, dtype=float)
    if tip.shape != (frames, 3) or not np.all(np.isfinite(tip)):
        raise ValueError(f"tip_path.tip must be finite with shape ({frames}, 3), one point per frame; got {tip.shape}")
    if tip_path.elbow_side is not None:
        side = np.asarray(tip_path.elbow_side, dtype=float)
        if side.shape not in ((3,), (frames, 3)) or not np.all(np.isfinite(side)):
            raise ValueError(
                f"tip_path.elbow_side must be finite with shape (3,) or ({frames}, 3), one direction per frame; "
                f"got {side.shape}"
            )
    return tip


_CHAINS = (
    ("pelvis", "spine_01"),
    ("spine_01", "neck"),
    ("neck", "head"),
    *(("spine_01", f"clavicle_{s}") for s in SIDES),
    *((f"clavicle_{s}", f"upperarm_{s}") for s in SIDES),
    *((f"upperarm_{s}", f"lowerarm_{s}") for s in SIDES),
    *((f"lowerarm_{s}", f"hand_{s}") for s in SIDES),
    *((f"thigh_{s}", f"calf_{s}") for s in SIDES),
    *((f"calf_{s}", f"foot_{s}") for s in SIDES),
    *((f"foot_{s}", f"ball_{s}") for s in SIDES),
)


def check_rig(rig: Rig) -> None:
    """The hierarchy the strike relies on: each pair (above, below) on one parent chain."""
    for above, below in _CHAINS:
        if not is_ancestor(rig, rig.index(above), rig.index(below)):
            raise ValueError(
                f"rig: {below} ('{rig.roles[below]}') must hang below {above} ('{rig.roles[above]}') in the hierarchy"
            )
    for role in ("spine_02", "spine_03"):
        if rig.has_role(role) and not is_ancestor(rig, rig.index("pelvis"), rig.index(role)):
            raise ValueError(f"rig: {role} ('{rig.roles[role]}') must hang below the pelvis")


# --------------------------------------------------------------------------------------------------
# posing helpers


def _world_rotations(
    rig: Rig,
    frames: int,
    explicit: Mapping[int, np.ndarray],
    base: np.ndarray | None = None,
    bones: Sequence[int] | None = None,
) -> np.ndarray:
    """World rotations (F, B, 3, 3): explicit bones as given, the others following their parents; with
    ``base`` (F, B, 3, 3) only ``bones`` (a subtree) anew, the others kept."""
    rel_rot, _ = rig.parent_relative_rest()
    world = np.empty((frames, rig.bone_count, 3, 3)) if base is None else base.copy()
    for i in range(rig.bone_count) if base is None else bones:
        p = rig.parents[i]
        if i in explicit:
            world[:, i] = explicit[i]
        elif p < 0:
            world[:, i] = rig.rest_rotations[i]
        else:
            world[:, i] = world[:, p] @ rel_rot[i]
    return world


def _world_pass(
    rig: Rig, frames: int, explicit: Mapping[int, np.ndarray], located: Mapping[int, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations and heads (F, B, …): explicit bones as given, the others following their parents."""
    world = _world_rotations(rig, frames, explicit)
    return world, heads_from_world(rig, world, located)


@dataclass(frozen=True)
class _Keying:
    """A strike's keys and their pose in the solve frame, for all bones but the striking arm's subtree,
    which every candidate of the head-first planner poses anew (:meth:`with_arm`); the rest is the same
    for all of them, so it is converted once. Each bone's arithmetic is its own: the bits are a full pass's."""

    rig: Rig
    arm: list[int]  # the striking arm's subtree
    animated: list[int]  # the keyed bones
    world: np.ndarray  # (F, B, 3, 3) solve-frame world rotations
    quats: np.ndarray  # (F, B, 4) local rotation keys
    locations: np.ndarray  # (F, B, 3) local location keys: the located bones' (root, pelvis), else 0
    pose: Pose  # forward kinematics of the keys

    def with_arm(self, rotations: Mapping[int, np.ndarray]) -> tuple[np.ndarray, Pose]:
        """Local quats (F, B, 4) and their pose with the arm's explicit bones at ``rotations`` (solve frame)."""
        frames = len(self.world)
        world = _world_rotations(self.rig, frames, rotations, base=self.world, bones=self.arm)
        quats = local_quats_from_world(self.rig, world, base=self.quats, bones=self.arm)
        return quats, forward_kinematics(self.rig, quats, self.locations, base=self.pose, bones=self.arm)


def _keying(
    rig: Rig,
    rb: np.ndarray,
    tb: np.ndarray,
    explicit: Mapping[int, np.ndarray],
    pelvis_head: np.ndarray,
    leg_rotations: Mapping[str, np.ndarray],
    arm_upper: int,
) -> _Keying:
    """Everything but the striking arm into the solve frame: the body transform (rb, tb) carries the upper
    body (``explicit``, body frame) and the pelvis, the footwork's legs are given."""
    frames = len(rb)
    solve_explicit = {i: rb @ rot for i, rot in explicit.items()}
    located = {rig.index("pelvis"): np.einsum("fij,fj->fi", rb, pelvis_head) + tb}
    if rig.has_role("root"):
        root = rig.index("root")
        solve_explicit[root] = rb @ rig.rest_rotations[root]
        located[root] = rb @ rig.heads[root] + tb
    for role, rot in leg_rotations.items():
        if role not in LEG_ROLES:
            raise ValueError(f"footwork: leg_rotations has role '{role}'; allowed: {', '.join(LEG_ROLES)}")
        rot = np.asarray(rot, float)
        if rot.shape != (frames, 3, 3) or not np.all(np.isfinite(rot)):
            raise ValueError(f"footwork: leg_rotations['{role}'] must be finite with shape ({frames}, 3, 3)")
        solve_explicit[rig.index(role)] = rot
    world, heads = _world_pass(rig, frames, solve_explicit, located)
    quats = local_quats_from_world(rig, world)
    locations = np.zeros((frames, rig.bone_count, 3))
    all_locations = local_locations_from_world(rig, world, heads)
    for i in located:
        locations[:, i] = all_locations[:, i]
    arm = subtree(rig, arm_upper)
    # the arm's explicit bones are roles: keyed whichever rotations they get
    animated = sorted({rig.index(role) for role in rig.roles if not role.startswith("weapon_")} | set(solve_explicit))
    pose = forward_kinematics(rig, quats, locations)
    return _Keying(rig, arm, animated, world, quats, locations, pose)


def _handle_axis_local(rig: Rig, side: str) -> np.ndarray:
    """The handle's direction in the hand bone's frame: the socket's +Y, or forward across the fist."""
    hand_rest = rig.rest_rotations[rig.index(f"hand_{side}")]
    if rig.has_role(f"weapon_{side}"):
        return hand_rest.T @ rig.rest_rotations[rig.index(f"weapon_{side}")][:, 1]
    y = hand_rest[:, 1]
    ahead = normalized(FORWARD - (FORWARD @ y) * y, fallback=np.cross(y, UP))
    return hand_rest.T @ ahead


def _wrist_bend(rig: Rig, side: str, angle: float) -> np.ndarray:
    """The hand's rotation off its forearm (hand-local) that tilts the handle ``angle`` toward the hand's +Y."""
    h = _handle_axis_local(rig, side)
    axis = normalized(np.cross(h, np.array([0.0, 1.0, 0.0])), fallback=np.array([1.0, 0.0, 0.0]))
    return axis_angle_matrix(axis, angle)


def _tip_local(rig: Rig, side: str, handle_length: float, bend: np.ndarray) -> np.ndarray:
    """The handle's tip from the hand bone's head, in the hand's rest frame, the wrist bent by ``bend``."""
    hand = rig.index(f"hand_{side}")
    socket, socket_rot = _grip_frame(rig, side, rig.heads, rig.rest_rotations)
    tip = socket + handle_length * socket_rot[:, 1]
    return bend @ (rig.rest_rotations[hand].T @ (tip - rig.heads[hand]))


def _socket_local(rig: Rig, side: str) -> tuple[np.ndarray, np.ndarray]:
    """A grip frame in the hand's frame when the rig has no socket: offset and rotation (+Y = handle)."""
    hand = rig.index(f"hand_{side}")
    h = _handle_axis_local(rig, side)
    y = np.array([0.0, 1.0, 0.0])
    z = normalized(y - (y @ h) * h)
    rot = np.stack([np.cross(h, z), h, z], axis=-1)
    return np.array([0.0, 0.5 * rig.lengths[hand], 0.0]), rot


def _grip_frame(rig: Rig, side: str, heads: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the hand holds the handle, for bone heads (..., B, 3) and orientations (..., B, 3, 3) of
    ``rig``: the weapon socket's head and axes where the rig has one, else the grip frame in the hand."""
    if rig.has_role(f"weapon_{side}"):
        sock = rig.index(f"weapon_{side}")
        return heads[..., sock, :], rotations[..., sock, :, :]
    hand = rig.index(f"hand_{side}")
    offset, rot_local = _socket_local(rig, side)
    return heads[..., hand, :] + rotations[..., hand, :, :] @ offset, rotations[..., hand, :, :] @ rot_local


@dataclass(frozen=True)
class RestGrip:
    """Where the solver holds the handle with the rig in its rest pose (see :func:`rest_grip`)."""

    role: str  # the bone that carries the handle: weapon_{side} where the rig has it, else hand_{side}
    position: np.ndarray  # (3,) world, metres: the grip, where the handle's axis passes through the fist
    rotation: np.ndarray  # (3, 3) world axes as columns (no scale); +Y runs along the handle to its tip


def rest_grip(rig: Rig, world_matrix: np.ndarray, side: str) -> RestGrip:
    """The grip in the rig's rest pose, exactly as :func:`plan_strike` holds the handle in every frame
    (``Strike.socket_path`` and ``socket_rotation``), so a handle built here rides in the fist.

    ``rig`` is in armature space as Blender stores it, ``world_matrix`` the armature object's."""
    if side not in SIDES:
        raise ValueError(f"side must be 'l' or 'r'; got {side!r}")
    frame = SolveFrame.from_armature(world_matrix, rig)
    srig = frame.rig
    position, rotation = _grip_frame(srig, side, srig.heads, srig.rest_rotations)
    role = f"weapon_{side}" if srig.has_role(f"weapon_{side}") else f"hand_{side}"
    return RestGrip(role, frame.to_world(position), frame.rotations_to_world(rotation))


def _planar_transform(yaw_deg: float, displacement: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """4×4: turn about +Z through the fighter's centre by ``yaw_deg`` and move on the ground."""
    m = np.eye(4)
    r = rot_z(np.array(math.radians(yaw_deg)))
    c = np.array([centre[0], centre[1], 0.0])
    m[:3, :3] = r
    m[:3, 3] = c - r @ c + np.array([displacement[0], displacement[1], 0.0])
    return m


def _empty(frame: SolveFrame, the_plan: Plan, params: StrikeParams, warnings: list[str]) -> Strike:
    zero = np.zeros((0, 3))
    return Strike(
        bone_names=(),
        local_quats=np.zeros((0, 0, 4)),
        local_locations=np.zeros((0, 0, 3)),
        fps=float(params.fps),
        frame_count=0,
        phases={},
        plan=the_plan,
        warnings=warnings,
        hand_path=zero,
        socket_path=zero,
        socket_rotation=np.zeros((0, 3, 3)),
        handle_tip=zero,
        frame=frame,
        strike_side=params.strike_side,
    )


# --------------------------------------------------------------------------------------------------
# the pipeline


def plan_strike(
    rig: Rig,
    weapon: Weapon,
    target: Target,
    world_matrix: np.ndarray,
    params: StrikeParams | None = None,
    footwork: Footwork | None = None,
    *,
    tip_path: TipPath | None = None,
) -> Strike:
    """Solve one strike of ``rig`` (armature space, as Blender stores it) at ``target`` (world): the
    :class:`StrikeRequest` of these arguments, planned in one go.

    ``footwork`` provides root motion and legs for the plan (see :class:`FootworkRequest`); without it
    the feet stay planted and a planned lunge, step back or turn is reported in ``warnings`` instead.
    An out-of-reach target gives a Strike with no frames and the reason in ``plan.reason``.
    ``tip_path`` replaces the hand's plan: the arm then puts the handle's tip on it at every frame, the
    wrist held still (the head-first planner, solvers.head_first, derives it from the head's path).
    """
    return strike_planner(StrikeRequest(rig, weapon, target, world_matrix, params, footwork))(tip_path)


def strike_planner(request: StrikeRequest) -> Callable[[TipPath | None], Strike]:
    """``plan_strike`` in two stages: this solves all but the striking arm of ``request``, and returns
    the function that finishes a strike for a ``tip_path`` (None: the thesis's hand plan).

    Why: the body (decision, footwork, torso, clavicles, guard arm, the thesis's hand plan) does not
    depend on the tip path, so the head-first planner solves it once for all its candidates; each
    finished strike is the one ``plan_strike`` gives for the same arguments, bit for bit.
    """
    request = check_request(request)
    weapon, target, params, footwork = request.weapon, request.target, request.params, request.footwork
    frame = SolveFrame.from_armature(request.world_matrix, request.rig)
    srig = frame.rig
    check_rig(srig)
    side = params.strike_side
    off = "l" if side == "r" else "r"
    arm = limb_from_rig(srig, f"upperarm_{side}", f"lowerarm_{side}", f"hand_{side}", FORWARD)
    off_arm = limb_from_rig(srig, f"upperarm_{off}", f"lowerarm_{off}", f"hand_{off}", FORWARD)
    for leg_side in SIDES:  # measured here so a broken leg fails before anything is computed
        leg_limb(srig, leg_side)

    base = frame.to_solve(np.asarray(target.position, float))
    the_plan = plan(srig, weapon, base, target.half_height, target.radius, params)
    warnings: list[str] = []
    if the_plan.decision == "out_of_reach":
        empty = _empty(frame, the_plan, params, [the_plan.reason])
        return lambda tip_path=None: empty

    # the wind-up and the recovery as long as the steps need (issue 16); without footwork the feet stay put
    needs = (
        footwork_frames(srig, the_plan.decision, the_plan.displacement, math.radians(the_plan.turn_deg), params)
        if footwork is not None
        else (0, 0)
    )
    phases = phase_frames(params, *needs)
    frames = phases.frame_count
    centre = the_plan.centre
    if footwork is None:
        if the_plan.decision in ("lunge", "step_back"):
            warnings.append(
                f"plan says {the_plan.decision} by {np.linalg.norm(the_plan.displacement):.2f} m but no footwork "
                "was given: the feet stay planted and the blow is aimed from where the fighter stands"
            )
        if the_plan.turn_deg != 0.0:
            warnings.append(
                f"target is behind ({the_plan.angle:.0f} deg) and no footwork turns the body: the blow is "
                "struck as if the target were in front, where the body faces"
            )
        planned_body = np.eye(4)
        # the plan's turn still sets where the blow goes (the body would face the target after it)
        aim_body = _planar_transform(the_plan.turn_deg, np.zeros(2), centre)
    else:
        planned_body = _planar_transform(the_plan.turn_deg, the_plan.turn_shift + the_plan.displacement, centre)
        aim_body = planned_body
    planned_aim = (base - aim_body[:3, 3]) @ aim_body[:3, :3]
    strike_angle = signed_angle(FORWARD, planned_aim[:2] - centre)

    # torso (formula 3.5) and the stance crouch, in the body frame
    twist = twist_curve(strike_angle, phases, params)
    look = look_curve(strike_angle, phases, params)
    torso = torso_world_rotations(srig, twist, look, params)
    pelvis = srig.index("pelvis")
    pelvis_head = np.broadcast_to(srig.heads[pelvis] - UP * params.crouch * leg_length(srig), (frames, 3)).copy()
    explicit = {srig.index(role): rot for role, rot in torso.items()}

    # the footwork: the body's travel, the pelvis's sway and the legs (solve frame)
    request = FootworkRequest(
        rig=srig,
        plan=the_plan,
        phases=phases,
        params=params,
        pelvis_rotation=explicit[pelvis].copy(),
        pelvis_head=pelvis_head.copy(),
    )
    result = (footwork or planted_feet)(request)
    warnings.extend(result.warnings)
    body_tf = np.asarray(result.body_transform, float)
    if body_tf.shape != (frames, 4, 4) or not np.all(np.isfinite(body_tf)):
        raise ValueError(f"footwork: body_transform must be finite with shape ({frames}, 4, 4); got {body_tf.shape}")
    rb, tb = body_tf[:, :3, :3], body_tf[:, :3, 3]
    if result.pelvis_offset is not None:
        offset = np.asarray(result.pelvis_offset, float)
        if offset.shape != (frames, 3) or not np.all(np.isfinite(offset)):
            raise ValueError(f"footwork: pelvis_offset must be finite with shape ({frames}, 3); got {offset.shape}")
        pelvis_head = pelvis_head + np.einsum("fji,fj->fi", rb, offset)  # into the body frame
    drift = float(np.linalg.norm(body_tf[phases.impact, :3, 3] - planned_body[:3, 3]))
    if drift > 0.05:
        warnings.append(f"footwork ends {drift:.2f} m from the planned body position at the impact")
    impact_tf = body_tf[phases.impact] if footwork is not None else aim_body
    aim_base = (base - impact_tf[:3, 3]) @ impact_tf[:3, :3]  # the target as the body sees it at the impact
    heading = np.unwrap(np.arctan2(rb[:, 1, 0], rb[:, 0, 0]))
    chest_yaw = twist  # the chest's turn against the body, which the hand's plan and the guard ride on
    # a turn: the pelvis leads it, the chest follows and the head looks ahead (without one the heading is
    # exactly constant and the strike stays bit for bit what it was)
    if np.ptp(heading) > 0.0:
        chest_yaw, looking = turn_following(twist, look, heading, params)
        followed = torso_world_rotations(srig, twist, looking, params, chest=chest_yaw)
        explicit.update({srig.index(role): rot for role, rot in followed.items() if role != "pelvis"})
    located = {pelvis: pelvis_head}
    world, heads = _world_pass(srig, frames, explicit, located)

    # the striking hand's plan
    upper, clav = srig.index(f"upperarm_{side}"), srig.index(f"clavicle_{side}")
    grip = grip_offset(srig, side)
    arm_setup = ArmSetup(
        length=arm.max_reach,
        min_reach=arm.reach_at(IMPACT_MAX_FLEXION),
        max_reach=min(ARM_USE * arm_reach(srig, side) - grip, arm.reach_at(MIN_ARM_FLEXION)),
        limit_min=arm.reach_at(MAX_FLEXION),
        limit_max=arm.reach_at(MIN_ARM_FLEXION),
        weapon_reach=grip + weapon.length,
        handle_axis_local=_handle_axis_local(srig, side),
    )
    shoulders = srig.heads[[srig.index("upperarm_l"), srig.index("upperarm_r")]]
    torso_radius = TORSO_SHARE_OF_SHOULDERS * 0.5 * float(np.linalg.norm((shoulders[0] - shoulders[1])[:2]))
    body = BodyCylinder(
        centre=centre,
        radius=torso_radius + HAND_CLEARANCE,
        z_range=(float(pelvis_head[0, 2]), float(heads[0, upper, 2])),
    )
    imp = phases.impact
    aim = AimTarget(base=aim_base, half_height=target.half_height, radius=target.radius)
    stepping = footwork is not None and the_plan.decision in ("lunge", "step_back")
    traj = hand_trajectory(
        params, phases, heads[:, upper], arm_setup, aim, body, chest_yaw=chest_yaw, stepping=stepping
    )
    # E for the real target as the body really stands at the impact (without footwork a turn is not made)
    real_base = (base - tb[imp]) @ rb[imp]
    _, e_body, _ = end_point(
        heads[imp, upper], real_base, target.half_height, params.k, target.radius, 0.0, 0.0, math.inf
    )
    aim_point = frame.to_world(rb[imp] @ e_body + tb[imp])
    if traj.shortfall > 1e-6:
        warnings.append(f"even at full reach the head stops {traj.shortfall:.3f} m short of the aimed point")

    # clavicles follow their hands a little; the guard hand rides on the chest
    chest = max(srig.index(r) for r in TWIST_ROLES if srig.has_role(r))
    off_clav, off_upper = srig.index(f"clavicle_{off}"), srig.index(f"upperarm_{off}")
    guard_rest = guard_hand(srig.heads[off_upper], off_arm.max_reach, off)
    brace = np.sin(np.pi * np.clip(np.arange(frames) / max(phases.impact, 1), 0.0, 1.0)) ** 2
    chest_turn = world[:, chest] @ srig.rest_rotations[chest].T
    guard = heads[:, chest] + np.einsum("fij,j->fi", chest_turn, guard_rest - srig.heads[chest])
    guard = guard + GUARD_BRACE * brace[:, None] * yaw_vectors(BACK, chest_yaw)
    follows = ((clav, upper, traj.positions, CLAVICLE_SHARE), (off_clav, off_upper, guard, OFF_CLAVICLE_SHARE))
    for c, u, goal, share in follows:
        explicit[c] = rotate_toward(world[:, c], heads[:, u] - heads[:, c], goal - heads[:, c], share, CLAVICLE_MAX)
    world, heads = _world_pass(srig, frames, explicit, located)

    # the arms: two-bone IK, hinge elbows, wrists within their cone; where the elbow's side and the hand's
    # roll are free, they turn no faster than an arm can (limbs.arm_turn_bound): no flips
    arm_turn = arm_turn_bound(params.fps)
    # the guard arm first: it holds the guard hand on the chest whatever the striking arm does
    off_pole_dir = yaw_vectors(normalized(body_vector((0.5, 0.4, -0.8), off)), chest_yaw)
    off_pole = 0.5 * (heads[:, off_upper] + guard) + 0.5 * off_arm.max_reach * off_pole_dir
    off_parent = world[:, srig.parents[off_upper]]
    guard_arm = solve_limb_path(
        off_arm, heads[:, off_upper], guard, off_pole, max_turn=arm_turn, parent_rotation=off_parent
    )
    explicit[off_arm.upper] = guard_arm.upper_rotation
    explicit[off_arm.lower] = guard_arm.lower_rotation
    explicit[off_arm.end] = guard_arm.lower_rotation @ off_arm.end_relative
    keying = _keying(srig, rb, tb, explicit, pelvis_head, result.leg_rotations, arm.upper)
    names = tuple(srig.names[i] for i in keying.animated)
    location_keys = frame.location_keys(keying.locations[:, keying.animated])
    body_warnings = warnings
    tip_arms: dict[float, tuple[np.ndarray, Limb]] = {}  # wrist bend → (its rotation, the arm reaching the tip)

    def tip_arm(wrist_bend: float) -> tuple[np.ndarray, Limb]:
        """The wrist's bend and the virtual arm whose end is the handle's tip: the same for every candidate
        of one bend, so made once."""
        if wrist_bend not in tip_arms:
            bend = _wrist_bend(srig, side, wrist_bend)
            tip_arms[wrist_bend] = bend, offset_limb(arm, srig, _tip_local(srig, side, weapon.handle_length, bend))
        return tip_arms[wrist_bend]

    def finish(tip_path: TipPath | None = None) -> Strike:
        """The strike with the striking arm on ``tip_path`` (None: the thesis's hand plan)."""
        warnings = list(body_warnings)
        arm_rotations: dict[int, np.ndarray] = {}  # the striking arm's, body frame
        planned_tip = None if tip_path is None else _check_tip_path(tip_path, frames)
        if tip_path is not None:
            # the head-first planner's handle tip, reached exactly by an arm whose wrist holds still
            bend, virtual = tip_arm(float(tip_path.wrist_bend))
            shift = virtual.rest_flexion - arm.rest_flexion
            tip_body = np.einsum("fji,fj->fi", rb, frame.to_solve(planned_tip) - tb)
            poles = traj.poles
            if tip_path.elbow_side is not None:  # the spin's own elbow: off the shoulder→tip line, that way
                elbow_world = np.broadcast_to(np.asarray(tip_path.elbow_side, float), (frames, 3))
                side_body = np.einsum("fji,fj->fi", rb, frame.directions_to_solve(elbow_world))
                poles = 0.5 * (heads[:, upper] + tip_body) + 0.5 * arm.max_reach * side_body
            strike_arm = solve_limb_path(
                virtual,
                heads[:, upper],
                tip_body,
                poles,
                min_flexion=max(MIN_ARM_FLEXION + shift, 0.0),
                max_flexion=min(MAX_FLEXION + shift, math.pi - TIP_FLEXION_MARGIN),
                max_turn=arm_turn,
                parent_rotation=world[:, srig.parents[arm.upper]],
            )
            arm_rotations[arm.upper] = strike_arm.upper_rotation
            arm_rotations[arm.lower] = strike_arm.lower_rotation
            arm_rotations[arm.end] = strike_arm.lower_rotation @ arm.end_relative @ bend
        else:
            strike_arm = solve_limb_path(
                arm,
                heads[:, upper],
                traj.positions,
                traj.poles,
                min_flexion=MIN_ARM_FLEXION,
                max_turn=arm_turn,
                parent_rotation=world[:, srig.parents[arm.upper]],
            )
            arm_rotations[arm.upper] = strike_arm.upper_rotation
            arm_rotations[arm.lower] = strike_arm.lower_rotation
            # the hand: the forearm rolls and the wrist bends the handle toward its planned direction
            arm_rotations[arm.end] = aim_end(
                arm,
                strike_arm.lower_rotation,
                arm_setup.handle_axis_local,
                traj.handle_directions,
                math.radians(params.wrist_cone),
                HAND_TWIST_LIMIT,
                arm_turn_bound(params.fps, HAND_TURN_RATE),
            )
            arm_rotations[arm.end] = limit_rotation_rate(
                arm_rotations[arm.end], traj.phases.follow_end, RECOVERY_TURN_RATE / params.fps
            )
        # into the solve frame, where the body transform carries the upper body
        quats, pose = keying.with_arm({i: rb @ rot for i, rot in arm_rotations.items()})
        local_quats = continuous_hemisphere(quats[:, keying.animated])

        # world outputs
        hand = srig.index(f"hand_{side}")
        socket_s, socket_rot_s = _grip_frame(srig, side, pose.heads, pose.rotations)
        socket_w = frame.to_world(socket_s)
        socket_rot_w = frame.rotations_to_world(socket_rot_s)
        handle_tip = socket_w + weapon.handle_length * socket_rot_w[:, :, 1]
        if tip_path is None:
            planned_hand = np.einsum("fij,fj->fi", rb, traj.positions) + tb
            impact_error = float(np.linalg.norm(pose.heads[phases.impact, hand] - planned_hand[phases.impact]))
            if impact_error > IMPACT_TOLERANCE:
                warnings.append(
                    f"the hand misses its planned impact point by {impact_error * 1000:.1f} mm (out of reach)"
                )
        else:  # the plan was the handle's tip: the wrist is where reaching it put it
            planned_hand = pose.heads[:, hand].copy()
            impact_error = float(np.linalg.norm(handle_tip[phases.impact] - planned_tip[phases.impact]))
            if impact_error > IMPACT_TOLERANCE:
                warnings.append(
                    f"the handle's tip misses its planned impact point by {impact_error * 1000:.1f} mm (out of reach)"
                )
        return Strike(
            bone_names=names,
            local_quats=local_quats,
            local_locations=location_keys.copy(),
            fps=float(params.fps),
            frame_count=frames,
            phases=phases.as_dict(),
            plan=the_plan,
            warnings=warnings,
            hand_path=frame.to_world(pose.heads[:, hand]),
            socket_path=socket_w,
            socket_rotation=socket_rot_w,
            handle_tip=handle_tip,
            frame=frame,
            pose=pose,
            trajectory=traj,
            planned_hand=planned_hand,
            impact_hand_error=impact_error,
            strike_side=side,
            aim_point=aim_point,
            hand_impact_frame=imp,
        )

    return finish
