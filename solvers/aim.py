"""The flail's chain on the strike, and head-aimed blows: plan the hand so that the *head* lands on the target.

Chain on the strike (:func:`attach_chain`)
-----------------------------------------
The handle is rigid in the fist, so it follows the weapon socket kinematically and the chain's anchor
is ``strike.handle_tip`` (world). The chain is simulated in world space: gravity along −Z, the ground
plane ``z = ground_z`` (0: Blender's world ground), the wielder's own capsules from its animated pose
(``solvers.body``) and the target's capsule, flagged so the head's touching it is reported. It starts
hanging at rest from the stance's handle tip and settles ``SETTLE_FRAMES`` frames before the clip.

Time step, joint friction and the miss: :mod:`solvers.flail`.

Definitions
-----------
- **Target point** E (``Strike.aim_point``): formula 3.2's height (``h·k/2`` above the capsule's centre)
  on the target capsule's side facing the striking shoulder at the impact.
- **Miss** (``Strike.miss_m``): the distance from the head's *surface* to E at the impact frame,
  ``max(0, |head centre − E| − head_radius)``; 0 when the head touches E.
- **Impact frame** (``Strike.impact_frame``): for :func:`attach_chain` the frame it is given, by default
  the hand plan's impact ``phases['impact']``. For :func:`plan_aimed_strike` the frame the head lands on
  E, which the planner picks within ``IMPACT_WINDOW`` seconds of the hand's impact (the hand may pass its
  end point B a frame or two before or after the head lands: a flail is swung *through* the target) and
  no later than the head's first touch of the target capsule (after it the head rests on the target); the
  aimed Strike's ``phases['impact']`` is that frame too (the Blender side marks it) and
  ``hand_impact_frame`` keeps the hand's. ``head_speed`` is the head's speed there; ``contact_point`` and
  ``contact_frame`` the head's first touch of the target capsule in the strike and follow-through.

Head-aimed blows (:func:`plan_aimed_strike`)
-------------------------------------------
The head lags the hand by tens of degrees and swings wide, so the thesis's hand path (B on the line
shoulder → E, section 3.3) lands the head 0.4-0.9 m from E. The planner keeps the decision, the torso,
the footwork and the timing, and searches the hand's path over five parameters, seeded by the thesis's
formulas (the unaimed strike is the first candidate):

1. ``lead`` (deg): the point the hand aims at (``plan_strike(hand_aim=…)``) turned about the swing's own
   axis at the impact (the vertical for a side swing, across the body for an overhead), along the blow:
   the hand leads the lagging head. It mostly sets *when* the head passes E;
2. ``tilt`` (deg): that point turned out of the blow's plane (down for a side swing, toward the striking
   side for an overhead). Formula 3.2's k would move it too, but k also moves the decision's radii;
3. ``reach``: how far the hand reaches at B, as a share of the arm's range (0: drawn in, 1: full reach);
4. ``alpha`` (deg, added to the params' α): the swing angle of formula 3.3, the arc's bulge;
5. ``windup`` (m): the wind-up deviation i of formula 3.1 — how far back the wind-up goes, so the phase
   of the chain's whip at the impact. It is rough (0.02 m of it can move the head 30 cm), so it is only
   varied in the first batch, never refined.

The head's position at a frame is a smooth but many-valleyed function of these, so the search is
global-then-local: one batch of candidates — the seed and a design over tilts and wind-ups — (the chain
simulates a batch in one call, as its "characters"); a warm start of three candidates that lead and tilt
the hand by the seed head's own lag behind E (seen from the shoulder); then ``scipy.optimize.least_squares``
from the candidates whose heads pass closest to E, on the *crossing residual* (:func:`_crossing`): the
closest approach of the head's continuous path to E plus its timing error at the chosen frame, so the
lead steers the timing and the rest the path. Jacobians: one finite-difference batch per valley, then
Broyden's update (no evaluations). Until a clean hit is found (_Search.score), the search starts again
at other wind-ups (RESTART_WINDUPS; the wind-up sets the chain's phase at the blow, so each has its own
valleys), then polishes the best candidate for a few rounds while that gains, then tries the first batch's
further valleys. A start once refined is not refined again. Every candidate strike is one evaluation;
the footwork is solved once (the hand's path does not change it) and the chain only runs to the last
frame that can be the impact. Everything is deterministic.

What it reaches (tests/solvers/test_aim.py's grid of 28 blows, built-in fighter, 30 fps: both blow
types, 10/50/90 % of the striking zone, front/left/right, knee to head, a left hand, a centimetre
armature, a lunge and a step back; best_aimed_strike's budget of 320 candidates): all within 5 cm, with
numpy 1.26 and 1.24 alike (the chain is chaotic, so the last centimetres differ between them). The striking
distance is what the head reaches (decision.head_reach: the handle held off the forearm, the chain
trailing it), not arm and weapon in one line, so the zone's far end is within reach. The search ranks
first the blows the quality report would pass on their timing and wrist (_Search.score). Where it finds
no hit within the tolerance the planner returns its best-ranked strike with a warning.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from .body import body_capsules, join_capsules, target_capsule
from .chain.simulate import simulate_chain
from .chain.spec import Capsules, ChainMotion, ChainSpec
from .decision import ARM_USE, arm_reach, grip_offset
from .flail import SETTLE_FRAMES, chain_spec, chain_substeps, head_miss, impact_window_frames
from .footwork_plan import Footwork, FootworkOnce
from .geometry import FORWARD, UP, angle_about, rodrigues
from .limbs import IMPACT_MAX_FLEXION, MIN_ARM_FLEXION, limb_from_rig
from .params import StrikeParams, Target, Weapon
from .quality.chain import chain_length_error
from .quality.kinematics import HAND_PEAK_WINDOW, HEAD_PEAK_WINDOW, JERK_LIMIT, jerk_series, path_speed
from .rig import Rig
from .strike import Strike, plan_strike

__all__ = [
    "AIM_EVALUATIONS",
    "AIM_RETRY_EVALUATIONS",
    "attach_chain",
    "best_aimed_strike",
    "check_number",
    "plan_aimed_strike",
    "simulate_strikes",
    "strike_capsules",
]

AIM_EVALUATIONS = 40  # default bound on the candidate strikes simulated per aimed strike
AIM_RETRY_EVALUATIONS = 320  # best_aimed_strike's bound: it searches on past AIM_EVALUATIONS until a clean hit
GOOD_SHARE = 0.5  # the search stops at a clean hit (_Search.score) whose miss is below this share of the tolerance
FIRST_LEAD = 30.0  # deg: the first batch's lead (the refinement moves it: it sets the timing) ...
FIRST_TILTS = (-30.0, 0.0, 30.0)  # deg: ... its tilts ...
WINDUP_SHARES = (0.7, 1.0, 1.4)  # ... and its wind-up deviations, as shares of the params' i (formula 3.1)
FIRST_REACH = 0.5  # ... its reach (the warm start's too) ...
FAR_REACH = 0.9  # ... and a longer one for each tilt (the chain trails: far points need the arm out)
WARM_TILTS = (-20.0, 0.0, 20.0)  # deg: the warm-start candidates' tilts about the seed's own correction
# lead, tilt, reach, Δalpha, i; the bounds keep the hand in front of the body and alpha within 3.3's range
LOWER = np.array([-60.0, -60.0, -0.2, -40.0, 0.0])
UPPER = np.array([150.0, 90.0, 1.2, 40.0, 1.5])
SCALES = np.array([10.0, 10.0, 0.3, 10.0, 0.15])  # typical sizes of the parameters (least_squares x_scale)
STEPS = np.array([2.0, 2.0, 0.1, 3.0, 0.05])  # finite-difference steps
REFINED = np.array([0, 1, 2, 3])  # the parameters least_squares moves (not the wind-up: too rough)
LS_EVALUATIONS = 10  # least_squares residual evaluations per valley before the next one is tried
MAX_VALLEYS = 5  # valleys refined at most
POLISH_WINDUPS = (0.9, 1.1)  # shares of the best candidate's wind-up tried when polishing stalls
EARLY_PEAK_PENALTY = 0.5  # tolerance share added for a head peaking early, and for a flawed wrist (_Search.score)
HIT_TIER, MISS_TIER = 10.0, 20.0  # tolerances a hit the report fails, and a miss, are ranked above a clean hit
MIN_VALLEY_BUDGET = 8  # evaluations a valley needs to be worth starting (a Jacobian batch, then steps)
POLISH_GAIN = 0.002  # m: polishing goes on only while a refinement brings the best this much closer ...
POLISH_ROUNDS = 3  # ... for at most this many rounds (then the budget goes to fresh starts)
RESTART_WINDUPS = (1.25, 0.8, 1.6)  # shares of the params' wind-up the search starts again at (_restart)
RESTART_VALLEYS = 2  # valleys refined per restart


# --------------------------------------------------------------------------------------------------
# the chain on a strike


def strike_capsules(
    strike: Strike, target: Target | None, frames: int | None = None, radii: Mapping[str, float] | None = None
) -> Capsules:
    """World capsules of ``strike``'s wielder (from its pose) over its first ``frames`` frames, then the
    target's (the last, flagged) unless ``target`` is None."""
    strike = _check_strike(strike)
    frames = strike.frame_count if frames is None else int(frames)
    pose = strike.pose
    part = type(pose)(rotations=pose.rotations[:frames], heads=pose.heads[:frames], tails=pose.tails[:frames])
    body = body_capsules(strike.frame.rig, part, radii, to_world=strike.frame)
    return body if target is None else join_capsules(body, target_capsule(target, frames))


