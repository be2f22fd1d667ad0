"""Leg IK for the footwork: thigh–calf by TwoBoneIK with the knee toward its pole, the foot on the ground.

Solve frame (metres, +Z up, rest forward −Y, the character's left +X). Joint positions become bone
rotations through :mod:`solvers.limbs`: the knee bends about its rest hinge axis only, toward a pole in
front of it, so it never bends backwards or sideways and its flexion stays within [0°, 150°].

The foot is posed about its ball joint (the ball bone's head): ``R_foot = Rz(yaw) · Rx(roll) · R_rest``,
``ankle = ball + Rz(yaw) · Rx(roll) · (ankle_rest − ball_rest)``. ``roll`` > 0 lifts the heel (the
same sense as plantarflexion), so rolling onto the ball keeps the ball where it is and the ball bone
flat. Which solver serves which leg, and why not CCD for the pushing leg, is in :func:`solve_legs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .footwork_plan import FootworkPlan
from .geometry import FORWARD, SIDES, angle_about, rot_x, rot_z
from .limbs import Limb, LimbPose, hip_positions, limb_from_rig, solve_limb
from .rig import Rig

__all__ = [
    "ANKLE_DORSI_COMFORT",
    "MAX_HEEL_ROLL",
    "MAX_SWING_PITCH",
    "LegGeometry",
    "ankle_flexion",
    "foot_pose",
    "heel_lift",
    "knee_pole",
    "leg_geometry",
    "solve_knee",
    "solve_leg",
    "solve_legs",
    "toe_rotation",
]

PARTS = ("thigh", "calf", "foot", "ball")
POLE_DISTANCE = 0.5  # m in front of the mid-leg: far enough that the knee plane is the foot's sagittal plane
ANKLE_DORSI_COMFORT = math.radians(25.0)  # dorsiflexion above which the heel lifts (quality limit 45°)
MAX_HEEL_ROLL = math.radians(45.0)  # on the ground the toes (ball bone) stay flat: this is the toe joint's bend
MAX_SWING_PITCH = math.radians(100.0)  # in the air the foot may point further (a high knee); the toes follow past 45°
AIR_ALIGN_HEIGHT = 0.03  # m: a swinging foot this high lies fully in its leg's plane (flat below it)
REACH_SLACK = 1e-6  # m: a hip this much beyond a straight leg still counts as reaching (rounding)
_BISECTIONS = 14  # 45° / 2^14 = 0.003°: the heel stands within 0.01 mm of exact, at half the cost of finer


def _mv(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


@dataclass(frozen=True)
class LegGeometry:
    """One leg's rest data: the hinge limb (solvers.limbs) and the foot about its ball joint."""

    side: str
    limb: Limb  # thigh → calf → foot, knee flexion swings the foot backward
    foot: int
    ball: int
    hip: np.ndarray  # (3,) rest joint positions, solve frame
    ankle: np.ndarray
    ball_joint: np.ndarray  # (3,) ball bone head: the point a rolling foot turns about
    ball_to_ankle: np.ndarray  # (3,) rest vector ball joint → ankle
    toe_length: float  # m, ball joint → toe tip
    foot_rest: np.ndarray  # (3, 3) rest rotations
    ball_rest: np.ndarray
    rest_ankle_angle: float  # rad: signed angle shin → foot (ankle → ball) about the hinge at rest

    @property
    def length(self) -> float:
        return self.limb.max_reach


def leg_geometry(rig: Rig, side: str) -> LegGeometry:
    """Rest data of leg ``side`` ('l' or 'r') of a solve-frame rig, measured once per rig (Rig.derived)."""
    if side not in SIDES:
        raise ValueError(f"side must be 'l' or 'r'; got {side!r}")
    return rig.derived(("leg", side), lambda: _measure_leg(rig, side))


def _measure_leg(rig: Rig, side: str) -> LegGeometry:
    """:func:`leg_geometry`'s measuring."""
    limb = limb_from_rig(rig, f"thigh_{side}", f"calf_{side}", f"foot_{side}", -FORWARD)
    foot, ball = rig.index(f"foot_{side}"), rig.index(f"ball_{side}")
    hip, knee, ankle = (rig.heads[i] for i in (limb.upper, limb.lower, limb.end))
    ball_joint = rig.heads[ball]
    hinge = rig.rest_rotations[limb.upper] @ limb.hinge_local
    return LegGeometry(
        side=side,
        limb=limb,
        foot=foot,
        ball=ball,
        hip=hip.copy(),
        ankle=ankle.copy(),
        ball_joint=ball_joint.copy(),
        ball_to_ankle=ankle - ball_joint,
        toe_length=float(rig.lengths[ball]),
        foot_rest=rig.rest_rotations[foot].copy(),
        ball_rest=rig.rest_rotations[ball].copy(),
        rest_ankle_angle=float(angle_about(ankle - knee, ball_joint - ankle, hinge)),
    )


