"""Torso twist toward the target (thesis section 3.4, formula 3.5), as FK rotations about world up.

The thesis turns the pelvis by a per-zone amount (front −90°, left −20°, right −150°, behind none);
those are Unreal bone-space numbers on the Mannequin, whose pelvis rest is turned −90°, so relative to
the stance they are 0°, +70° and −60°: the chest turns to face the target. We use that reading
continuously: the chest's turn at the impact is the target's yaw relative to the body (left positive)
plus a drive past it for the striking side, after a counter-twist away from it in the wind-up; all
clamped to ``twist_limit`` and spread over pelvis and spine_01..03 by the normalised shares of 3.5.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from .geometry import rot_z
from .params import StrikeParams
from .phases import Phases, phase_curve
from .rig import Rig

TWIST_ROLES: tuple[str, ...] = ("pelvis", "spine_01", "spine_02", "spine_03")
FOLLOW_HOLD = 0.85  # share of the peak twist still held at the end of the follow-through
LOOK_LIMIT = 80.0  # degrees the head turns toward the target at most, relative to the body
SPINE_LAG = 0.1  # s: in a turn the chest faces where the pelvis faced this long before (the pelvis leads)
HEAD_LEAD = 0.1  # s: ... and the head where the pelvis will face this long after (the eyes lead)


def share_weights(rig: Rig, params: StrikeParams) -> dict[str, float]:
    """Formula 3.5's shares over the torso bones the rig has, normalised to sum to 1.

    0.6·α + 0.4·α + 0.3·α + 0.2·α sums to 1.5·α, so read literally the chest would over-turn by half;
    dividing by the sum makes the chest's total turn α. A rig without spine_02/03 renormalises over the
    rest.
    """
    weights = dict(zip(TWIST_ROLES, params.twist_shares, strict=True))
    present = {r: w for r, w in weights.items() if rig.has_role(r)}
    total = sum(present.values())
    if total <= 0.0:
        raise ValueError(
            "StrikeParams.twist_shares: the shares of the torso bones this rig has sum to 0; "
            "allowed range: each 0 to 1 with a positive sum over the rig's bones"
        )
    return {r: w / total for r, w in present.items()}


def twist_keys(strike_angle: float, params: StrikeParams) -> tuple[float, float]:
    """The chest's turn (degrees, left positive) at the end of the wind-up and at the impact."""
    side = 1.0 if params.strike_side == "r" else -1.0  # a right-hand blow drives the chest to the left
    limit = params.twist_limit
    windup = float(np.clip(-side * params.windup_twist, -limit, limit))
    peak = float(np.clip(strike_angle + side * params.drive_twist, -limit, limit))
    return windup, peak


def twist_curve(strike_angle: float, phases: Phases, params: StrikeParams) -> np.ndarray:
    """Total chest turn per frame (radians): 0 in the stance, the counter-twist at the strike's start, the
    peak at the impact (nearly in sync with the arm), most of it held through the follow-through, 0 again
    at the end of the recovery. C¹: a cubic Hermite with PCHIP slopes (no overshoot) and rest at the ends.
    """
    windup, peak = twist_keys(strike_angle, params)
    knots = phases.times
    values = np.radians([0.0, windup, peak, FOLLOW_HOLD * peak, 0.0])
    if not params.return_to_stance:
        knots, values = knots[:4], values[:4]
    slopes = PchipInterpolator(knots, values).derivative()(knots)
    slopes[0] = slopes[-1] = 0.0
    t = np.arange(phases.frame_count) / phases.fps
    return CubicHermiteSpline(knots, values, slopes)(t)


def look_curve(strike_angle: float, phases: Phases, params: StrikeParams) -> np.ndarray:
    """Head turn toward the target per frame (radians): on by the strike's start, off after the recovery."""
    look = math.radians(float(np.clip(strike_angle, -LOOK_LIMIT, LOOK_LIMIT)))
    t = np.arange(phases.frame_count) / phases.fps
    return phase_curve(phases, np.array([0.0, look, look, look, 0.0 if params.return_to_stance else look]), t)


def heading_shift(heading: np.ndarray, fps: float, seconds: float) -> np.ndarray:
    """``heading`` (F,) radians ``seconds`` later (earlier if negative) minus now, per frame, the heading
    held before the first frame and after the last: how far a part that leads or lags the body turns
    against it."""
    t = np.arange(len(heading)) / fps
    return np.interp(t + seconds, t, heading) - heading


def turn_following(
    twist: np.ndarray, look: np.ndarray, heading: np.ndarray, params: StrikeParams
) -> tuple[np.ndarray, np.ndarray]:
    """The chest's turn and the head's look (F,) radians, body frame, while the body's ``heading`` (F,)
    turns: the chest SPINE_LAG behind the pelvis, within ``twist_limit``, the head HEAD_LEAD ahead
    (issue 16: the pelvis leads the turn and the spine follows)."""
    limit = math.radians(params.twist_limit)
    chest = np.clip(twist + heading_shift(heading, params.fps, -SPINE_LAG), -limit, limit)
    return chest, look + heading_shift(heading, params.fps, HEAD_LEAD)


def torso_world_rotations(
    rig: Rig, twist: np.ndarray, look: np.ndarray, params: StrikeParams, chest: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """World rotations (F, 3, 3) in the body frame for the torso roles, neck and head.

    Each torso bone adds its share of the twist to what its parent carries (formula 3.5), so bone i
    turns by the cumulative share; the neck and head turn on from the chest to the look direction. With
    ``chest`` (F,) the chest turns by that instead: the pelvis keeps its share of ``twist`` (the legs stand
    under it) and the spine bones share the rest in their proportions.
    """
    shares = share_weights(rig, params)
    out: dict[str, np.ndarray] = {}
    cumulative = 0.0
    pelvis = shares.get("pelvis", 0.0)
    for role in TWIST_ROLES:
        if role not in shares:
            continue
        cumulative += shares[role]
        angle = cumulative * twist
        if chest is not None and role != "pelvis" and pelvis < 1.0:
            angle = pelvis * twist + (cumulative - pelvis) / (1.0 - pelvis) * (chest - pelvis * twist)
        out[role] = rot_z(angle) @ rig.rest_rotations[rig.index(role)]
    if chest is not None:
        twist = chest
    neck_yaw = twist + 0.5 * (look - twist)
    out["neck"] = rot_z(neck_yaw) @ rig.rest_rotations[rig.index("neck")]
    out["head"] = rot_z(look) @ rig.rest_rotations[rig.index("head")]
    return out