def simulate_strikes(
    strikes: list[Strike],
    target: Target | None,
    spec: ChainSpec,
    frames: int,
    ground_z: float,
    radii: Mapping[str, float] | None,
) -> ChainMotion:
    """One batched chain run over the first ``frames`` frames of ``strikes`` (all with the same timing);
    ``target`` None leaves the target's capsule out."""
    anchor = np.stack([s.handle_tip[:frames] for s in strikes])
    caps = [strike_capsules(s, target, frames, radii) for s in strikes]
    capsules = Capsules(
        a=np.stack([c.a for c in caps]),
        b=np.stack([c.b for c in caps]),
        radius=caps[0].radius,
        is_target=caps[0].is_target,
    )
    return simulate_chain(
        anchor,
        spec,
        strikes[0].fps,
        substeps=chain_substeps(strikes[0].fps),
        capsules=capsules,
        ground_z=ground_z,
        settle_frames=SETTLE_FRAMES,
    )


def _check_strike(strike: object) -> Strike:
    if not isinstance(strike, Strike):
        raise ValueError(f"strike must be a solvers.strike.Strike; got {type(strike).__name__}")
    if strike.frame_count and (strike.pose is None or strike.frame is None or strike.aim_point is None):
        raise ValueError("strike must come from plan_strike (it needs its pose, solve frame and aim point)")
    return strike