def foot_pose(
    geom: LegGeometry, ball_joint: np.ndarray, yaw: np.ndarray, roll: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ankle (F, 3) and foot rotation (F, 3, 3) for a ball joint, a yaw and a heel roll (radians)."""
    turn = rot_z(yaw) @ rot_x(roll)
    return np.asarray(ball_joint, float) + _mv(turn, geom.ball_to_ankle), turn @ geom.foot_rest


def knee_pole(hip: np.ndarray, ankle: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """A point in front of the mid-leg along the foot's forward: the knee bends toward it (never back)."""
    return 0.5 * (hip + ankle) + POLE_DISTANCE * _mv(rot_z(yaw), FORWARD)


def solve_knee(geom: LegGeometry, hip: np.ndarray, ankle: np.ndarray, yaw: np.ndarray) -> LimbPose:
    """Thigh–calf by TwoBoneIK (ik.two_bone_ik through limbs.solve_limb), knee toward the pole in front.

    Flexion stays in [0°, 150°] (limbs.MAX_FLEXION): a target too near or too far gets the nearest
    reachable ankle and ``target_error`` says by how much it missed.
    """
    return solve_limb(geom.limb, hip, ankle, knee_pole(hip, ankle, yaw))


def ankle_flexion(geom: LegGeometry, leg: LimbPose, ball_joint: np.ndarray) -> np.ndarray:
    """Ankle flexion (F,) radians from the rest angle about the knee's hinge: + plantar, − dorsiflexion."""
    hinge = _mv(leg.upper_rotation, geom.limb.hinge_local)
    return angle_about(leg.end - leg.mid, ball_joint - leg.end, hinge) - geom.rest_ankle_angle


def heel_lift(
    geom: LegGeometry,
    hip: np.ndarray,
    ball_joint: np.ndarray,
    yaw: np.ndarray,
    min_roll: np.ndarray,
    grounded: np.ndarray | bool = True,
) -> np.ndarray:
    """Smallest heel roll in [min_roll, max] with the ankle reached and not over-dorsiflexed.

    On the ground (``grounded``, max MAX_HEEL_ROLL) the ball stays put, so rolling the foot onto it
    raises the ankle toward a hip that is ahead or high: the pushing leg of the thesis's pairing
    (section 3.6), whose ankle bends against the knee within a limit, without a CCD iteration. In the
    air (max MAX_SWING_PITCH) the same turn points the toes. A fixed count of bisections is vectorised
    over frames and gives the same bits for the same inputs, each frame's its own (so the frames that
    min_roll already serves skip it); where even the max cannot help it is returned (the leg then reaches
    as far as it can).
    """
    yaw = np.asarray(yaw, float)
    hip = np.broadcast_to(np.asarray(hip, float), (*yaw.shape, 3))
    ball_joint = np.broadcast_to(np.asarray(ball_joint, float), (*yaw.shape, 3))
    top = np.where(np.broadcast_to(np.asarray(grounded, bool), yaw.shape), MAX_HEEL_ROLL, MAX_SWING_PITCH)
    floor = np.minimum(np.broadcast_to(np.asarray(min_roll, float), yaw.shape), top)
    roll = floor.copy()
    lifting = ~_heel_ok(geom, hip, ball_joint, yaw, floor)
    if lifting.any():  # each frame bisects on its own, so only the frames the floor fails need to
        hip, ball_joint, yaw = hip[lifting], ball_joint[lifting], yaw[lifting]
        lo, hi = floor[lifting], top[lifting]
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            good = _heel_ok(geom, hip, ball_joint, yaw, mid)
            hi = np.where(good, mid, hi)
            lo = np.where(good, lo, mid)
        roll[lifting] = hi
    return roll


def _heel_ok(
    geom: LegGeometry, hip: np.ndarray, ball_joint: np.ndarray, yaw: np.ndarray, roll: np.ndarray
) -> np.ndarray:
    """Whether a heel roll lets the leg reach its ankle without the ankle bending past ANKLE_DORSI_COMFORT."""
    ankle, _ = foot_pose(geom, ball_joint, yaw, roll)
    leg = solve_knee(geom, hip, ankle, yaw)
    dorsi = -ankle_flexion(geom, leg, ball_joint)
    return (leg.target_error <= REACH_SLACK) & (dorsi <= ANKLE_DORSI_COMFORT)


def toe_rotation(geom: LegGeometry, yaw: np.ndarray, roll: np.ndarray, lift: np.ndarray | float = 0.0) -> np.ndarray:
    """The ball (toe) bone's world rotation: level, unless a foot ``lift`` m up points past MAX_HEEL_ROLL.

    Then the toes follow the foot, but never further down than the lift lets the toe tip clear the ground.
    """
    clear = np.arcsin(np.clip(np.asarray(lift, float) / geom.toe_length, 0.0, 1.0))
    pitch = np.clip(np.asarray(roll, float) - MAX_HEEL_ROLL, 0.0, clear)
    return rot_z(yaw) @ rot_x(pitch) @ geom.ball_rest


def _lateral_alignment(geom: LegGeometry, foot_rot: np.ndarray, hinge: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``weight`` of the smallest turn (about the ankle) that lays the foot's lateral axis on the knee hinge."""
    lateral = _mv(foot_rot, geom.foot_rest.T @ np.array([1.0, 0.0, 0.0]))
    axis = np.cross(lateral, hinge)
    angle = np.arctan2(np.linalg.norm(axis, axis=-1), np.sum(lateral * hinge, axis=-1))
    rotvec = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12) * (weight * angle)[..., None]
    return Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(*rotvec.shape[:-1], 3, 3)


def solve_leg(
    geom: LegGeometry,
    hip: np.ndarray,
    ball_joint: np.ndarray,
    yaw: np.ndarray,
    roll: np.ndarray,
    grounded: np.ndarray | bool = True,
    lift: np.ndarray | float = 0.0,
) -> dict[str, np.ndarray]:
    """World rotations (F, 3, 3) of one leg's thigh, calf, foot and ball, plus the heel roll used.

    The heel may lift further than planned (never less) so the hip reaches and the ankle stays within
    ANKLE_DORSI_COMFORT: on the ground the foot rolls onto its ball, in the air it points its toes.
    A foot ``lift`` m up (fully from AIR_ALIGN_HEIGHT) also turns about the ankle to lie in the leg's
    plane, so a leg swinging out to the side does not roll the ankle; on the ground it stays flat.
    """
    roll = heel_lift(geom, hip, ball_joint, yaw, roll, grounded)
    ankle, foot_rot = foot_pose(geom, ball_joint, yaw, roll)
    leg = solve_knee(geom, hip, ankle, yaw)
    toe_rot = toe_rotation(geom, yaw, roll, lift)
    weight = np.clip(np.asarray(lift, float) / AIR_ALIGN_HEIGHT, 0.0, 1.0) * ~np.asarray(grounded, bool)
    turn = _lateral_alignment(
        geom, foot_rot, _mv(leg.upper_rotation, geom.limb.hinge_local), weight * np.ones(roll.shape)
    )
    return {
        "thigh": leg.upper_rotation,
        "calf": leg.lower_rotation,
        "foot": turn @ foot_rot,
        "ball": turn @ toe_rot,
        "roll": roll,
        "ankle_error": leg.target_error,
    }


def solve_legs(
    rig: Rig, pelvis_rotation: np.ndarray, pelvis_position: np.ndarray, footwork: FootworkPlan
) -> dict[str, np.ndarray]:
    """Bone name → solve-frame world rotation (F, 3, 3) for thigh, calf, foot and ball of both legs.

    ``pelvis_rotation`` (F, 3, 3) and ``pelvis_position`` (F, 3) are the pelvis's final world pose:
    the torso twist (formula 3.5) turns the pelvis, so the hips are where it puts them, not where the
    footwork planned them. Both legs use TwoBoneIK with the pole ahead of the knee (thesis: FootIK for
    the lunging leg). The pushing (grounded) leg gets what the thesis wanted CCD for — an ankle that
    bends against the knee within a limit — from :func:`heel_lift`: the heel rises about the fixed
    ball just enough. The benchmark's CCD (``bench.ik_reference.ccd``) on hip–knee–ankle–ball (hinge
    axes, knee 0–150°, ankle −45–50°, tol 0.1 mm, 100 iterations, from the rest leg) was measured against
    it on the built-in fighter's lunge, step back and turn: it left the ball up to 31 mm off target (54 of
    198 planted frames unconverged) and the heel up to 77 mm below the ground, in the same time; this
    leaves both at 0.
    """
    pelvis_rotation = np.asarray(pelvis_rotation, dtype=float)
    pelvis_position = np.asarray(pelvis_position, dtype=float)
    frames = footwork.root_yaw.shape[0]
    if pelvis_rotation.shape != (frames, 3, 3):
        raise ValueError(f"pelvis_rotation must have shape ({frames}, 3, 3), one per footwork frame")
    if pelvis_position.shape != (frames, 3):
        raise ValueError(f"pelvis_position must have shape ({frames}, 3), one per footwork frame")
    for name, value in (("pelvis_rotation", pelvis_rotation), ("pelvis_position", pelvis_position)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite (no NaN or inf); allowed range: any finite number")
    out: dict[str, np.ndarray] = {}
    for k, side in enumerate(SIDES):
        geom = leg_geometry(rig, side)
        hip = hip_positions(rig, pelvis_rotation, pelvis_position, side)
        leg = solve_leg(
            geom,
            hip,
            footwork.ball_positions[:, k],
            footwork.foot_yaw[:, k],
            footwork.heel_roll[:, k],
            footwork.planted[:, k],
            footwork.lift[:, k],
        )
        for part, bone in zip(PARTS, (geom.limb.upper, geom.limb.lower, geom.foot, geom.ball), strict=True):
            out[rig.names[bone]] = leg[part]
    return out
