"""What the fighter does about the target (flowchart fig. 4.1, steps 2–4) and where it is (section 3.4).

All in the solve frame (metres, +Z up, the fighter's rest forward −Y, left +X). Distances are
horizontal, from the fighter's centre (the pelvis over the ground) to the target capsule's *surface*
(centre distance minus its radius): that is what the flail's head has to touch.

A target behind is faced by a pivot turn (issue 16; the thesis only says the fighter turns): the body
turns about the ball of the foot on the side it turns toward, so its centre ends elsewhere
(:func:`pivot_centre`, up to 0.32 m on the built-in fighter, whose balls stand 13 cm ahead of its centre).
The turn is the one that faces the target from there (:func:`facing_turn`), and the lunge, step back or
blow in place is decided from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import FORWARD, SIDES, signed_angle
from .params import StrikeParams, Weapon
from .rig import Rig
from .trajectory import end_point_height

DECISIONS: tuple[str, ...] = ("out_of_reach", "lunge", "step_back", "in_place")
ZONES: tuple[str, ...] = ("front", "left", "right", "behind")

ARM_USE = 0.95  # share of the straight arm used at impact: a locked elbow would be an IK singularity
CLOSE_ARM_USE = 0.3  # too close: even with the arm drawn in to 30 % ...
CLOSE_WEAPON_USE = 0.8  # ... and the weapon reaching 80 % of its length, the head passes beyond. Why 0.8: the
#   head spins on a taut chain, so the handle's tip is a chain length inside the head; on the built-in fighter
#   the arm folded to its limit holds the tip 0.43 m from the shoulder, and 0.43 + the 0.4 m chain is about the
#   0.85 m reach (from the shoulder, before the radius takes its level part) that 0.7 gave. Right at the fold
#   limit the arm had no room left for Newton's corrections: bench targets there missed by up to 25 cm and 4
#   were chaotic (152-513 mm per mm); 0.8 reaches 0.94 m (bench: 72 of 72 smooth, 68 within 2 cm)
CHAIN_TRAIL = 45.0  # deg the chain trails the handle at the impact (the head lags the hand; see head_reach)
MAX_DESCENT = 50.0  # deg below the horizontal from the shoulder a blow can come down onto its point
LUNGE_SHARE = 0.8  # one lunge step covers 80 % of the leg length (thigh + shin)
PREFERRED_SHARE = 0.7  # after a lunge or step back the target sits 70 % of the way from too-close to strike


@dataclass(frozen=True)
class Radii:
    """Horizontal distances to the target's surface (m) that split the decision (fig. 4.1)."""

    too_close: float  # closer: step back (the thesis's "no hit zone")
    strike: float  # up to here: strike in place (the "hit zone")
    lunge: float  # up to here: one lunge, then strike; beyond: out of reach
    lunge_length: float  # how far one lunge moves the body
    preferred: float  # where a lunge or step back leaves the target


@dataclass(frozen=True)
class Plan:
    """The decision and everything the later steps need from it (solve frame)."""

    decision: str  # one of DECISIONS
    zone: str  # one of ZONES
    angle: float  # signed angle forward → target, degrees, left positive (formula 3.4 with atan2's sign)
    distance: float  # horizontal distance to the target's surface, m (behind: from where the pivot leaves it)
    radii: Radii
    displacement: np.ndarray  # (2,) planned pelvis/feet move on the ground (lunge, step back), m
    turn_deg: float  # degrees the body turns (behind zone) before the blow; footwork animates it
    reason: str  # human-readable why
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))  # capsule base, solve frame
    impact_height: float = 0.0  # z of the aimed point, formula 3.2 (solve frame)
    centre: np.ndarray = field(default_factory=lambda: np.zeros(2))  # fighter's centre on the ground
    turn_shift: np.ndarray = field(default_factory=lambda: np.zeros(2))  # (2,) m the pivot turn moves the centre:
    #   the body's move is turn_shift + displacement, the displacement made after the turn

    @property
    def strike_angle(self) -> float:
        """Target direction relative to the body after the planned turn, from where it leaves the body,
        degrees (left positive)."""
        if self.turn_deg == 0.0:
            return self.angle
        return float(_wrap_deg(signed_angle(FORWARD, self.target[:2] - self.centre - self.turn_shift) - self.turn_deg))


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def cos_angle(forward: np.ndarray, to_target: np.ndarray) -> float:
    """Formula 3.4 literally: the cosine of the (unsigned) angle between forward and target vectors."""
    a = np.asarray(forward, dtype=float)
    b = np.asarray(to_target, dtype=float)
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def classify_zone(angle: float, params: StrikeParams) -> str:
    """Section 3.4's four positions: front [−20, 30], left (30, 90), right (−80, −20), behind otherwise."""
    if params.front_min_angle <= angle <= params.front_max_angle:
        return "front"
    if params.front_max_angle < angle < params.left_max_angle:
        return "left"
    if params.right_min_angle < angle < params.front_min_angle:
        return "right"
    return "behind"