def check_number(name: str, value: object, lo: float, hi: float, unit: str = "m") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number in {lo:g} to {hi:g} {unit}; got {value!r}")
    if not (math.isfinite(float(value)) and lo <= float(value) <= hi):
        raise ValueError(f"{name} = {value!r} is out of range; allowed range: {lo:g} to {hi:g} {unit}")
    return float(value)


def attach_chain(
    strike: Strike,
    weapon: Weapon,
    target: Target,
    *,
    impact_frame: int | None = None,
    radii: Mapping[str, float] | None = None,
    ground_z: float = 0.0,
) -> Strike:
    """``strike`` with its chain simulated (world) and the blow measured at ``impact_frame``.

    ``impact_frame`` (0 to frame_count − 1) defaults to ``phases['impact']``; ``radii`` overrides body
    capsule radii (``solvers.body.body_parts``); ``ground_z`` (−1e5 to 1e5 m) is the world ground's
    height. A strike with no frames (out of reach) comes back unchanged.
    """
    strike = _check_strike(strike)
    spec = chain_spec(weapon)
    if not isinstance(target, Target):
        raise ValueError(f"target must be a solvers.params.Target; got {type(target).__name__}")
    ground_z = check_number("ground_z", ground_z, -1e5, 1e5)
    if strike.frame_count == 0:
        return strike
    frames = strike.frame_count
    impact = strike.phases["impact"] if impact_frame is None else impact_frame
    if isinstance(impact, bool) or not isinstance(impact, int | np.integer) or not 0 <= impact < frames:
        raise ValueError(f"impact_frame must be a whole number in 0 to {frames - 1}; got {impact_frame!r}")
    motion = simulate_strikes([strike], target, spec, frames, ground_z, radii)
    return _measured(strike, _unbatch(motion), spec, int(impact))


def _unbatch(motion: ChainMotion, c: int = 0) -> ChainMotion:
    """Character ``c`` of a batched run as an unbatched ChainMotion."""
    return replace(
        motion,
        positions=motion.positions[c],
        velocities=motion.velocities[c],
        head_speed=motion.head_speed[c],
        contact=motion.contact[c],
        contact_point=motion.contact_point[c],
        contact_normal=motion.contact_normal[c],
        contact_speed=motion.contact_speed[c],
        contact_capsule=motion.contact_capsule[c],
        batched=False,
    )


def _measured(strike: Strike, motion: ChainMotion, spec: ChainSpec, impact: int) -> Strike:
    """``strike`` with the chain fields filled from ``motion`` (unbatched, all frames)."""
    head = motion.positions[:, motion.head_index]
    window = slice(strike.phases["strike_start"], strike.phases["follow_end"] + 1)
    touched = np.nonzero(motion.contact[window])[0]
    contact_frame = int(touched[0] + window.start) if touched.size else None
    err = chain_length_error(motion.positions, spec)
    return replace(
        strike,
        chain=motion,
        impact_frame=impact,
        head_speed=float(motion.head_speed[impact]),
        miss_m=float(head_miss(head[impact], strike.aim_point, spec.head_radius)),
        contact_point=None if contact_frame is None else motion.contact_point[contact_frame].copy(),
        contact_frame=contact_frame,
        chain_stretch_max=float(max(err["max_per_link"], err["max_total"])),
    )


# --------------------------------------------------------------------------------------------------
# the aimed planner: geometry and candidates


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.asarray(fallback, float) / float(np.linalg.norm(fallback))


