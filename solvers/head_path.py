"""The flail head's planned path, and the handle tip that makes the chain follow it (issue 14).

The blow is planned where it must land: on the head. The thesis builds the *hand's* path (formulas
3.1–3.3) and lets the chain trail it, so where the head lands is an outcome of a chaotic whip; here the
head's path is the plan and the hand is derived from it, as the thesis's conclusion proposes ("compute
the movements from the chain's trajectory").

**The head's path: a spin about the shoulder.** The head starts hanging at rest under the stance's
handle tip and is spun up about the striking shoulder, in the blow's own sense, until it passes the
target point with its speed at its peak. In spherical coordinates about the shoulder (moving with the
body) the turn φ and the lift ψ out of the spin's plane are each one C² piecewise quintic in time
(``scipy.interpolate.BPoly.from_derivatives``), starting at rest with no acceleration, so the chain's
straight hanging start is already the plan's first frame; the radius R goes out with the turn rate, as
the spin's pull flings the head out (``_flung_reach``). Why a spin, not the thesis's arc from
a wind-up point held still: the thesis's own advice is that the head must be kept spinning, and the
numbers agree. A head brought to rest behind the shoulder and whipped through 180° in the strike's
0.3 s needs 50 g, the tip's path then turns 60–70° a frame, and the arm cannot follow. Spun over the
whole wind-up and strike, the head needs at most 15–35 g, and the tip turns at most 35–40° a frame.
- The spin's plane holds the shoulder→E line and the blow's direction at E: level for a side swing (the
  thesis's construction plane tilted by the blow's ``tilt``), down the front for an overhead.
- The overhead's vertical loop is tilted about shoulder→E by ``LOOP_TILT`` so it passes beside the
  legs, not through them.
- A side swing's E is turned about the target's axis toward the side the head comes from
  (``APPROACH_TURN``, :func:`approach_point`): at the point facing the shoulder a circle about the
  shoulder only grazes the target, so the head arrived moving along its surface.
- The turn is the way round from the hanging head to E in the blow's sense, once more round when that
  is shorter than ``MIN_TURN``, so the head has the swing it needs to gather speed; a wind-up that waits
  for the feet goes a way round from ``SHORT_TURN`` on the short way, in a spin shortened to keep a full
  turn's pace.
- The turn rate at the impact is ``END_RATE`` times the mean rate: the speed rises to the blow and peaks
  there.
- After the impact the spin slows to rest by the follow-through's end, where the caller blends back to
  the stance; the tip's turn is not driven on past the blow (``_slowing``), so the head peaks there.

**The tip from the head, by inverting the chain** (issue 14, step 2). While the chain is taut, the head's
acceleration says where the chain pulls from: for a rod with a heavy head, ``tip = head + L·(a − g)/|a − g|``.
The chain's links have mass and the rod is a reading of it, so the simulated head lands centimetres
from the plan; the head-first planner (solvers.head_first) corrects the plan's target point by Newton's method on
the simulated head.

Everything is in world metres; time runs from the strike's frame 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import BPoly
from scipy.optimize import brentq

from .geometry import UP, yaw_vectors
from .rig import normalized

__all__ = [
    "APPROACH_TURN",
    "FIRST_TOUCH_DEPTH",
    "SUBSAMPLES",
    "WRIST_BEND",
    "HeadPlan",
    "Obstacle",
    "TipPath",
    "approach_point",
    "first_touch_tilt",
    "plan_head_path",
    "recover",
    "rod_tip",
    "spin_basis",
    "spin_share",
]

START_ORDER = 4  # the head's path starts with its derivatives up to this order at zero (to snap: the tip,
#   which leans with the head's acceleration, then starts at rest with no acceleration)
SUBSAMPLES = 8  # path samples per frame for its derivatives (the tip needs the head's acceleration)
MIN_TURN = 3.5  # rad (200°): the least the head turns about the shoulder before the blow; a shorter way
#   round spins once more (a head swung through less gathers too little speed)
SHORT_TURN = 2.55  # rad (146°): a wind-up that waits for the feet (not a lunge's) spins a head hanging this far
#   or more from the aim the short way, in a spin shortened by turn / 2π to keep a full turn's pace (after a
#   pivot behind by 135° the head hangs 2.6–3.3 rad from the aim: once more round, a 9-rad turn in the same time
#   came 1.5x as fast, and the wrist's jerk passed its limit). Nearer, it still goes once more round: the
#   blow of a turn that short would be slow. A lunge's last step lands during the shortened spin, and its
#   wrist jerked at 1.2–1.4·10⁴ m/s³
MIN_SPIN_SHARE = 0.45  # the least share of its wind-up and strike a shortened spin lasts (0.33 s at the thesis's
#   defaults): at 0.3 s a step back's overhead behind jerked the wrist to 1.6x its limit
END_RATE = 2.5  # the turn rate at the impact, as a multiple of the mean, so the speed peaks at the blow: at 2
#   the start's held derivatives make the rate overshoot and peak at 85% of the way (3 frames early)
LIFT_SHARE = 0.75  # share of the time to the impact by which the head has risen into the spin's plane and
#   gone out to the blow's radius (at 0.55 the rise ended while the head was slow, and its stop threw the wrist
#   to its peak speed 0.3-0.7 s before the blow: 27 grid cases failed hand_peak_timing, 8 at 0.75)
REACH_POWER = 1.5  # the head goes out to the blow's radius by this power of its turn rate's share
#   (_flung_reach): at 2 the reach came so late that two behind+180 overheads failed (shoulder_cone, hand_peak_timing);
#   at 1 the radius starts with only three held derivatives, and the hand set off at 0.6 m/s
LOOP_TILT = {"side_swing": 0.0, "overhead": math.radians(35.0)}  # the loop's plane turned about shoulder→E
APPROACH_TURN = {"side_swing": math.radians(20.0), "overhead": 0.0}  # how far E turns about the target's axis
#   toward the side the head comes from, for a level travel: the head then enters the target at about 24° to
#   its surface, 0.4 of its speed along the normal (full grid: median 1.7 → 4.7 m/s into the target; 30° gave
#   14 hand_jerk failures from the lifted earlier rounds). An overhead's travel is mostly down a vertical
#   target's side; turned 20°, close low targets flipped the way its head came round (misses of 10-20 cm on 14
#   grid cases), so it keeps E facing the shoulder
FIRST_TOUCH_DEPTH = 0.005  # m: how far the planned head may dip into the target's cylinder before the aim
#   (a head arriving on a circle from above a low target otherwise cuts through the target above E)
OVER_CLEARANCE = 0.05  # m: how far above the target's top the head passes on an earlier round of the spin
OVER_START = 0.55  # share of the time to the impact over which the tilt sets in (the start hangs at rest)
OVER_DEEP = 0.3  # m: the lift over the top is sized by how deep the unlifted head would pass into the target,
#   in full from this deep (a graze gets almost none: sizing it in full from a touch made the lift jump with
#   the aim)
OVER_SIDE_DEEP = 0.02  # m: the same for the lift that takes the head out of the target's side (a lifted head
#   also comes in toward the spin's centre). That lift is 0 at a touch, so it may be full from a shallow dip:
#   E on the approach side makes the round before the blow pass 1-5 cm inside the target, and with the top's
#   0.3 m that round was hardly lifted and the chain touched the target 6 frames early
MAX_OVER_LIFT = math.radians(60.0)  # the most the spin's lift is raised to carry the head over the target
WRIST_BEND = math.radians(35.0)  # the wrist cocks the handle this far toward the forearm's line, and holds
#   (the handle across the fist alone reaches 0.79 m from the shoulder; cocked, 0.9 m: a spin's reach)


@dataclass(frozen=True)
class TipPath:
    """Where the handle's tip should be at each frame (world), for :func:`solvers.strike.plan_strike`: the
    arm reaches it exactly, with the wrist cocked by ``wrist_bend`` radians and held."""

    tip: np.ndarray  # (F, 3)
    wrist_bend: float = WRIST_BEND
    elbow_side: np.ndarray | None = None  # (3,) or (F, 3) world: the elbow points this way (None: the blow
    #   type's poles)


@dataclass(frozen=True)
class Obstacle:
    """The target as the head's path must see it before the blow: a vertical cylinder about ``axis`` (3,)
    of ``touch_radius`` (its radius plus the head's) whose top the head's centre clears at ``top`` (m)."""

    axis: np.ndarray
    touch_radius: float
    top: float


@dataclass(frozen=True)
class HeadPlan:
    """The planned head, per frame (world), and the tip that makes a taut chain carry it there."""

    head: np.ndarray  # (F, 3) planned head centre
    tip: np.ndarray  # (F, 3) the chain's inverse: where the handle's tip must be
    speed: np.ndarray  # (F,) planned head speed, m/s
    turn: float  # rad the head turns about the shoulder from the start to the impact
    spin_start: float  # frame the spin starts at (the head hangs until then; a shortened spin's is later)


def rod_tip(head: np.ndarray, dt: float, chain_length: float, gravity: np.ndarray, drag: float = 0.0) -> np.ndarray:
    """The taut chain's inverse: ``head`` (N, 3) sampled every ``dt`` s → its pivot (N, 3),
    ``head + L·(a − g + c·v)/|a − g + c·v|`` with the head's velocity v and acceleration a by central
    differences; ``drag`` c (1/s) is the chain model's damping (dv/dt = −c·v), which the pull must beat."""
    vel = np.gradient(head, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    return head + chain_length * normalized(acc - np.asarray(gravity, float) + drag * vel)


def spin_basis(
    shoulder: np.ndarray,
    aim: np.ndarray,
    side: str,
    tilt: float,
    loop_tilt: float,
    body_axis: np.ndarray,
    target_axis: np.ndarray | None = None,
    touch_radius: float = 0.0,
) -> np.ndarray:
    """Columns (e1, e2, k): e1 the unit shoulder→aim, e2 the head's direction of travel at the aim, k = e1 × e2
    the spin's axis (its positive turn is the blow's sense).

    The travel at the aim is level (across the body, right to left for a right hand), tilted ``tilt``
    toward straight down. A ``loop_tilt`` turns the plane about e1, the way that keeps the loop farther
    from the vertical ``body_axis`` (a point on it). With a ``target_axis`` (a point on the target's
    vertical axis) and ``touch_radius`` (its radius plus the head's), the tilt is then held to what lets
    the head touch the target first at the aim (:func:`first_touch_tilt`)."""
    e1 = normalized(np.asarray(aim, float) - shoulder)
    up = UP
    level = normalized(np.cross(up, e1)) * (1.0 if side == "r" else -1.0)
    down = normalized(-up - (-up @ e1) * e1)

    def travel(angle: float) -> np.ndarray:
        return math.cos(angle) * level + math.sin(angle) * down

    angle = tilt
    if loop_tilt:
        reach = float(np.linalg.norm(np.asarray(aim, float) - shoulder))
        turns = np.linspace(0.0, 2.0 * math.pi, 25)[:-1]

        def clearance(angle: float) -> float:
            loop = shoulder + reach * (np.cos(turns)[:, None] * e1 + np.sin(turns)[:, None] * travel(angle))
            return float(np.min(np.linalg.norm((loop - body_axis)[:, :2], axis=1)))

        angle = max((tilt + loop_tilt, tilt - loop_tilt), key=clearance)
    if target_axis is not None:
        angle = first_touch_tilt(angle, shoulder, aim, level, down, target_axis, touch_radius)
    e2 = travel(angle)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=1)


def first_touch_tilt(
    angle: float,
    shoulder: np.ndarray,
    aim: np.ndarray,
    level: np.ndarray,
    down: np.ndarray,
    target_axis: np.ndarray,
    touch_radius: float,
) -> float:
    """The travel's tilt at the aim (rad from ``level`` toward ``down``) nearest ``angle`` at which the circle
    about the shoulder that arrives at the aim dips at most ``FIRST_TOUCH_DEPTH`` into the target's vertical
    cylinder just before it (``touch_radius``: its radius plus the head's): so the head first touches the
    target at the aim, not above or below it.

    A circle about the shoulder reaches farthest from the body at the shoulder's height, so one coming down
    onto a target below the shoulder passes through the target above the aim (and one rising to a high
    target, below it); a level travel only grazes. Near the aim the circle's gap to the cylinder is
    ``a·θ + b·θ²`` (θ < 0 before it): a = R·(n·e2), the travel's outward part (n the cylinder's outward
    normal at the aim), and b from the circle bending away from the target and the cylinder's own curve.
    Its deepest dip, a²/4b, is a smooth function of the tilt, so ``brentq`` finds a tilt that moves
    continuously with the target."""
    aim = np.asarray(aim, float)
    rel = aim - shoulder
    radius = float(np.linalg.norm(rel))
    outward = aim - np.asarray(target_axis, float)
    outward[2] = 0.0
    n = normalized(outward)
    tangent = np.cross(UP, n)  # the cylinder's horizontal tangent at the aim
    bend = max(-float(n @ rel) / 2.0, 1e-6)  # the circle curving away from the cylinder (−R·n·e1/2)

    def dip(a: float) -> float:
        travel = math.cos(a) * level + math.sin(a) * down
        out = radius * float(n @ travel)
        if out <= 0.0:
            return 0.0
        along = radius * float(tangent @ travel)
        return out * out / (4.0 * (bend + along * along / (2.0 * touch_radius)))

    if dip(angle) <= FIRST_TOUCH_DEPTH:
        return angle
    # the allowed tilt nearest ``angle``: toward level on the side it leans (a tilt past vertical turns
    # toward the reverse level, the nearer one)
    toward = 0.0 if math.cos(angle) >= 0.0 else math.copysign(math.pi, angle)
    if dip(toward) >= FIRST_TOUCH_DEPTH:  # an aim off the side facing the shoulder: level is the best there is
        return toward
    return float(brentq(lambda a: dip(a) - FIRST_TOUCH_DEPTH, toward, angle, xtol=1e-12))


def plan_head_path(
    shoulder: np.ndarray,
    hanging: np.ndarray,
    aim: np.ndarray,
    basis: np.ndarray,
    fps: float,
    impact: int,
    follow_end: int,
    chain_length: float,
    gravity: np.ndarray,
    drag: float = 0.0,
    obstacle: Obstacle | None = None,
    follow_turn: float = math.pi,
    spin_start: int = 0,
    centre_via: int = 0,
    first: HeadPlan | None = None,
    may_shorten: bool = True,
) -> HeadPlan:
    """The head spun from ``hanging`` (3,), at rest until frame ``spin_start``, to ``aim`` (3,) at frame
    ``impact``.

    ``shoulder`` (F, 3) is the striking shoulder per frame; the spin's centre moves from its frame-0 to its
    impact position on a quintic ease (a lunge's steps would otherwise shake the head's acceleration, and
    so the tip, at every footfall). ``basis`` is :func:`spin_basis`'s. After the impact the tip's spin
    slows to rest within ``follow_turn`` rad or so, by ``follow_end`` at the latest, and holds. With an
    ``obstacle`` (the target), an earlier round of the spin that would pass through it is lifted over it
    (:func:`_over_obstacle`). A wind-up that waits for the feet (issue 16) starts the spin late, so that it
    lasts as long and strikes as fast as without steps; until then the head hangs, carried by the shoulder.
    With ``centre_via`` (a frame before the impact) the centre eases first to that frame's shoulder, then
    on to the impact's (:func:`_spin_centre`). The head goes round once more when it hangs less than
    MIN_TURN from the aim; a waiting wind-up that ``may_shorten`` goes the short way from SHORT_TURN on, in
    a spin shortened to keep a full turn's pace. ``first``, the plan of the strike's first candidate, fixes
    both for the others: the way round nearest its turn, and its spin start, so Newton's corrections move
    the plan continuously with the aim (a candidate whose way round crossed a bound went round once more,
    and the aim never settled).
    """
    shoulder = np.asarray(shoulder, float)
    frames = len(shoulder)
    t, dt = _clock(frames, fps)
    ti, tf = impact / fps, follow_end / fps
    ts = min(max(spin_start, 0), impact - 1) / fps
    spin_time = ti - ts  # the spin's own clock runs from ts: tau = t - ts
    e1, e2, k = basis.T
    # the tip leans with the head's acceleration, so the tip's speed follows the head's jerk: every curve
    # of the head starts with no jerk or snap either (degree 9 there), or the hand would set off at 6 m/s
    centre = _spin_centre(shoulder, fps, impact, min(max(centre_via, 0), impact - 1))

    start = np.asarray(hanging, float) - shoulder[0]
    r0, r_e = float(np.linalg.norm(start)), float(np.linalg.norm(np.asarray(aim, float) - shoulder[impact]))
    lift0 = math.asin(float(np.clip(normalized(start) @ k, -1.0, 1.0)))
    flat = start - (start @ k) * k
    turn = (-math.atan2(float(flat @ e2), float(flat @ e1))) % (2.0 * math.pi)  # hanging → aim, blow's sense
    if first is not None:  # the first candidate's rounds and spin start (plan_head_path's docstring)
        turn += 2.0 * math.pi * round((first.turn - turn) / (2.0 * math.pi))
        ts = first.spin_start / fps
        spin_time = ti - ts
    else:
        shortened = may_shorten and ts > 0.0 and turn >= SHORT_TURN
        if turn < MIN_TURN and not shortened:
            turn += 2.0 * math.pi
        if shortened:  # at a full turn's pace: the rate at the blow is END_RATE · 2π / the thesis's spin time
            spin_time *= max(min(1.0, turn / (2.0 * math.pi)), MIN_SPIN_SHARE)
            ts = ti - spin_time
    rate = END_RATE * turn / spin_time
    # each coordinate C² in time, at rest at the start to START_ORDER (the hanging chain), the turn at its
    # impact rate with no acceleration at the blow
    # (each curve is linear in its end values: a sum of unit curves made once per strike, _spin_curves)
    blow = t <= ti + 0.5 * dt
    # the spin is carried on at its impact rate for a few samples past the blow, so that the head's
    # acceleration (and so the tip) at the impact comes from central differences
    on = t <= ti + 4.5 * dt
    before = np.clip(t[on] - ts, 0.0, spin_time)
    unit = _spin_curves(frames, fps, impact, ts, spin_time)
    angle = np.where(t[on] > ti, rate * (t[on] - ti), rate * unit.rate - turn * unit.turn)
    up, r = lift0 * unit.lift, _flung_reach(angle, t[on], dt, ts + LIFT_SHARE * spin_time, r0, r_e)
    if obstacle is not None:
        up = up + _over_obstacle(before / spin_time, centre[on], r, angle, up, basis, obstacle)
    head = centre[on] + r[:, None] * _spin_way(angle, up, basis)
    spun_tip = rod_tip(head, dt, chain_length, gravity, drag)
    n = int(blow.sum())
    tip = np.empty((len(t), 3))
    tip[blow] = spun_tip[:n]
    tip[~blow] = _slowing(spun_tip[n - 3 : n + 2], dt, centre[-1], basis, t[~blow] - ti, tf - ti, follow_turn)
    speed = np.linalg.norm(np.gradient(head, dt, axis=0), axis=1)[:n]
    every = slice(None, None, SUBSAMPLES)
    head_frames = np.concatenate([head[:n][every], np.repeat(head[n - 1 : n], frames - impact - 1, axis=0)])
    speed_frames = np.concatenate([speed[every], np.zeros(frames - impact - 1)])
    return HeadPlan(head=head_frames, tip=tip[every], speed=speed_frames, turn=turn, spin_start=ts * fps)


def _flung_reach(angle: np.ndarray, t: np.ndarray, dt: float, t_out: float, r0: float, r_e: float) -> np.ndarray:
    """(N,) the head's radius about the spin's centre: from the hanging ``r0`` out to the blow's ``r_e`` as the
    spin's pull grows, by the share ``x = (ω/ω_out)^REACH_POWER`` of the turn rate ω at ``t`` (s) to its rate
    at ``t_out`` (LIFT_SHARE of the spin), eased as ``1 − (1 − x)³`` so the radius arrives there with no rate
    or curvature, then held. Why: the hanging head sits closer to the shoulder than the blow's radius, below
    it, so going out means going down; sent out from the spin's start, the slow head was made to fall
    outward before the spin could pull it, adding to the rod reading's early swing. (The turn rate's profile
    is the same for every spin, so this is a fixed ease of the spin's own clock, later and steeper than the
    old one; docs/design.md has the grid's numbers.)"""
    omega = np.gradient(angle, dt)
    omega_out = max(float(np.interp(t_out, t, omega)), 1e-9)
    x = np.where(t < t_out, np.clip(omega / omega_out, 0.0, 1.0), 1.0) ** REACH_POWER
    return r0 + (r_e - r0) * (1.0 - (1.0 - x) ** 3)


def _spin_centre(shoulder: np.ndarray, fps: float, impact: int, via: int) -> np.ndarray:
    """(samples, 3) the spin's centre: the frame-0 shoulder eased to the impact's; with ``via`` > 0, eased
    to frame ``via``'s shoulder first and from there to the impact's. Why: a lunge's last step lands at the
    blow, so its body travels during the spin; one ease from frame 0 ran up to 47 cm ahead of the shoulder
    mid-spin, past the arm's reach, and the arm could not carry the planned tip (misses of 6-26 cm)."""
    if via <= 0:
        return shoulder[0] + (shoulder[impact] - shoulder[0]) * _centre_ease(len(shoulder), fps, impact)
    t, _ = _clock(len(shoulder), fps)
    tv, ti = via / fps, impact / fps
    first = _UNIT_EASE(np.clip(t / tv, 0.0, 1.0))[:, None]
    second = _UNIT_EASE(np.clip((t - tv) / (ti - tv), 0.0, 1.0))[:, None]
    return shoulder[0] + (shoulder[via] - shoulder[0]) * first + (shoulder[impact] - shoulder[via]) * second


def _clock(frames: int, fps: float) -> tuple[np.ndarray, float]:
    """The head plan's sample times (SUBSAMPLES a frame, from frame 0 to the last) and their step, s."""
    dt = 1.0 / (fps * SUBSAMPLES)
    return np.arange((frames - 1) * SUBSAMPLES + 1) * dt, dt


_AT_REST = [0.0] * START_ORDER  # the first to START_ORDER-th derivatives of a curve that starts at rest
_UNIT_EASE = BPoly.from_derivatives([0.0, 1.0], [[0.0, *_AT_REST], [1.0, *_AT_REST]])  # 0 to 1 over [0, 1],
#   at rest at both ends to START_ORDER (degree 9): the spin centre's ease


@dataclass(frozen=True)
class _UnitCurves:
    """The spin's curves for unit end values at the spin's clock (plan_head_path's ``before``), each C² and
    at rest at its start to START_ORDER: ``turn`` from 1 to 0 and ``rate`` from 0 to a unit rate at the
    blow, with no acceleration there; ``lift`` from 1 to rest at LIFT_SHARE of the spin (the head risen into
    its plane), held after it. (The head's radius follows the turn rate: :func:`_flung_reach`.)"""

    turn: np.ndarray
    rate: np.ndarray
    lift: np.ndarray


@lru_cache(maxsize=32)
def _spin_curves(frames: int, fps: float, impact: int, ts: float, spin_time: float) -> _UnitCurves:
    """A strike's unit spin curves, made once for all its candidates: only the end values (the turn, its
    rate, the start's lift) differ between them, and BPoly is slow to build."""
    t, dt = _clock(frames, fps)
    before = np.clip(t[t <= impact / fps + 4.5 * dt] - ts, 0.0, spin_time)  # as plan_head_path's
    ends, knots = [0.0, spin_time], [0.0, LIFT_SHARE * spin_time, spin_time]
    curves = _UnitCurves(
        turn=BPoly.from_derivatives(ends, [[1.0, *_AT_REST], [0.0, 0.0, 0.0]])(before),
        rate=BPoly.from_derivatives(ends, [[0.0, *_AT_REST], [0.0, 1.0, 0.0]])(before),
        lift=BPoly.from_derivatives(knots, [[1.0, *_AT_REST], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])(before),
    )
    for values in (curves.turn, curves.rate, curves.lift):
        values.flags.writeable = False
    return curves


@lru_cache(maxsize=32)
def _centre_ease(frames: int, fps: float, impact: int) -> np.ndarray:
    """(samples, 1) the spin centre's ease from the frame-0 shoulder to the impact's: the same for every
    candidate of a strike, so it is made once (a read-only array)."""
    t, _ = _clock(frames, fps)
    ti = impact / fps
    ease = BPoly.from_derivatives([0.0, ti], [[0.0, *_AT_REST], [1.0, *_AT_REST]])(np.minimum(t, ti))[:, None]
    ease.flags.writeable = False
    return ease


def recover(
    tip: np.ndarray, stance: np.ndarray, shoulder: np.ndarray, basis: np.ndarray, follow_end: int
) -> np.ndarray:
    """``tip`` (F, 3) after frame ``follow_end`` brought back to the ``stance`` tip (3,) at the last frame.

    In the spin's coordinates about the shoulder (F, 3): the turn comes back the way the blow went (never
    on round, through the back), lift and reach ease across; a quintic ease, so the arm starts and ends
    at rest. The shoulder carries it, so the return steps of a lunge take the weapon home with them."""
    tip = np.array(tip, dtype=float)
    frames = len(tip)
    if follow_end >= frames - 1:
        return tip
    start, end = _spin_coords(tip[follow_end] - shoulder[follow_end], basis), _spin_coords(stance - shoulder[-1], basis)
    end[0] = start[0] - (start[0] - end[0]) % (2.0 * math.pi)  # back against the blow's sense
    ease = _ease((np.arange(follow_end + 1, frames) - follow_end) / (frames - 1 - follow_end))
    angle, up, reach = (a + (b - a) * ease for a, b in zip(start, end, strict=True))
    tip[follow_end + 1 :] = shoulder[follow_end + 1 :] + reach[:, None] * _spin_way(angle, up, basis)
    return tip


def spin_share(frames: int, spin_start: float, impact: int, follow_end: int) -> np.ndarray:
    """(frames,) how far the spin has taken over the arm: 0 while the head hangs, rising (a quintic ease)
    as the head rises into the spin's plane (LIFT_SHARE of the spin), 1 through the blow and the
    follow-through, easing back to 0 over the recovery."""
    f = np.arange(frames, dtype=float)
    rise = max(LIFT_SHARE * (impact - spin_start), 1.0)
    fall = max(frames - 1 - follow_end, 1)
    return _ease((f - spin_start) / rise) * (1.0 - _ease((f - follow_end) / fall))


def _over_obstacle(
    elapsed: np.ndarray,
    centre: np.ndarray,
    radius: np.ndarray,
    angle: np.ndarray,
    lift: np.ndarray,
    basis: np.ndarray,
    obstacle: Obstacle,
) -> np.ndarray:
    """The extra lift (N,) that carries the head over the target on an earlier round of the spin.

    A spin of more than a turn passes the target once before the blow. A close target (a step back, a front
    target at knee height) then stands in the head's way, and the chain lands on it early. Flail fighters
    spin the head over it: the spin's plane is tilted up toward the target's bearing, by the lift
    ``A·(1 + cos(φ − bearing))/2``, spread over the whole round so the chain follows (a bump only where the
    head crosses the target needs 40 g, and the chain flew off). The tilt sets in while the head rises
    into the plane and is gone by the last quarter turn before the blow (quintic eases, so the path stays
    C²). A is the largest lift any sample needs to put the head's centre over the target's ``top`` or out
    of its side, weighted by the tilt's share there: continuous in the target's place. ``elapsed`` is the time as a
    share of the time to the impact."""
    e1, e2, k = basis.T
    rise = float(k[2])
    if abs(rise) < 1e-6:  # a level spin axis (an upright plane): a lift moves the head sideways
        return np.zeros_like(lift)
    # the target's bearing about the moving centre, in the spin's turn: the spin's plane is tilted up toward
    # it over the earlier rounds (a plane tilt, spread over the whole round, which the slow chain follows)
    rel = np.asarray(obstacle.axis, float) - centre
    bearing = np.arctan2(rel @ e2, rel @ e1)
    weight = (
        0.5
        * (1.0 + np.cos(angle - bearing))
        * _ease((-0.5 * math.pi - angle) / (0.5 * math.pi))
        * _ease(elapsed / OVER_START)
    )
    if not np.any(weight > 0.0):
        return np.zeros_like(lift)
    sign = math.copysign(1.0, rise)
    # only the samples the tilt weighs, where the unlifted head would pass into the target's footprint (elsewhere
    # it passes short of it), can need a lift: the others weigh 0 in the amount, so they are not computed
    weighed = np.flatnonzero(weight > 0.0)
    head = centre[weighed] + radius[weighed, None] * _spin_way(angle[weighed], lift[weighed], basis)
    off = np.linalg.norm((head - np.asarray(obstacle.axis, float))[:, :2], axis=1) - obstacle.touch_radius
    inside = weighed[off < 0.0]
    if not inside.size:
        return sign * 0.0 * weight  # as the amount 0 below gives it, signed zeros and all
    # the lift each of them needs to put the head's centre over the top or out of the side, on a grid of
    # lifts (toward up)
    extra = np.linspace(0.0, MAX_OVER_LIFT, 121)
    lifted = lift[inside, None] + sign * extra[None, :]
    flat = np.cos(angle[inside])[:, None] * e1 + np.sin(angle[inside])[:, None] * e2  # (n, 3)
    lifted_head = centre[inside, None, :] + radius[inside, None, None] * (
        np.cos(lifted)[..., None] * flat[:, None, :] + np.sin(lifted)[..., None] * k
    )  # (n, lifts, 3)
    over = lifted_head[..., 2] - obstacle.top
    beside = np.linalg.norm((lifted_head - np.asarray(obstacle.axis, float))[..., :2], axis=-1) - obstacle.touch_radius
    rows = np.arange(inside.size)
    depth = -off[off < 0.0]
    over_lift = _first_clear(over, extra) * _ease(depth / OVER_DEEP)
    # out of the side: only up to the lift that takes the head farthest out (a tilted spin may first carry it
    # further in), and faded in by how far out that is, so the side's lift grows from nothing where lifting
    # barely clears (a full lift from the first lift that clears at all jumped 0 → 60° over 3 cm of aim)
    farthest = np.argmax(beside, axis=1)
    side_lift = _first_clear(np.where(extra[None, :] <= extra[farthest][:, None], beside, -np.inf), extra)
    side_share = np.clip(beside[rows, farthest] / OVER_CLEARANCE, 0.0, 1.0) * _ease(depth / OVER_SIDE_DEEP)
    amount = float(np.max(weight[inside] * np.maximum(over_lift, side_lift * side_share)))
    return sign * amount * weight


def _first_clear(clearance: np.ndarray, lifts: np.ndarray) -> np.ndarray:
    """(n,) the least of ``lifts`` (L,) at which each row of ``clearance`` (n, L) reaches 0, interpolated
    between grid lifts; MAX_OVER_LIFT where none does."""
    rows = np.arange(clearance.shape[0])
    first = np.argmax(clearance >= 0.0, axis=1)
    reached = clearance[rows, first] >= 0.0
    prev = np.maximum(first - 1, 0)
    a0, a1 = clearance[rows, prev], clearance[rows, first]
    frac = np.where(first > 0, -a0 / np.where(a1 > a0, a1 - a0, 1.0), 0.0)
    return np.where(reached, lifts[prev] + frac * (lifts[1] - lifts[0]), MAX_OVER_LIFT)


def approach_point(point: np.ndarray, axis: np.ndarray, travel: np.ndarray, turn: float) -> np.ndarray:
    """``point`` (3,) on a vertical target turned about its ``axis`` (a point on it) toward the side a head
    moving along ``travel`` (3,) comes from, by ``turn`` rad times the travel's share along the surface's level
    tangent there. Why: a head passing the point nearest the shoulder on a circle about the shoulder moves
    along the surface; turned upstream, the same circle crosses into the target there. The share makes the
    turn continuous in the travel (a travel straight down turns nothing)."""
    axis = np.asarray(axis, float)
    out = np.asarray(point, float) - axis
    level = np.array([out[0], out[1], 0.0])
    tangent = np.cross(UP, normalized(level))  # the positive turn's way about the axis
    angle = -turn * float(tangent @ normalized(np.asarray(travel, float)))
    if angle == 0.0:  # the point itself, to the bit (an overhead's E)
        return np.asarray(point, float).copy()
    return axis + yaw_vectors(out, angle)


def _ease(x: np.ndarray) -> np.ndarray:
    """The quintic smoothstep of ``x`` clipped to [0, 1]: 0 to 1 with no slope or curvature at either end."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def _spin_coords(rel: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """(turn, lift, reach) of a vector (3,) in the spin's basis."""
    e1, e2, k = basis.T
    reach = float(np.linalg.norm(rel))
    flat = rel - (rel @ k) * k
    return np.array(
        [math.atan2(float(flat @ e2), float(flat @ e1)), math.asin(float(np.clip(rel @ k / reach, -1, 1))), reach]
    )


def _spin_way(angle: np.ndarray, up: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Unit directions (N, 3) at turns ``angle`` and lifts ``up`` (N,) in the spin's basis."""
    e1, e2, k = basis.T
    return np.cos(up)[:, None] * (np.cos(angle)[:, None] * e1 + np.sin(angle)[:, None] * e2) + np.sin(up)[:, None] * k


# the quintics on [0, 1] from a unit value, rate or acceleration at 0 (and rest at 1), and to a unit value at 1
_STOP_CURVES = tuple(
    BPoly.from_derivatives([0.0, 1.0], ends)
    for ends in ([[1.0, 0.0, 0.0], [0.0] * 3], [[0.0, 1.0, 0.0], [0.0] * 3], [[0.0, 0.0, 1.0], [0.0] * 3])
    + ([[0.0] * 3, [1.0, 0.0, 0.0]],)
)


def _slowing(
    tip: np.ndarray,
    dt: float,
    centre: np.ndarray,
    basis: np.ndarray,
    after: np.ndarray,
    span: float,
    follow_turn: float,
) -> np.ndarray:
    """The tip after the blow: its turn, lift and reach about ``centre`` carried on from the five samples
    ``tip`` (5, 3) centred on the impact (value and rate; the lift's and reach's acceleration too, so they
    stay C²) and brought to rest within ``span`` seconds, then held. The head meets the target and slows by
    itself; the arm follows through, round by about ``follow_turn`` rad (the thesis's follow-through sweep):
    slowed over the whole span from the impact's rate it swept on half a turn, which the recovery then had
    to whip back (the head and the wrist were fastest there, not at the blow).

    The turn's acceleration is not carried past the blow, so the tip's turn is C¹ there, not C² (its lift
    and reach stay C²): the arm stops driving the spin at the impact. At the blow the tip's turn still gains
    4-31% of its rate a frame (it catches up with the head as the head's lean ends), and carried on, the tip
    kept pulling the head forward after the impact: on six grid cases, lunges behind and a turn behind, the
    head was fastest 2-3 frames after the blow (docs/design.md)."""
    coords = np.stack([_spin_coords(rel, basis) for rel in tip[1:4] - centre], axis=1)  # (coordinate, sample)
    coords[0] = np.unwrap(coords[0])
    value, rate = coords[:, 1], (coords[:, 2] - coords[:, 0]) / (2.0 * dt)
    accel = (coords[:, 2] - 2.0 * coords[:, 1] + coords[:, 0]) / dt**2
    accel[0] = 0.0  # the turn's: from the blow on the arm no longer drives the spin (above)
    span = min(span, 2.0 * follow_turn / max(abs(float(rate[0])), 1e-9))  # a C² stop turns about rate·span/2
    rest = value + 0.5 * rate * span + accel * span**2 / 10.0
    # each coordinate the quintic from (value, rate, accel) to (rest, 0, 0) over the span: a sum of the unit
    # quintics on [0, 1], the rate and acceleration scaled to that clock
    h0, h1, h2, h3 = (curve(np.minimum(after, span) / span) for curve in _STOP_CURVES)
    angle, up, reach = (
        v * h0 + (r * span) * h1 + (a * span * span) * h2 + e * h3
        for v, r, a, e in zip(value, rate, accel, rest, strict=True)
    )
    return centre + reach[:, None] * _spin_way(angle, up, basis)