def arm_reach(rig: Rig, side: str) -> float:
    """Shoulder → wrist → grip with the arm straight (m); the grip is the weapon socket or mid-hand."""
    sh = rig.heads[rig.index(f"upperarm_{side}")]
    el = rig.heads[rig.index(f"lowerarm_{side}")]
    wr = rig.heads[rig.index(f"hand_{side}")]
    return float(np.linalg.norm(el - sh) + np.linalg.norm(wr - el) + grip_offset(rig, side))


def grip_offset(rig: Rig, side: str) -> float:
    """Wrist → grip distance (m): the weapon socket's head if the rig has one, else half the hand bone."""
    hand = rig.index(f"hand_{side}")
    if rig.has_role(f"weapon_{side}"):
        return float(np.linalg.norm(rig.heads[rig.index(f"weapon_{side}")] - rig.heads[hand]))
    return float(0.5 * rig.lengths[hand])


def lead_side(params: StrikeParams) -> int:
    """The leading foot, opposite the flail hand (0 = left, 1 = right): the lunge's."""
    return 0 if params.strike_side == "r" else 1


def pivot_side(turn_rad: float) -> int:
    """The foot a turn pivots on: the one on the side it turns toward (0 = left, for a turn left, +). Why
    not the lead foot: pivoting on the far foot moved the fighter 0.2 m away from a target at the behind
    zone's edge, so 1 mm across the edge changed the decision; on the near foot it moves 1.4–3.5 cm."""
    return 0 if turn_rad > 0.0 else 1


def pivot_centre(rig: Rig, turn_rad: float) -> np.ndarray:
    """Where the fighter's centre (2,) stands after a turn of ``turn_rad`` (+ = left) on the ball of
    :func:`pivot_side`'s foot: the centre turned about that ball (the rest pose's ball joint)."""
    ball = rig.heads[rig.index(f"ball_{SIDES[pivot_side(turn_rad)]}"), :2]
    c, s = math.cos(turn_rad), math.sin(turn_rad)
    rel = centre_of(rig) - ball
    return ball + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])


def facing_turn(rig: Rig, target: np.ndarray) -> float:
    """The pivot turn (degrees, + = left) after which the fighter faces ``target`` (2,) from where the turn
    leaves it, the shorter way round (|turn| ≤ 180°).

    For a pivot on ball b, with r = centre − b and v = target − b, the body after a turn θ sees v turned
    by −θ as r + λ·forward (λ > 0: the target ahead), whose sideways part is r's: θ = bearing(v) −
    asin(r_x / |v|). Exact and smooth in the target; each foot is tried its own way round.
    """
    centre = centre_of(rig)
    turns = []
    for side, way in ((0, 1.0), (1, -1.0)):  # the left foot turns left, the right foot right
        ball = rig.heads[rig.index(f"ball_{SIDES[side]}"), :2]
        r, v = centre - ball, np.asarray(target, float) - ball
        offset = math.degrees(math.asin(float(np.clip(r[0] / max(float(np.linalg.norm(v)), 1e-9), -1.0, 1.0))))
        turn = signed_angle(FORWARD, v) - offset
        turns.append(turn + way * 360.0 if way * turn < 0.0 else turn)  # its own way round: 0 to ±360
    left, right = turns
    return float(left if left <= -right else right)