@dataclass(frozen=True)
class _Geometry:
    """What the thesis's own strike fixes for the search (world): E, the shoulder, the swing's axes, the
    arm's reach, the frames the head may land in."""

    e: np.ndarray  # the target point
    shoulder: np.ndarray  # the striking shoulder at the impact
    to_e: np.ndarray  # unit shoulder → E
    swing: np.ndarray  # unit: turning about it carries the hand along its blow
    across: np.ndarray  # unit: turning about it tilts the hand out of the blow's plane
    weapon_reach: float  # wrist → head's far side, the weapon taut (plan_strike's ArmSetup.weapon_reach)
    reach_lo: float  # the wrist's nearest and farthest distance from the shoulder at B (ArmSetup)
    reach_hi: float
    window: tuple[int, int]  # first and last frame the head may land in
    frames: int  # frames the search simulates
    fps: float
    head_radius: float

    @classmethod
    def of(cls, seed: Strike, weapon: Weapon, side: str) -> _Geometry:
        srig = seed.frame.rig
        impact = seed.phases["impact"]
        e = np.asarray(seed.aim_point, float)
        shoulder = seed.frame.to_world(seed.pose.heads[impact, srig.index(f"upperarm_{side}")])
        forward = seed.frame.directions_to_world(FORWARD)
        to_e = _unit(e - shoulder, forward)
        # the swing's axis: the hand's angular velocity about the shoulder at the impact, kept off to_e
        hand = seed.hand_path
        velocity = (hand[min(impact + 1, len(hand) - 1)] - hand[max(impact - 1, 0)]) * (0.5 * seed.fps)
        w = np.cross(hand[impact] - shoulder, velocity)
        w = w - (w @ to_e) * to_e
        swing = _unit(w, _unit(UP - (UP @ to_e) * to_e, np.cross(to_e, forward)))
        across = np.cross(swing, to_e) * (1.0 if side == "r" else -1.0)  # mirrored: + tilts down for both hands
        arm = limb_from_rig(srig, f"upperarm_{side}", f"lowerarm_{side}", f"hand_{side}", FORWARD)
        grip = grip_offset(srig, side)
        span = impact_window_frames(seed.fps)
        lo = max(impact - span, seed.phases["strike_start"] + 1)
        hi = min(impact + span, seed.phases["follow_end"])
        return cls(
            e=e,
            shoulder=shoulder,
            to_e=to_e,
            swing=swing,
            across=across,
            weapon_reach=grip + weapon.length,
            reach_lo=arm.reach_at(IMPACT_MAX_FLEXION),
            reach_hi=min(ARM_USE * arm_reach(srig, side) - grip, arm.reach_at(MIN_ARM_FLEXION)),
            window=(lo, hi),
            frames=min(hi + 2, seed.frame_count),  # frame hi's motion needs the anchor at hi + 1 (its tangent)
            fps=float(seed.fps),
            head_radius=float(weapon.head_radius),
        )

    def hand_aim(self, x: np.ndarray) -> np.ndarray:
        """The point the hand aims at for parameters x (lead, tilt, reach, Δalpha, i)."""
        u = rodrigues(rodrigues(self.to_e, self.across, math.radians(x[1])), self.swing, math.radians(x[0]))
        return self.shoulder + (self.weapon_reach + self.reach_lo + x[2] * (self.reach_hi - self.reach_lo)) * u

    def seed_x(self, params: StrikeParams) -> np.ndarray:
        """The thesis's strike in these parameters: no lead or tilt, the reach that aims at E itself."""
        reach = (float(np.linalg.norm(self.e - self.shoulder)) - self.weapon_reach - self.reach_lo) / max(
            self.reach_hi - self.reach_lo, 1e-9
        )
        return np.array([0.0, 0.0, np.clip(reach, LOWER[2], UPPER[2]), 0.0, params.windup_deviation])


@dataclass
class _Candidate:
    x: np.ndarray
    strike: Strike
    head: np.ndarray  # (frames, 3) head centre per frame, world
    velocity: np.ndarray  # (frames, 3) head velocity per frame, m/s
    miss: np.ndarray  # (frames,)
    first_touch: int  # first frame of the strike whose substeps saw the head touch the target (or frames)
    peak: int  # frame of the head's top speed over the simulated frames
    touch_point: np.ndarray  # (3,) where on the target's surface the head first touched it (at first_touch)
    hand_peak: int  # frame of the wrist's top speed over the whole clip (as the quality report finds it)
    jerky: bool  # the wrist's path jerks harder than the quality report's JERK_LIMIT somewhere


class _BudgetSpentError(Exception):
    """The evaluation budget is used up (ends the search)."""


class _GoodEnoughError(Exception):
    """A clean hit within GOOD_SHARE of the tolerance, or within it past the soft budget (ends the search)."""


