"""Footwork (thesis section 3.5, flowchart fig. 4.1 steps 3–4): lunge, step back, turning to face, return.

Solve frame: metres, +Z up, the character at the origin facing −Y at the strike's start, its left +X,
ground z = 0; yaw is counter-clockwise seen from above (+ = turning left). Feet are indexed
[left, right]. A foot is placed by its *ball joint* (the ball bone's head), the point a pushing foot
rolls about, plus a yaw; the ankle, the foot's rotation and the heel roll follow (:mod:`solvers.legs`).

Readings of the thesis:

- Formula 3.6, foot end = a + b (a: character start → foot start; b: character start → the middle of
  the distance between the two characters). The decision (``solvers.decision``) already says where
  the body goes — ``displacement`` leaves the target at the preferred distance, where the thesis's
  midpoint could overshoot or fall short — so b is built from it. In a lunge the rear (pushing) foot
  stays planted, so for the body's centre to end midway between the feet the stepping foot's b is
  twice the body's displacement D: end = a + 2D. A lunge stance is at most ``LUNGE_STEP_SHARE`` leg
  lengths deep (W); a longer move is an advance-lunge, as fencers do it: the lead foot and then the
  rear foot advance by A = |D| − W/2 (a + A each), then the lead foot lunges by W. The step back is
  the same with D pointing away from the target and the rear foot going first: its b is −2|D|
  along the line from the target, so the stance opens backward and the lead foot stays.
- Formulas 3.7/3.8: the foot's height over its ground line is ``sin(π·s)·h`` for the step's progress
  s in [0, 1], computed from s, never accumulated; s = V·t/π (3.8's lerp = V·t runs 0 → π, each frame
  adding dt·V), so a step lasts π/V seconds. Deviation: a height the leg cannot lift to (the knee past
  SWING_KNEE_LIMIT) is capped there. Formula 3.9: x, y move with s; a turning step also turns about the
  pivoting ball, so its path is that rotation plus the linear part. Deviation: they move with s eased
  (GROUND_EASE of the way to its C1 ease), so the foot lifts off and lands slowly along the ground: moving
  with s, the ball was dragged 5.6–6.5 mm through the ground contact of a lunge while its lift was under
  5 mm, and 13 mm at a lunge's landing once the steps took their full π/V; fully eased, the front foot of
  a lunge's return stayed put while the hip left it, and the leg reached it only by pointing the foot
  148° in the first frame off the ground.
- A move off the stance's forward line turns the stepping feet toward the target (at most
  MAX_TOE_OUT, about the ball joint), so each hip stays over its foot's line and the ankle does not
  roll sideways. The body follows the feet at an eased (C1) pace that ends BODY_LAG_SHARE of a step
  after each landing, STEP_BACK_LAG_SHARE after a step back: the body goes back onto the new foot once it
  is down (with the body's move done by the landing, a step back's CoM left the front foot's support by
  0.33 m while the rear foot was in the air).
- Balance (not in the thesis; the quality report's ``com_stance``/``com_step`` failed after lunges and
  step backs): the pelvis, with the upper body on it, keeps the centre of mass over the support. It
  follows the ankles, not the balls, so a foot turned out about its ball takes the hips along onto the
  strip the turned feet stand on (the root, the body's centre of formula 3.6, is not moved); and from
  PRE_SHIFT_SHARE of a step before each toe-off to the touch-down it shifts toward the supporting foot
  (a C1 sin² bump peaking at SWAY_SHARE of the way near lift-off), so the weight is on that foot before
  the other lifts — a recovery from a lunge first moves back over the rear foot. A foot rolls onto its
  ball for the toe-off only as far as it steps toward its toes (a backward step pushes off the flat
  foot), so the support does not shrink to a ball under a body that is moving back; and its heel rises
  only after HEEL_WAIT_SHARE of the toe-off, once the weight has come onto the foot just landed.
- The lunge is on the leading leg (section "Scope": the style lunges on the leading leg): the foot
  opposite the flail hand (``params.strike_side``): a right-handed fighter lunges on the left leg.
  The step back is taken by the rear leg, the flail hand's side.
- The thesis starts the step at the wind-up (its start point is "the foot's position at the moment of
  the wind-up"), so steps run from the wind-up, back to back, each after a short toe-off, and the
  last one plants ``PLANT_LEAD_TIME`` before the impact; when they do not fit at speed V they are
  compressed (``FootworkPlan.compressed``): the blow's timing wins over V.
- A turn (behind zone) is a pivot (issue 16; the thesis has no rule for it): the foot on the side the
  body turns toward (``decision.pivot_side``) turns on its ball, heel up (PIVOT_HEEL_ROLL), while the
  other foot steps round it on an arc, both over PIVOT_SLOTS step times (RETURN_PIVOT_SLOTS back), so
  the stance turns as one piece about that ball and the body's centre with it
  (``decision.pivot_centre``). Both feet end turned as the body is; meanwhile the pivoting foot leads
  the body's yaw by up to 39° (a 180° pivot), within the hip's turn. The weight shifts over the pivoting
  ball before the other foot lifts, and that heel is up only while the other foot is in the air
  (``_slot_times``). The pivot has settled before the thesis's own wind-up and strike begin
  (``nominal_footwork_time``). It replaced pairs of steps about the body's centre (at most 90° a pair:
  beyond, a heel landed on the other foot), which took up to four steps to face a target behind.
- With ``params.return_to_stance`` the steps are undone in reverse during the recovery, so the last
  frame is the starting stance at the origin (flowchart step 8: return to the initial pose); without
  it the clip ends in the new stance (``StrikeParams.phase_times`` then has no recovery).
- The stance crouch (``params.crouch``) is held from the first frame to the last, as strike.py's body
  frame carries it; the lunge lowers the pelvis further as the stance deepens (knees keep
  LUNGE_KNEE_RESERVE of the leg in bend at the full depth), so the centre drops a little in it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .decision import DECISIONS, lead_side, pivot_side
from .footwork_plan import LEG_ROLES, FootworkPlan, FootworkRequest, FootworkResult, Step
from .geometry import SIDES, heading_angle, rot_z
from .legs import foot_pose, heel_lift, leg_geometry, solve_legs, toe_rotation
from .limbs import hip_positions
from .params import StrikeParams
from .phases import PHASE_KEYS, phase_frames
from .rig import Rig
from .validation import FPS, Range, check_count, check_number

__all__ = [
    "FootworkPlan",
    "Step",
    "footwork_frames",
    "nominal_footwork_time",
    "plan_footwork",
    "solve_legs",
    "step_lift",
    "strike_footwork",
]

LUNGE_STEP_SHARE = 0.9  # deepest lunge stance (foot to foot along the move), share of the leg length
MAX_ADVANCE_SHARE = 1.0  # an advance step is at most this share of the lunge depth W
MAX_TOE_OUT = math.radians(75.0)  # a diagonal move turns the stepping feet toward it by at most this
MAX_TURN = 1.25 * math.pi  # a pivot faces a target straight behind from beside where it stood: 187° on the
#   built-in fighter (decision.facing_turn), so a turn may pass half a turn
PIVOT_HEEL_ROLL = math.radians(15.0)  # the pivoting foot's heel lift: the weight on the ball it turns on
PIVOT_HEEL_SHARE = 0.15  # share of its partner's swing the pivoting foot takes to lift its heel (and to lower it)
PIVOT_TURN_SHARE = 0.75  # ... and by which it has turned: its heel is down again before the partner lands
PIVOT_SLOTS = 2  # a pivot turns over two step times, the body at most ~200°/s: in one, a 180° pivot carried
#   an overhead's hand faster than its blow (4 vs 2.3 m/s)
RETURN_PIVOT_SLOTS = 3  # turning back it takes three: in two the chain, still swinging from the blow, was
#   thrown faster than the blow had thrown it (14 vs 12 m/s after a side swing behind)
PUSH_SHARE = 0.3  # toe-off before each lift-off, share of a step's duration (double support)
TOE_OFF_ROLL = math.radians(20.0)  # heel lift at lift-off; it flattens over the first half of the swing
GROUND_EASE = 0.75  # share of the C1 ease in a step's ground path (the rest linear): see the module docstring
PLANT_LEAD_TIME = 0.1  # s: the last step of the approach plants at least this long before the impact
LUNGE_KNEE_RESERVE = 0.03  # at the full lunge depth the legs keep 3 % of their length in knee bend
BODY_LAG_SHARE = 0.3  # the body's move ends this share of a step after the foot lands (in the double support)
STEP_BACK_LAG_SHARE = 0.8  # a step back's: the body goes back onto the new foot once it is down, not before
SWAY_SHARE = 0.3  # the weight shift's peak (near lift-off): this share of the way to the supporting foot
PRE_SHIFT_SHARE = 0.3  # the weight shift onto the supporting foot starts this share of a step before the toe-off
SUPPORT_POINT_SHARE = 0.25  # the weight goes over the supporting foot's ball, this share of the way to its ankle
SWING_KNEE_LIMIT = math.radians(120.0)  # a lift needing more knee bend than this is capped (limit 150°)
HEEL_WAIT_SHARE = 0.5  # the heel stays down for this share of the toe-off before it rises, so the weight
#   comes onto the foot just landed first (rising from the touch-down, the rear heel left the CoM up to 3 cm
#   outside the two feet's support after step backs to the right: com_stance)
ROLL_EPS = 1e-6  # rad: a heel roll above this lifts the heel off the ground (ball contact only)
_EPS = 1e-9
FRAME_COUNT = Range(1, 10**7, integer=True)  # a strike's frames


def step_lift(progress: np.ndarray, height: float) -> np.ndarray:
    """Formula 3.7 read as a height, not an increment: ``sin(π·s)·h`` for s in [0, 1], 0 outside."""
    s = np.asarray(progress, dtype=float)
    inside = (s > 0.0) & (s < 1.0)
    return np.where(inside, np.sin(np.pi * np.clip(s, 0.0, 1.0)) * height, 0.0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """C1 ease 0 → 1 for the body (pelvis, yaw), whose velocity must not jump when a foot lands."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _rot2(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _checked_move(
    kind: str, displacement: np.ndarray, turn_rad: float, params: StrikeParams
) -> tuple[np.ndarray, float]:
    """The move checked, as (displacement (2,), turn in radians); apart from the timing, since
    nominal_footwork_time checks a move that has no timing yet."""
    if kind not in DECISIONS:
        raise ValueError(f"kind = {kind!r}; allowed: {', '.join(DECISIONS)}")
    if not isinstance(params, StrikeParams):
        raise ValueError(f"params must be a StrikeParams; got {type(params).__name__}")
    try:
        d = np.asarray(displacement, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("displacement must be 2 finite numbers (m); allowed range: any finite vector") from None
    if d.shape != (2,) or not np.all(np.isfinite(d)):
        raise ValueError(f"displacement must be 2 finite numbers (m); allowed range: any finite vector; got {d!r}")
    if isinstance(turn_rad, (bool, np.bool_)) or not isinstance(turn_rad, (int, float, np.integer, np.floating)):
        raise ValueError(f"turn_rad must be a number in -1.25 pi to 1.25 pi radians; got {turn_rad!r}")
    yaw = float(turn_rad)
    if not (math.isfinite(yaw) and -MAX_TURN <= yaw <= MAX_TURN):
        raise ValueError(f"turn_rad = {turn_rad!r} is out of range; allowed range: -1.25 pi to 1.25 pi radians")
    if kind in ("in_place", "out_of_reach") and float(np.hypot(*d)) > _EPS:
        raise ValueError(f"displacement must be (0, 0) for kind {kind!r}; allowed: a move only for lunge/step_back")
    if kind == "out_of_reach" and abs(yaw) > _EPS:
        raise ValueError("turn_rad must be 0 for kind 'out_of_reach' (the fighter does nothing); allowed range: 0")
    return d, yaw


def _checked_timing(phases: Mapping[str, int], frame_count: int, fps: float) -> tuple[dict[str, int], int, float]:
    """The phases, frame count and fps checked (each phase boundary a frame at or after the one before)."""
    count = check_count("frame_count", frame_count, FRAME_COUNT)
    rate = check_number("fps", fps, FPS)
    if not isinstance(phases, Mapping):
        raise ValueError(f"phases must map {', '.join(PHASE_KEYS)} to frames")
    missing = [k for k in PHASE_KEYS if k not in phases]
    if missing:
        raise ValueError(f"phases is missing {', '.join(missing)}; required: {', '.join(PHASE_KEYS)}")
    frames: dict[str, int] = {}
    lo = 0
    for key in PHASE_KEYS:
        frames[key] = check_count(f"phases['{key}']", phases[key], Range(lo, count - 1, integer=True))
        lo = frames[key]  # each phase boundary at or after the previous one
    return frames, count, rate


@dataclass
class _Placement:
    ball: np.ndarray  # (2,)
    yaw: float
    toe: float = 0.0


_Move = tuple[int, str, np.ndarray, float, np.ndarray, float | None]  # foot, kind, pivot, turn, shift, toe-out


def _moves(
    rig: Rig, kind: str, displacement: np.ndarray, turn_rad: float, params: StrikeParams
) -> tuple[list[_Move], float]:
    """The approach as (foot, kind, pivot, turn, shift, toe-out) in order, and the shortfall (m); no timing.

    A move off the stance's forward line turns the stepping feet toward it (toe-out, at most
    MAX_TOE_OUT) so the hip stays over each foot's own line and the ankle does not roll sideways.
    """
    geoms = [leg_geometry(rig, s) for s in SIDES]
    moves: list[_Move] = []
    if abs(turn_rad) > _EPS:  # the pivot: the near foot on its ball and the other round it, at once
        pivot_foot = pivot_side(turn_rad)
        ball = geoms[pivot_foot].ball_joint[:2].copy()
        moves.append((pivot_foot, "pivot", ball, turn_rad, np.zeros(2), None))
        moves.append((1 - pivot_foot, "turn", ball.copy(), turn_rad, np.zeros(2), None))
    distance = float(np.hypot(*displacement))
    shortfall = 0.0
    if kind in ("lunge", "step_back") and distance > _EPS:
        u = displacement / distance
        depth = LUNGE_STEP_SHARE * 0.5 * (geoms[0].length + geoms[1].length)
        lead = lead_side(params)
        first = lead if kind == "lunge" else 1 - lead
        toward = u if kind == "lunge" else -u  # the feet point along the line to the target
        facing = _rot2(turn_rad) @ np.array([0.0, -1.0])
        bearing = float(heading_angle(facing, toward))
        toe = max(-MAX_TOE_OUT, min(MAX_TOE_OUT, bearing))
        if distance <= depth / 2:
            moves.append((first, kind, np.zeros(2), 0.0, 2.0 * distance * u, toe))  # formula 3.6, b = 2D
        else:
            advance = min(distance - depth / 2, MAX_ADVANCE_SHARE * depth)
            shortfall = distance - depth / 2 - advance
            moves.append((first, "advance", np.zeros(2), 0.0, advance * u, toe))
            moves.append((1 - first, "advance", np.zeros(2), 0.0, advance * u, toe))
            moves.append((first, kind, np.zeros(2), 0.0, depth * u, toe))
    return moves, shortfall


def _body_lag(kind: str) -> float:
    """Share of a step after its landing by which the body has followed it."""
    return STEP_BACK_LAG_SHARE if kind == "step_back" else BODY_LAG_SHARE


def _slots(kinds: list[str]) -> list[int]:
    """Each move's time slot: one after another, except that a pivot's partner steps while it turns."""
    slots, slot = [], -1
    for k in range(len(kinds)):
        slot += not (k and kinds[k - 1] == "pivot")
        slots.append(slot)
    return slots


def _slot_weights(kinds: list[str], pivot: int = PIVOT_SLOTS) -> list[int]:
    """Each slot's length in step times: ``pivot`` for a pivot, else one."""
    slot_of = _slots(kinds)
    weights = [1] * (slot_of[-1] + 1 if kinds else 0)
    for slot, kind in zip(slot_of, kinds, strict=True):
        if kind == "pivot":
            weights[slot] = pivot
    return weights


def _slot_times(push: float, weight: int, tau: float, on_ball: bool) -> tuple[float, float, float]:
    """A step's toe-off, lift-off and touch-down (s) in a slot of ``weight`` step times from ``push``.

    A foot turning on its ball does so while its partner is in the air, so its heel is up only while it
    alone bears the weight (with the heel up in the double support, the CoM fell 9 cm outside the two
    feet's support): its heel rises from the partner's lift-off (its ``push_start``) until PIVOT_HEEL_SHARE
    of the partner's swing (its ``start``), it turns until PIVOT_TURN_SHARE (its ``end``), and lowers its
    heel as long again, before the partner lands."""
    start = push + PUSH_SHARE * tau
    end = push + weight * (1.0 + PUSH_SHARE) * tau
    if not on_ball:
        return push, start, end
    swing = end - start
    return start, start + PIVOT_HEEL_SHARE * swing, start + PIVOT_TURN_SHARE * swing


def _step_time(step_times: int, window: tuple[float, float], speed: float, last_lag: float = BODY_LAG_SHARE) -> float:
    """One step's swing time: π/V (formula 3.8: lerp = V·t reaches π), or less if ``step_times`` slots of one
    step (toe-off and swing) don't fit in ``window``."""
    nominal = math.pi / speed
    span = max(window[1] - window[0], 0.0)
    slots = step_times * (1.0 + PUSH_SHARE) + last_lag  # toe-off + swing each, then the body settles
    return nominal if not step_times or slots * nominal <= span else span / slots


def _schedule(
    rig: Rig,
    moves: list[_Move],
    approach: tuple[float, float],
    recovery: tuple[float, float] | None,
    speed: float,
) -> tuple[tuple[Step, ...], float, float]:
    """Timed steps: the approach in ``approach`` (s), its reverse in ``recovery`` (s) if given.

    Returns the steps and the swing time of an approach step and of a return step (0 if none).
    """
    geoms = [leg_geometry(rig, s) for s in SIDES]
    feet = [_Placement(g.ball_joint[:2].copy(), 0.0) for g in geoms]
    steps: list[Step] = []
    kinds = [m[1] for m in moves]
    slot_of, weights = _slots(kinds), _slot_weights(kinds)
    lag = _body_lag(kinds[-1]) if moves else BODY_LAG_SHARE
    t0, tau = approach[0], _step_time(sum(weights), approach, speed, lag)
    approach_tau, return_tau = tau, 0.0
    for k, (f, kind, pivot, turn, shift, toe) in zip(slot_of, moves, strict=True):
        cur = feet[f]
        if kind != "turn":  # a turn's step goes round the pivoting ball; any other step moves from the foot itself
            pivot = cur.ball.copy()
        to_toe = cur.toe if toe is None else toe
        to_yaw = cur.yaw - cur.toe + turn + to_toe
        to_ball = pivot + _rot2(turn) @ (cur.ball - pivot) + shift
        origin = t0 + sum(weights[:k]) * (1.0 + PUSH_SHARE) * tau
        push, start, end = _slot_times(origin, weights[k], tau, kind == "pivot")
        steps.append(
            Step(
                f, kind, push, start, end, pivot, turn, shift, cur.ball.copy(), to_ball, cur.yaw, to_yaw,
                cur.toe, to_toe, kind == "pivot",
            )
        )  # fmt: skip
        feet[f] = _Placement(to_ball, to_yaw, to_toe)
    if recovery is not None and steps:
        weights = _slot_weights(kinds, RETURN_PIVOT_SLOTS)
        r0, tau = recovery[0], _step_time(sum(weights), recovery, speed)
        return_tau = tau
        for k, st in reversed(list(zip(slot_of, list(steps), strict=True))):
            origin = r0 + sum(weights[k + 1 :]) * (1.0 + PUSH_SHARE) * tau  # the later slots return first
            push, start, end = _slot_times(origin, weights[k], tau, st.on_ball)
            back_shift = -_rot2(-st.turn) @ st.shift
            steps.append(
                Step(
                    st.foot, "return", push, start, end, st.pivot, -st.turn, back_shift,
                    st.to_ball.copy(), st.from_ball.copy(), st.to_yaw, st.from_yaw, st.to_toe, st.from_toe,
                    st.on_ball,
                )
            )  # fmt: skip
    return tuple(steps), approach_tau, return_tau


def _windows(
    frames: dict[str, int], fps: float, params: StrikeParams
) -> tuple[tuple[float, float], tuple[float, float] | None]:
    """Approach window (wind-up start → impact − lead, s) and recovery window (or None)."""
    w0, impact = frames["windup_start"], frames["impact"]
    lead = min(max(1, math.ceil(PLANT_LEAD_TIME * fps - 1e-9)), (impact - w0) // 2)
    approach = (w0 / fps, (impact - lead) / fps)
    rec = None
    if params.return_to_stance and frames["recovery_end"] > frames["follow_end"]:
        rec = (frames["follow_end"] / fps, frames["recovery_end"] / fps)
    return approach, rec


def nominal_footwork_time(
    rig: Rig, kind: str, displacement: np.ndarray, turn_rad: float, params: StrikeParams
) -> tuple[float, float]:
    """Seconds the approach needs before the impact at speed V, and the return after the follow-through."""
    d, yaw = _checked_move(kind, displacement, turn_rad, params)
    moves, _ = _moves(rig, kind, d, yaw, params)
    if not moves:
        return 0.0, 0.0
    tau = math.pi / params.step_speed
    kinds = [m[1] for m in moves]
    slots = sum(_slot_weights(kinds))
    span = (slots * (1.0 + PUSH_SHARE) + _body_lag(kinds[-1])) * tau + PLANT_LEAD_TIME
    if kinds[0] == "pivot":  # the pivot, the first slot, has settled before the thesis's wind-up and strike
        # begin: the head-first spin runs over those (turning during it, a 180° pivot threw an overhead's head
        # on past the blow)
        settled = (PIVOT_SLOTS * (1.0 + PUSH_SHARE) + BODY_LAG_SHARE) * tau
        span = max(span, settled + phase_frames(params).impact / params.fps)
    back = (sum(_slot_weights(kinds, RETURN_PIVOT_SLOTS)) * (1.0 + PUSH_SHARE) + BODY_LAG_SHARE) * tau
    return span, (back if params.return_to_stance else 0.0)


def footwork_frames(
    rig: Rig, kind: str, displacement: np.ndarray, turn_rad: float, params: StrikeParams
) -> tuple[int, int]:
    """The fewest frames from the wind-up's start to the impact, and from the follow-through's end to the
    recovery's, that give every step of the approach and of the return the thesis's π/V (formulas 3.6–3.8):
    what ``phases.phase_frames`` lengthens the clip to (issue 16)."""
    approach, back = nominal_footwork_time(rig, kind, displacement, turn_rad, params)
    if approach == 0.0:
        return 0, 0
    fps = float(params.fps)
    lead = max(1, math.ceil(PLANT_LEAD_TIME * fps - _EPS))  # as _windows plants the last step
    return math.ceil((approach - PLANT_LEAD_TIME) * fps - _EPS) + lead, math.ceil(back * fps - _EPS)


def _progress(t: np.ndarray, start: float, end: float) -> np.ndarray:
    if end - start <= 0.0:
        return (t >= end).astype(float)
    return np.clip((t - start) / (end - start), 0.0, 1.0)


def plan_footwork(
    rig: Rig,
    kind: str,
    displacement: np.ndarray,
    turn_rad: float,
    phases: Mapping[str, int],
    frame_count: int,
    fps: float,
    params: StrikeParams,
) -> FootworkPlan:
    """Plan the feet, root and pelvis for one strike (fig. 4.1 steps 3–4 and 8), per frame.

    ``rig`` is in the solve frame; ``kind`` is the decision ('lunge', 'step_back', 'in_place',
    'out_of_reach'); ``displacement`` (2,) the planned body move (m) — (0, 0) unless lunge/step_back;
    ``turn_rad`` the body's turn (radians, + = left) — decision.Plan.turn_deg gives degrees; ``phases`` maps
    PHASE_KEYS to frames in 0..frame_count−1, in order; ``fps`` frames per second.
    """
    d, yaw_turn = _checked_move(kind, displacement, turn_rad, params)
    frames, count, fps = _checked_timing(phases, frame_count, fps)
    geoms = [leg_geometry(rig, s) for s in SIDES]
    pelvis = rig.index("pelvis")
    pelvis_rest = rig.heads[pelvis]
    centre0 = pelvis_rest[:2].copy()
    leg = 0.5 * (geoms[0].length + geoms[1].length)
    depth = LUNGE_STEP_SHARE * leg
    h = params.step_height

    moves, shortfall = _moves(rig, kind, d, yaw_turn, params)
    approach, recovery = _windows(frames, fps, params)
    steps, tau, return_tau = _schedule(rig, moves, approach, recovery, params.step_speed)
    nominal = math.pi / params.step_speed

    t = np.arange(count, dtype=float) / fps
    t_prev = t - 1.0 / fps
    ball = np.stack([np.broadcast_to(g.ball_joint[:2], (count, 2)) for g in geoms], axis=1).copy()
    yaw = np.zeros((count, 2))
    smooth_ball = ball.copy()  # the body follows the feet at C1-eased progress
    smooth_yaw = np.zeros((count, 2))  # the stance's yaw (without toe-out), eased like the body
    smooth_foot_yaw = np.zeros((count, 2))  # the foot's yaw (with toe-out), eased like the body
    lift = np.zeros((count, 2))
    push_roll = np.zeros((count, 2))
    moving = np.zeros((count, 2), dtype=bool)
    for st in steps:
        f = st.foot
        s = _progress(t, st.start, st.end)
        after = t >= st.start
        pos, y = st.path(s + GROUND_EASE * (_smoothstep(s) - s))  # eased: slow along the ground at lift-off and landing
        ball[:, f] = np.where(after[:, None], pos, ball[:, f])
        yaw[:, f] = np.where(after, y, yaw[:, f])
        # the body completes its share of the move during the next double support, so the CoM leads the
        # supporting foot less while this one is in the air
        settle = st.end + _body_lag(st.kind) * (return_tau if st.kind == "return" else tau)  # a step time on
        sigma = _smoothstep(_progress(t, st.start, settle))
        spos, sfy = st.path(sigma)
        sy = st.stance_yaw(sigma)
        smooth_ball[:, f] = np.where(after[:, None], spos, smooth_ball[:, f])
        smooth_yaw[:, f] = np.where(after, sy, smooth_yaw[:, f])
        smooth_foot_yaw[:, f] = np.where(after, sfy, smooth_foot_yaw[:, f])
        if st.on_ball:  # the pivot: on the ground throughout, the heel up while the foot turns on its ball
            # (down only once it has turned: a heel touching while the foot still turns drags; _slot_times)
            up = _smoothstep(_progress(t, st.push_start, st.start))
            down = 1.0 - _smoothstep(_progress(t, st.end, st.end + st.start - st.push_start))
            push_roll[:, f] = np.maximum(push_roll[:, f], PIVOT_HEEL_ROLL * up * down)
            continue
        inside = (t > st.start) & (t < st.end)
        lift[:, f] = np.where(inside, step_lift(s, h), lift[:, f])  # formula 3.7
        # a step that falls between two frames still breaks the plant: the foot lands elsewhere
        jumped = (t_prev <= st.start) & (t >= st.end) & (t > st.start)
        moving[:, f] |= inside | jumped
        # a foot rolls onto its ball to push the body ahead of it; stepping back it pushes off the whole sole
        chord = st.to_ball - st.from_ball
        forward = np.array([math.sin(st.from_yaw), -math.cos(st.from_yaw)])  # the foot's toes (rest: −Y)
        length = float(np.hypot(*chord))
        ahead = float(chord @ forward) / length if length > 1e-6 else 1.0  # cosine of the step to the toes
        roll_off = TOE_OFF_ROLL * min(max(ahead, 0.0), 1.0)
        ramp = _smoothstep(_progress(t, st.push_start + HEEL_WAIT_SHARE * (st.start - st.push_start), st.start))
        toe_off = np.where((t >= st.push_start) & (t <= st.start), roll_off * ramp, 0.0)
        flatten = np.where(inside, roll_off * (1.0 - _smoothstep(2.0 * s)), 0.0)
        push_roll[:, f] = np.maximum(push_roll[:, f], np.maximum(toe_off, flatten))
    planted = ~moving

    # body: yaw and centre from the feet (each foot's ball minus its stance offset turned by its yaw)
    root_yaw = smooth_yaw.mean(axis=1)
    anchors = np.empty((count, 2, 2))
    for f, g in enumerate(geoms):
        offset = g.ball_joint[:2] - centre0
        c, s = np.cos(smooth_yaw[:, f]), np.sin(smooth_yaw[:, f])
        turned = np.stack([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]], axis=-1)
        anchors[:, f] = smooth_ball[:, f] - turned
    centre = anchors.mean(axis=1)
    # balance: a foot turned out about its ball swings its ankle off the stance's line; the hips stay over the
    # ankles, so the pelvis follows the ankles' mean (C1: from the eased yaws), which keeps the CoM over the
    # support where the turned feet narrow it to a strip along the move
    balance = np.zeros((count, 2))
    for f, g in enumerate(geoms):
        a = g.ball_to_ankle[:2]
        balance += 0.5 * (rot_z(smooth_foot_yaw[:, f])[:, :2, :2] @ a - rot_z(smooth_yaw[:, f])[:, :2, :2] @ a)

    # drop: the stance crouch (constant, as strike.py's body frame carries it) plus the lunge's depth
    spread = np.linalg.norm(anchors[:, 0] - anchors[:, 1], axis=-1)
    share = np.minimum(spread / depth, 1.0)
    reserve = (1.0 - LUNGE_KNEE_RESERVE * share * share) * leg
    rest_height = float(np.mean([g.hip[2] - g.ankle[2] for g in geoms]))
    lunge_drop = np.maximum(rest_height - np.sqrt(np.maximum(reserve**2 - (0.5 * spread) ** 2, 0.0)), 0.0)
    drop = params.crouch * leg + lunge_drop

    # weight shift: before a foot lifts, the pelvis moves SWAY_SHARE of the way toward the supporting foot (its
    # front, where it stands for the whole swing) as a C1 sin² bump from PRE_SHIFT_SHARE of a step before the
    # toe-off to the touch-down, so the weight is over that foot at lift-off and the body's own move takes over
    rz = rot_z(root_yaw)
    carried = np.einsum("fij,j->fi", rz[:, :2, :2], pelvis_rest[:2] - centre0)
    ground = centre + carried + balance  # the pelvis over the ground before the shift
    placed = [(g.ball_joint[:2].copy(), 0.0) for g in geoms]  # each foot's planted ball and yaw
    sway = np.zeros((count, 2))
    for st in steps:
        if st.on_ball:  # a pivoting foot bears the weight: it does not shift it
            placed[st.foot] = (st.to_ball, st.to_yaw)
            continue
        g = geoms[1 - st.foot]
        ball_s, yaw_s = placed[1 - st.foot]
        # a supporting foot that pivots meanwhile stands on its ball alone
        on_ball = any(o.on_ball and o.foot != st.foot and o.push_start < st.end and o.end > st.start for o in steps)
        support = ball_s + (0.0 if on_ball else SUPPORT_POINT_SHARE) * (_rot2(yaw_s) @ g.ball_to_ankle[:2])
        placed[st.foot] = (st.to_ball, st.to_yaw)
        tau_k = st.end - st.start
        t_a = max(st.push_start - PRE_SHIFT_SHARE * tau_k, 0.0)
        if st.end - t_a <= _EPS:
            continue
        x = np.clip((t - t_a) / (st.end - t_a), 0.0, 1.0)
        bump = SWAY_SHARE * np.sin(np.pi * x) ** 2
        v = support - ground
        sway += bump[:, None] * v

    pelvis_pos = np.empty((count, 3))
    pelvis_pos[:, :2] = centre + carried + sway + balance
    pelvis_pos[:, 2] = pelvis_rest[2] - drop
    pelvis_rot = rz @ rig.rest_rotations[pelvis]

    # ball joints: at rest height on the ground, lifted by formula 3.7 in the air
    ball3 = np.empty((count, 2, 3))
    ball3[:, :, :2] = ball
    for f, g in enumerate(geoms):
        hip = hip_positions(rig, pelvis_rot, pelvis_pos, SIDES[f])
        # deviation from 3.7: a step height the leg cannot lift to (knee past SWING_KNEE_LIMIT) is capped
        near = g.limb.reach_at(SWING_KNEE_LIMIT)
        horiz = np.linalg.norm(hip[:, :2] - (ball[:, f] + (rot_z(yaw[:, f]) @ g.ball_to_ankle)[:, :2]), axis=-1)
        highest = hip[:, 2] - np.sqrt(np.maximum(near**2 - horiz**2, 0.0)) - g.ankle[2]
        lift[:, f] = np.minimum(lift[:, f], np.maximum(highest, 0.0))
        ball3[:, f, 2] = g.ball_joint[2] + lift[:, f]
    # never ask a leg for more than its length: lower the pelvis instead (a safety net under the planned drop)
    for f, g in enumerate(geoms):
        ankle, _ = foot_pose(g, ball3[:, f], yaw[:, f], push_roll[:, f])
        hip = hip_positions(rig, pelvis_rot, pelvis_pos, SIDES[f])
        horiz = np.linalg.norm(hip[:, :2] - ankle[:, :2], axis=-1)
        top = ankle[:, 2] + np.sqrt(np.maximum(g.length**2 - horiz**2, 0.0)) + (pelvis_pos[:, 2] - hip[:, 2])
        pelvis_pos[:, 2] = np.minimum(pelvis_pos[:, 2], top)
    # the heel lifts about the ball where the ankle would bend too far (the pushing leg), toes point in the air
    roll = np.empty((count, 2))
    for f, g in enumerate(geoms):
        hip = hip_positions(rig, pelvis_rot, pelvis_pos, SIDES[f])
        roll[:, f] = heel_lift(g, hip, ball3[:, f], yaw[:, f], push_roll[:, f], planted[:, f])

    foot_pos = np.empty((count, 2, 3))
    foot_rot = np.empty((count, 2, 3, 3))
    ball_rot = np.empty((count, 2, 3, 3))
    for f, g in enumerate(geoms):
        foot_pos[:, f], foot_rot[:, f] = foot_pose(g, ball3[:, f], yaw[:, f], roll[:, f])
        ball_rot[:, f] = toe_rotation(g, yaw[:, f], roll[:, f], lift[:, f])  # as solve_legs keys them

    root_head = rig.heads[rig.index("root")] if rig.has_role("root") else np.zeros(3)
    root_t = np.empty((count, 3))
    root_t[:, :2] = centre + np.einsum("fij,j->fi", rz[:, :2, :2], root_head[:2] - centre0)
    root_t[:, 2] = root_head[2]
    offset = np.zeros((count, 3))
    offset[:, :2] = sway + balance
    offset[:, 2] = pelvis_pos[:, 2] - pelvis_rest[2]
    return FootworkPlan(
        root_translation=root_t,
        root_yaw=root_yaw,
        centre=centre,
        pelvis_offset=offset,
        pelvis_position=pelvis_pos,
        pelvis_rotation=pelvis_rot,
        foot_positions=foot_pos,
        foot_rotations=foot_rot,
        ball_positions=ball3,
        ball_rotations=ball_rot,
        foot_yaw=yaw,
        heel_roll=roll,
        lift=lift,
        planted=planted,
        ball_contact=planted & (roll > ROLL_EPS),
        steps=steps,
        step_duration=tau,
        return_step_duration=return_tau,
        compressed=bool(moves) and tau < nominal,
        return_compressed=0.0 < return_tau < nominal,
        shortfall=shortfall,
    )


def strike_footwork(request: FootworkRequest) -> FootworkResult:
    """The hook for ``strike.plan_strike(..., footwork=strike_footwork)``: FootworkRequest → FootworkResult.

    The body transform is the footwork's motion ``x ↦ centre + Rz(root_yaw)·(x − rest_centre)``; the pelvis
    offset is what takes strike.py's crouched body-frame pelvis to the footwork's pelvis; the legs are
    solved for the pelvis as the torso twists it (the request's rotation, carried by the body transform).
    """
    rig, plan, params, phases = request.rig, request.plan, request.params, request.phases
    frames = phases.frame_count
    fw = plan_footwork(
        rig, plan.decision, plan.displacement, math.radians(plan.turn_deg), phases.as_dict(), frames, phases.fps, params
    )
    rz = rot_z(fw.root_yaw)
    centre0 = rig.heads[rig.index("pelvis"), :2]
    body = np.zeros((frames, 4, 4))
    body[:, :3, :3] = rz
    body[:, :2, 3] = fw.centre - np.einsum("fij,j->fi", rz[:, :2, :2], centre0)
    body[:, 3, 3] = 1.0
    carried = np.einsum("fij,fj->fi", rz, np.asarray(request.pelvis_head, float)) + body[:, :3, 3]
    pelvis_rotation = rz @ np.asarray(request.pelvis_rotation, float)
    legs = solve_legs(rig, pelvis_rotation, fw.pelvis_position, fw)
    warnings = []
    if fw.compressed:
        need, _ = nominal_footwork_time(rig, plan.decision, plan.displacement, math.radians(plan.turn_deg), params)
        count = sum(st.kind != "return" for st in fw.steps)
        nominal = math.pi / params.step_speed
        warnings.append(
            f"footwork: {count} steps sped up to {fw.step_duration:.2f} s each (pi/V = {nominal:.2f} s); "
            f"the approach needs {need:.2f} s of wind-up + strike at speed V"
        )
    if fw.return_compressed:
        warnings.append(f"footwork: return steps sped up to {fw.return_step_duration:.2f} s each to fit the recovery")
    if fw.shortfall > 1e-6:
        warnings.append(f"footwork: the steps cover the planned move but for {fw.shortfall:.2f} m (one advance-lunge)")
    return FootworkResult(
        body_transform=body,
        leg_rotations={role: legs[rig.roles[role]] for role in LEG_ROLES},
        pelvis_offset=fw.pelvis_position - carried,
        warnings=tuple(warnings),
    )