def standing_centre(rig: Rig, angle: float, params: StrikeParams) -> np.ndarray:
    """Where the fighter strikes from at a target ``angle`` degrees off its front (left +): its centre, or
    behind, where the pivot that faces that way leaves it. A target placed from here at a band's distance
    is decided in that band when its bearing from the centre is behind too, as it is for angles well inside
    the zone (the benches and tests place theirs so: the grid's 135° and 180°)."""
    if classify_zone(angle, params) != "behind":
        return centre_of(rig)
    return pivot_centre(rig, math.radians(angle))


def leg_length(rig: Rig) -> float:
    """Mean hip → knee → ankle length of both legs (m)."""
    total = 0.0
    for side in SIDES:
        hip, knee, ankle = (rig.heads[rig.index(f"{b}_{side}")] for b in ("thigh", "calf", "foot"))
        total += np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    return float(total / 2.0)


def body_radius(rig: Rig) -> float:
    """Half the hip width: closer than this to the fighter's centre, a target stands inside the fighter."""
    hips = rig.heads[rig.index("thigh_l"), :2] - rig.heads[rig.index("thigh_r"), :2]
    return float(0.5 * np.linalg.norm(hips))


def centre_of(rig: Rig) -> np.ndarray:
    """The fighter's centre on the ground: the rest pelvis head's horizontal position (solve frame)."""
    return rig.heads[rig.index("pelvis"), :2].copy()


def head_reach(rig: Rig, weapon: Weapon, params: StrikeParams) -> float:
    """How far from the striking shoulder the flail's head gets at the impact (m, 3D).

    Not arm + weapon in one line: the wrist holds the handle at least 90° − ``wrist_cone`` off the
    forearm, and the chain (with the head) trails the handle by CHAIN_TRAIL more, bent the same way.
    45° is what the aimed blows show: with it the built-in fighter's head reaches 1.27 m, where the
    farthest points aimed strikes land on within 5 cm are 1.25-1.3 m from the shoulder (the straight
    line would give 1.54 m).
    """
    arm = ARM_USE * arm_reach(rig, params.strike_side)
    handle_angle = math.radians(90.0 - params.wrist_cone)
    chain_angle = handle_angle + math.radians(CHAIN_TRAIL)
    chain = weapon.chain_length + weapon.head_radius
    x = arm + weapon.handle_length * math.cos(handle_angle) + chain * math.cos(chain_angle)
    y = weapon.handle_length * math.sin(handle_angle) + chain * math.sin(chain_angle)
    return math.hypot(x, y)


def derive_radii(rig: Rig, weapon: Weapon, params: StrikeParams, impact_height: float) -> Radii:
    """Radii from the rig and weapon, each replaced by its override in ``params`` when set.

    Striking = the horizontal part of :func:`head_reach` at the height difference to the aimed point.
    Too close = the larger of the same for the arm drawn in and the weapon short of its length (closer
    than that the arm cannot fold enough to spin the head onto the point), and the distance below which
    the point lies more than MAX_DESCENT under the shoulder (a low point close by is under the fighter's
    own arm).
    """
    side = params.strike_side
    shoulder_z = rig.heads[rig.index(f"upperarm_{side}"), 2] - params.crouch * leg_length(rig)
    arm = arm_reach(rig, side)
    dz = shoulder_z - impact_height

    def horizontal(reach: float) -> float:
        return math.sqrt(max(reach * reach - dz * dz, 0.0))

    strike = horizontal(head_reach(rig, weapon, params))
    if params.strike_radius is not None:
        strike = params.strike_radius
    if params.too_close_radius is not None:
        too_close = params.too_close_radius
    else:  # derived; kept below an overridden striking distance
        short = horizontal(CLOSE_ARM_USE * arm + CLOSE_WEAPON_USE * weapon.length)
        steep = max(dz, 0.0) / math.tan(math.radians(MAX_DESCENT))
        too_close = min(max(short, steep), 0.9 * strike)
    lunge_length = LUNGE_SHARE * leg_length(rig)
    lunge = params.lunge_radius if params.lunge_radius is not None else strike + lunge_length
    if too_close >= strike and strike > 0.0:  # strike 0: the aimed height is out of reach (plan says so)
        raise ValueError(
            f"StrikeParams.too_close_radius = {too_close:.3f} m must be below the striking distance "
            f"{strike:.3f} m; allowed range: 0 to {strike:.3f} m"
        )
    if lunge < strike:
        raise ValueError(
            f"StrikeParams.lunge_radius = {lunge:.3f} m must be at least the striking distance "
            f"{strike:.3f} m; allowed range: {strike:.3f} to 15 m"
        )
    preferred = too_close + PREFERRED_SHARE * (strike - too_close)
    return Radii(too_close, strike, lunge, lunge - strike, preferred)