@dataclass
class _Search:
    """The candidates' inputs, the evaluation count and the best candidate so far."""

    rig: Rig
    weapon: Weapon
    target: Target
    world_matrix: np.ndarray
    params: StrikeParams
    footwork: Footwork | None
    radii: Mapping[str, float] | None
    ground_z: float
    budget: int  # candidates at most
    good: float  # stop below this miss ...
    soft_budget: int  # ... or, past this many candidates, below the tolerance
    tolerance: float
    geo: _Geometry
    spec: ChainSpec
    evaluations: int = 0
    progress: Callable[[int, int], None] | None = None  # told (evaluations, budget) after each batch
    refined: set = field(default_factory=set)  # (x, frame) starts already refined (deterministic: no repeats)
    best: _Candidate | None = None
    best_frame: int = -1
    best_score: float = math.inf  # the best's score (tiered: see score)

    @property
    def best_miss(self) -> float:
        return math.inf if self.best is None else float(self.best.miss[self.best_frame])

    def score(self, cand: _Candidate, frame: int) -> float:
        """How good landing ``cand`` at ``frame`` is (lower is better), in three tiers of the tolerance:

        - [0, tol]: a blow the quality report passes: within the tolerance, the head not fastest
          HEAD_PEAK_WINDOW or more before it (a frame's margin: the report differentiates positions,
          this uses the chain's velocities), the wrist fastest within HAND_PEAK_WINDOW of it, its path
          never jerking past JERK_LIMIT, landing no later than the head's first touch of the target;
        - from HIT_TIER · tol: a hit that fails one of those; from MISS_TIER · tol: a miss.

        Within a tier: the miss, plus EARLY_PEAK_PENALTY of the tolerance for an early head peak or a
        jerky or mistimed wrist, and the whole tolerance after the first touch (the blow is where the
        head meets the target, not where it rests against it after a glance). Why tiers: a close blow
        the report fails is no better than a slightly farther one it passes, and the search only
        stops early on the first tier. The first tier approximates the report: the head's peak is
        looked for only over the simulated frames, and only an early one counts."""
        fps = self.geo.fps
        early = frame - cand.peak >= math.floor(HEAD_PEAK_WINDOW * fps + 1e-9)
        wrist_flawed = cand.jerky or abs(cand.hand_peak - frame) > HAND_PEAK_WINDOW * fps + 1e-9
        after_touch = frame > cand.first_touch  # the blow landed where the head first met the target
        miss = float(cand.miss[frame])
        within = (
            miss
            + (EARLY_PEAK_PENALTY * self.tolerance if early else 0.0)
            + (EARLY_PEAK_PENALTY * self.tolerance if wrist_flawed else 0.0)
            + (self.tolerance if after_touch else 0.0)
        )
        if miss > self.tolerance:
            return MISS_TIER * self.tolerance + within
        if early or wrist_flawed or after_touch:
            return HIT_TIER * self.tolerance + within
        return within

    def params_for(self, x: np.ndarray) -> StrikeParams:
        alpha = float(np.clip(self.params.alpha + x[3], -75.0, 75.0))
        return replace(self.params, swing_angle=alpha, windup_deviation=float(x[4]))

    def evaluate(self, xs: list[np.ndarray]) -> list[_Candidate]:
        """Plan and simulate candidates in one batched chain run; _BudgetSpentError past the budget."""
        if self.evaluations + len(xs) > self.budget:
            raise _BudgetSpentError
        self.evaluations += len(xs)
        xs = [np.clip(np.asarray(x, float), LOWER, UPPER) for x in xs]
        strikes = [
            plan_strike(
                self.rig,
                self.weapon,
                self.target,
                self.world_matrix,
                self.params_for(x),
                self.footwork,
                hand_aim=self.geo.hand_aim(x),
            )
            for x in xs
        ]
        motion = simulate_strikes(strikes, self.target, self.spec, self.geo.frames, self.ground_z, self.radii)
        heads = motion.positions[:, :, motion.head_index]
        vels = motion.velocities[:, :, motion.head_index]
        misses = head_miss(heads, self.geo.e, self.geo.head_radius)
        start = strikes[0].phases["strike_start"]
        touched = motion.contact[:, start:]
        first = np.where(touched.any(axis=1), start + np.argmax(touched, axis=1), self.geo.frames)
        peaks = np.argmax(np.sum(vels * vels, axis=-1), axis=1)
        points = motion.contact_point[np.arange(len(xs)), np.minimum(first, self.geo.frames - 1)]
        fps = self.geo.fps
        out = [
            _Candidate(
                x, s, heads[c], vels[c], misses[c], int(first[c]), int(peaks[c]), points[c],
                hand_peak=int(np.argmax(path_speed(s.hand_path, fps))),
                jerky=bool(np.nanmax(jerk_series(s.hand_path, fps), initial=0.0) > JERK_LIMIT),
            )
            for c, (x, s) in enumerate(zip(xs, strikes, strict=True))
        ]  # fmt: skip
        lo, hi = self.geo.window
        for cand in out:
            scores = [self.score(cand, j) for j in range(lo, hi + 1)]
            j = lo + int(np.argmin(scores))
            score = scores[j - lo]
            if score < self.best_score:
                self.best, self.best_frame, self.best_score = cand, j, score
        if self.progress is not None:
            self.progress(self.evaluations, self.budget)
        if self.best_score <= self.good or (self.evaluations >= self.soft_budget and self.best_score <= self.tolerance):
            raise _GoodEnoughError
        return out


# --------------------------------------------------------------------------------------------------
# the aimed planner: the search


def _crossing(cand: _Candidate, geo: _Geometry, frame: int) -> tuple[np.ndarray, float, float]:
    """The head's continuous path near ``frame`` against E: a 3-vector residual, the time of the path's
    closest approach to E (frames) and the head surface's distance to E there (m).

    The path is the cubic Hermite through the frames' positions and velocities. The residual is the
    closest approach's offset from the sphere of the head's radius round E (any touch of E counts) plus
    the timing error along the path, in metres at the head's speed. Why: the head moves up to half a
    metre per frame, so its offset at one frame mixes a smooth miss of the path with how far along it
    the head is; split, the lead steers the timing and the other parameters the path.
    """
    if frame == cand.first_touch:  # the head met the target on the way to this frame: where it did is the blow
        off = cand.touch_point - geo.e
        return off, float(frame), float(np.linalg.norm(off))
    lo, hi = geo.window
    f0, f1 = max(lo - 1, frame - 2, 0), min(hi + 1, frame + 2, len(cand.head) - 1)
    p, m = cand.head[f0 : f1 + 1], cand.velocity[f0 : f1 + 1] / geo.fps
    # cubic coefficients of each interval: h(u) = ((c3 u + c2) u + m0) u + p0
    c3 = 2 * p[:-1] + m[:-1] - 2 * p[1:] + m[1:]
    c2 = -3 * p[:-1] - 2 * m[:-1] + 3 * p[1:] - m[1:]
    u = np.linspace(0.0, 1.0, 17)[:-1, None, None]
    pts = ((c3 * u + c2) * u + m[:-1]) * u + p[:-1]  # (17, intervals, 3)
    q, k = np.unravel_index(int(np.argmin(np.sum((pts - geo.e) ** 2, axis=-1))), pts.shape[:2])
    t = float(u[q, 0, 0])
    for _ in range(4):  # Newton on |h(u) − E|² inside the interval: smooth in the parameters
        h = ((c3[k] * t + c2[k]) * t + m[k]) * t + p[k] - geo.e
        dh = (3 * c3[k] * t + 2 * c2[k]) * t + m[k]
        curv = float(dh @ dh + h @ (6 * c3[k] * t + 2 * c2[k]))
        if curv > 1e-12:
            t = float(np.clip(t - float(h @ dh) / curv, 0.0, 1.0))
    h = ((c3[k] * t + c2[k]) * t + m[k]) * t + p[k] - geo.e
    dh = (3 * c3[k] * t + 2 * c2[k]) * t + m[k]
    when = f0 + k + t
    distance = float(np.linalg.norm(h))
    off = h * (1.0 - geo.head_radius / distance) if distance > 1e-12 else np.zeros(3)
    along = float(np.linalg.norm(dh)) * (when - frame)  # m the crossing lies past the frame's point
    return off + along * _unit(dh, np.array([1.0, 0.0, 0.0])), when, distance - geo.head_radius


def _refine(search: _Search, start: _Candidate, frame: int) -> None:
    """least_squares on the crossing residual at ``frame`` over the REFINED parameters, from ``start``.

    It works on z = (x − start) / SCALES, so its first trust region is one typical size of each
    parameter wherever the valley lies (trf sizes it by |z0|, which would otherwise be arbitrary).
    """
    key = (start.x.tobytes(), frame)
    if key in search.refined:  # the same start refines to the same place
        return
    search.refined.add(key)
    idx = REFINED
    origin, scale = start.x[idx].copy(), SCALES[idx]
    lower, upper = (LOWER[idx] - origin) / scale, (UPPER[idx] - origin) / scale
    seen: dict[bytes, np.ndarray] = {}

    def full(z: np.ndarray) -> np.ndarray:
        x = start.x.copy()
        x[idx] = origin + z * scale
        return np.clip(x, LOWER, UPPER)

    def note(cands: list[_Candidate]) -> None:
        for cand in cands:
            seen[cand.x.tobytes()] = _crossing(cand, search.geo, frame)[0]

    def residual(z: np.ndarray) -> np.ndarray:
        x = full(z)
        if x.tobytes() not in seen:
            note(search.evaluate([x]))
        return seen[x.tobytes()]

    state: dict[str, np.ndarray] = {}

    def jacobian(z: np.ndarray) -> np.ndarray:
        """Finite differences (one batch) at the valley's start; then Broyden's update along each
        accepted step, which costs no evaluation (least_squares asks only at accepted points)."""
        r0 = residual(z)
        if "jac" in state:
            dz, dr = z - state["z"], r0 - state["r"]
            jac = state["jac"]
            if float(dz @ dz) > 0.0:
                jac = jac + np.outer(dr - jac @ dz, dz) / float(dz @ dz)
        else:
            x = full(z)
            steps = np.where(x + STEPS <= UPPER, STEPS, -STEPS)[idx]  # a bound-hugging parameter: backwards
            xs = [x + steps[n] * np.eye(len(x))[k] for n, k in enumerate(idx)]
            cands = search.evaluate(xs)
            note(cands)
            jac = np.stack([(seen[c.x.tobytes()] - r0) / (steps[n] / scale[n]) for n, c in enumerate(cands)], axis=1)
        state.update(z=z.copy(), r=r0.copy(), jac=jac)
        return jac

    note([start])
    z0 = np.clip(np.zeros(len(idx)), lower + 1e-9, upper - 1e-9)
    least_squares(residual, z0, jac=jacobian, bounds=(lower, upper), max_nfev=LS_EVALUATIONS, method="trf")