def plan(
    rig: Rig,
    weapon: Weapon,
    target_base: np.ndarray,
    half_height: float,
    target_radius: float,
    params: StrikeParams,
) -> Plan:
    """Decide (fig. 4.1 steps 2–4) and locate (section 3.4) for a target capsule standing on ``target_base``.

    ``rig`` is the solve-frame rig, ``target_base`` the capsule's base in the solve frame.
    """
    base = np.asarray(target_base, dtype=float)
    impact_height = float(base[2] + half_height + end_point_height(half_height, params.k))
    radii = derive_radii(rig, weapon, params, impact_height)
    centre = centre_of(rig)
    to_target = base[:2] - centre
    centre_distance = float(np.linalg.norm(to_target))
    distance = centre_distance - target_radius
    body = body_radius(rig)
    if distance < body:
        raise ValueError(
            f"the target is inside the fighter: its capsule (radius {target_radius:.2f} m) is "
            f"{centre_distance:.2f} m from the fighter's centre; allowed range: at least "
            f"{target_radius + body:.2f} m apart"
        )
    angle = signed_angle(FORWARD, to_target) if centre_distance > 1e-9 else 0.0
    zone = classify_zone(angle, params)
    turn, shift = 0.0, np.zeros(2)
    if zone == "behind":  # the rest is decided from where the pivot leaves the body
        turn = facing_turn(rig, base[:2])
        shift = pivot_centre(rig, math.radians(turn)) - centre
        to_target = base[:2] - centre - shift
        centre_distance = float(np.linalg.norm(to_target))
        distance = centre_distance - target_radius
    direction = to_target / centre_distance if centre_distance > 1e-9 else FORWARD[:2].copy()
    common = dict(
        zone=zone,
        angle=angle,
        distance=distance,
        radii=radii,
        target=base,
        impact_height=impact_height,
        centre=centre,
        turn_shift=shift,
    )
    stay = {**common, "turn_shift": np.zeros(2)}  # out of reach: the fighter does nothing
    # behind, the distance is from where the pivot toward the target leaves the fighter
    at = f"{distance:.2f} m" + (f" (after a {abs(turn):.0f}° pivot)" if zone == "behind" else "")
    if radii.strike <= 0.0:
        reason = f"the aimed height {impact_height:.2f} m is beyond the arm and weapon's reach from the shoulder"
        return Plan(decision="out_of_reach", displacement=np.zeros(2), turn_deg=0.0, reason=reason, **stay)
    if distance > radii.lunge:
        reason = f"target is {at} away; one lunge reaches {radii.lunge:.2f} m"
        return Plan(decision="out_of_reach", displacement=np.zeros(2), turn_deg=0.0, reason=reason, **stay)
    if distance > radii.strike:
        move = (distance - radii.preferred) * direction
        reason = f"target at {at} is past the striking distance {radii.strike:.2f} m: lunge"
        return Plan(decision="lunge", displacement=move, turn_deg=turn, reason=reason, **common)
    if distance < radii.too_close:
        move = -(radii.preferred - distance) * direction
        reason = f"target at {at} is inside the too-close radius {radii.too_close:.2f} m: step back"
        return Plan(decision="step_back", displacement=move, turn_deg=turn, reason=reason, **common)
    reason = f"target at {at} is within the striking distance {radii.strike:.2f} m"
    return Plan(decision="in_place", displacement=np.zeros(2), turn_deg=turn, reason=reason, **common)