def _correction(cand: _Candidate, geo: _Geometry) -> tuple[float, float]:
    """The lead and tilt that would turn the head's closest pass onto E (about the shoulder)."""
    lo, hi = geo.window
    _, when, _ = _crossing(cand, geo, (lo + hi) // 2)
    j = int(np.clip(round(when), lo, hi))
    head = cand.head[j]
    v_h, v_e = head - geo.shoulder, geo.e - geo.shoulder
    lead = math.degrees(float(angle_about(v_h, v_e, geo.swing))) + cand.x[0]
    tilt = math.degrees(float(angle_about(v_h, v_e, geo.across))) + cand.x[1]
    return float(np.clip(lead, LOWER[0], UPPER[0])), float(np.clip(tilt, LOWER[1], UPPER[1]))


def _search(search: _Search) -> None:
    """The first batch (the seed and a design), a warm start from the seed's lag, then least_squares in
    the MAX_VALLEYS valleys of the candidates passing closest to E; then fresh starts at the other
    wind-ups (_restart); then a polish from the best candidate (_polish); then the first batch's further
    valleys, each followed by a polish, while the budget lasts. Any step may end the search: a clean hit
    (_GoodEnoughError) or a spent budget (_BudgetSpentError)."""
    geo, params = search.geo, search.params
    designs = [geo.seed_x(params)] + [
        np.array([FIRST_LEAD, tilt, FIRST_REACH, 0.0, params.windup_deviation * share])
        for share in WINDUP_SHARES
        for tilt in FIRST_TILTS
    ]
    designs += [np.array([FIRST_LEAD, tilt, FAR_REACH, 0.0, params.windup_deviation]) for tilt in FIRST_TILTS]
    first = search.evaluate(designs[: min(len(designs), search.budget)])
    if search.budget - search.evaluations >= len(WARM_TILTS):  # the head lags: lead it by its lag
        lead, tilt = _correction(first[0], geo)
        first += search.evaluate(
            [np.array([lead, tilt + dt, FIRST_REACH, 0.0, params.windup_deviation]) for dt in WARM_TILTS]
        )
    ranked = _valleys(first, geo)
    for _, k, j in ranked[:MAX_VALLEYS]:  # the closest MAX_VALLEYS
        if search.budget - search.evaluations >= MIN_VALLEY_BUDGET:
            _refine(search, first[k], j)
    tried = {_windup(params, share) for share in WINDUP_SHARES}
    for windup in dict.fromkeys(_windup(params, share) for share in RESTART_WINDUPS):  # no clean hit yet
        if windup not in tried:  # (a wind-up clipped to its bound would repeat another's batch)
            tried.add(windup)
            _restart(search, windup)
    _polish(search)
    for _, k, j in ranked[MAX_VALLEYS:]:  # what budget is left: the first batch's further valleys
        if search.budget - search.evaluations < MIN_VALLEY_BUDGET:
            break
        _refine(search, first[k], j)
        _polish(search)


def _valleys(cands: list[_Candidate], geo: _Geometry) -> list[tuple[float, int, int]]:
    """(how close the head passes E, index, frame nearest that pass) per candidate, closest first."""
    lo, hi = geo.window
    valleys = []
    for k, cand in enumerate(cands):
        _, when, _ = _crossing(cand, geo, (lo + hi) // 2)
        j = int(np.clip(round(when), lo, hi))
        valleys.append((_crossing(cand, geo, j)[2], k, j))
    return sorted(valleys)


def _windup(params: StrikeParams, share: float) -> float:
    """``share`` of the params' wind-up deviation i (formula 3.1), within the search's bounds."""
    return float(np.clip(params.windup_deviation * share, LOWER[4], UPPER[4]))


def _restart(search: _Search, windup: float) -> None:
    """Start again at wind-up deviation ``windup`` (m): the design's tilts and reaches, the warm start
    from the closest of them, then least_squares in the RESTART_VALLEYS closest valleys.

    Why: the wind-up sets the chain's phase at the blow, so each wind-up has its own valleys; one
    that never lands within the tolerance is not improved by refining it longer.
    """
    geo = search.geo
    designs = [
        np.array([FIRST_LEAD, tilt, reach, 0.0, windup]) for reach in (FIRST_REACH, FAR_REACH) for tilt in FIRST_TILTS
    ]
    if search.budget - search.evaluations < len(designs) + len(WARM_TILTS) + MIN_VALLEY_BUDGET:
        return
    batch = search.evaluate(designs)
    lo, hi = geo.window
    closest = min(batch, key=lambda c: _crossing(c, geo, (lo + hi) // 2)[2])
    lead, tilt = _correction(closest, geo)
    batch += search.evaluate([np.array([lead, tilt + dt, FIRST_REACH, 0.0, windup]) for dt in WARM_TILTS])
    for _, k, j in _valleys(batch, geo)[:RESTART_VALLEYS]:
        if search.budget - search.evaluations < MIN_VALLEY_BUDGET:
            return
        _refine(search, batch[k], j)


def _polish(search: _Search) -> None:
    """Refine from the best candidate: at its frame, then landing a frame earlier or later, then with the
    wind-up (never refined) a little shorter or longer; a round ends at the first start that brings the
    best POLISH_GAIN closer, and another round follows (at most POLISH_ROUNDS), or at none (the end)."""
    lo, hi = search.geo.window
    for _ in range(POLISH_ROUNDS):
        if search.budget - search.evaluations < MIN_VALLEY_BUDGET:
            return
        before, best, frame = search.best_score, search.best, search.best_frame
        starts = [(best, frame)] + [(best, j) for j in (frame - 1, frame + 1) if lo <= j <= hi]
        for share in POLISH_WINDUPS:
            if search.budget - search.evaluations < MIN_VALLEY_BUDGET + 1:
                break
            x = best.x.copy()
            x[4] *= share
            x = np.clip(x, LOWER, UPPER)
            if (x.tobytes(), frame) not in search.refined:  # an earlier round refined it already
                starts.append((search.evaluate([x])[0], frame))
        for cand, j in starts:
            if search.budget - search.evaluations < MIN_VALLEY_BUDGET:
                return
            _refine(search, cand, j)
            if search.best_score < before - POLISH_GAIN:
                break
        else:
            return


def _check_count(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be a whole number in {lo} to {hi}; got {value!r}")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{name} = {value!r} is out of range; allowed range: {lo} to {hi}")
    return int(value)


def _check_aim_args(tolerance: object, max_evaluations: object, ground_z: object) -> tuple[float, int, float]:
    tol = check_number("tolerance", tolerance, 0.001, 1.0)
    budget = _check_count("max_evaluations", max_evaluations, 1, 1000)
    return tol, budget, check_number("ground_z", ground_z, -1e5, 1e5)


def plan_aimed_strike(
    rig: Rig,
    weapon: Weapon,
    target: Target,
    world_matrix: np.ndarray,
    params: StrikeParams | None = None,
    footwork: Footwork | None = None,
    tolerance: float = 0.05,
    *,
    max_evaluations: int = AIM_EVALUATIONS,
    extra_evaluations: int = 0,
    radii: Mapping[str, float] | None = None,
    ground_z: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
) -> Strike:
    """A strike whose simulated head lands within ``tolerance`` (0.001 to 1 m) of the target point.

    Arguments as for ``plan_strike`` (``footwork`` may lunge or step back first); ``max_evaluations``
    (1 to 1000) bounds the candidate strikes simulated, and up to ``extra_evaluations`` (0 to 1000) more
    are spent while no clean hit is found (``_Search.score``'s first tier; the search is deterministic,
    so this is the same as a longer search that stops once past ``max_evaluations`` on a clean hit).
    ``radii`` overrides body capsule radii and ``ground_z`` is the world ground's height; ``progress`` is
    called with (candidates simulated, the most there may be) after each batch. The result carries the
    chain (world) and the blow's measures (module docstring); when no candidate comes within
    ``tolerance`` it is the best-ranked one, with a warning giving its miss. An out-of-reach
    target gives ``plan_strike``'s empty Strike.
    """
    tolerance, budget, ground_z = _check_aim_args(tolerance, max_evaluations, ground_z)
    extra = _check_count("extra_evaluations", extra_evaluations, 0, 1000)
    params = StrikeParams() if params is None else params
    if not isinstance(params, StrikeParams):
        raise ValueError(f"params must be a solvers.params.StrikeParams; got {type(params).__name__}")
    once = None if footwork is None else FootworkOnce(footwork, params)
    seed = plan_strike(rig, weapon, target, world_matrix, params, once)  # validates everything else
    if seed.frame_count == 0:
        return seed
    geo = _Geometry.of(seed, weapon, params.strike_side)
    search = _Search(
        rig, weapon, target, world_matrix, params, once, radii, ground_z, budget + extra, GOOD_SHARE * tolerance,
        budget, tolerance, geo, chain_spec(weapon),
    )  # fmt: skip
    search.progress = progress
    try:
        _search(search)
    except (_BudgetSpentError, _GoodEnoughError):
        pass
    best, frame = search.best, search.best_frame
    final = simulate_strikes([best.strike], target, search.spec, best.strike.frame_count, ground_z, radii)
    aimed = _measured(best.strike, _unbatch(final), search.spec, frame)
    warnings = list(aimed.warnings)
    if aimed.miss_m > tolerance:
        warnings.append(
            f"the aimed head misses the target point by {aimed.miss_m * 100:.1f} cm at frame {frame} "
            f"(tolerance {tolerance * 100:.1f} cm) after {search.evaluations} evaluations: the closest found"
        )
    elif search.best_score > tolerance:  # within the tolerance, but not a clean hit (_Search.score)
        warnings.append(
            f"the aimed head lands within {tolerance * 100:.1f} cm, but none of the {search.evaluations} "
            "candidates tried is also fastest at the blow with a smooth, well-timed wrist: see the quality report"
        )
    return replace(
        aimed, phases=dict(aimed.phases, impact=frame), warnings=warnings, aim_evaluations=search.evaluations
    )


def best_aimed_strike(
    rig: Rig,
    weapon: Weapon,
    target: Target,
    world_matrix: np.ndarray,
    params: StrikeParams | None = None,
    footwork: Footwork | None = None,
    tolerance: float = 0.05,
    progress: Callable[[int, int], None] | None = None,
) -> Strike:
    """:func:`plan_aimed_strike`, searching on up to AIM_RETRY_EVALUATIONS candidates where the first
    AIM_EVALUATIONS find no clean hit (within ``tolerance``, and a blow the quality report passes on its
    timing and jerk: ``_Search.score``). The chain is chaotic, so a float32-rounded
    input (as Blender stores it) can need more candidates than the exact one: 49 for the default fighter
    at 24 fps. One search, so where the first AIM_EVALUATIONS suffice the result is plan_aimed_strike's."""
    return plan_aimed_strike(
        rig,
        weapon,
        target,
        world_matrix,
        params,
        footwork,
        tolerance,
        max_evaluations=AIM_EVALUATIONS,
        extra_evaluations=AIM_RETRY_EVALUATIONS - AIM_EVALUATIONS,
        progress=progress,
    )
