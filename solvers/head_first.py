"""Head-first aimed strikes (issue 14): plan the head's path, derive the handle's tip, correct by Newton.

1. The thesis's strike (``plan_strike``) gives the body: the decision, the footwork, the torso, the timing.
   Its hand path is not used; its striking shoulder, stance and recovery are.
2. ``solvers.head_path`` spins the head from hanging at rest to the target point at the impact and
   inverts the chain into the handle's tip path. The target point E is formula 3.2's height (held to the
   capsule's straight side, :func:`on_target`) on the target's side facing the shoulder; a side swing's is
   turned toward the side the head comes from (``head_path.approach_point``), so its head strikes into the
   target rather than along it.
3. ``plan_strike(tip_path=…)`` puts the tip there with the arm (the wrist held), so the keys are the
   thesis's body with an arm that carries the planned tip (``strike_planner``: the body solved once,
   the arm per candidate).
4. The chain is simulated forward; it lands the head a few centimetres from the plan (the rod is only a
   reading of a chain of links with mass). Newton's method on the planned aim point closes the gap in
   at most ``NEWTON_STEPS`` steps of one candidate each, stopping once the simulated head is within
   ``NEWTON_TOLERANCE`` of the aim. Its Jacobian starts as the identity, the plan's own answer (the
   planned head goes where the aim goes), and Broyden's update learns the chain's from the steps taken.
   Its runs meet the target until ``TARGET_LEAVES`` frames before the impact, and along the target's normal
   the error counts how far the head dips toward it within the impact frame (:func:`dip_before`).
   There is no search and no valley to choose: the result is a continuous function of the inputs but
   where the stop falls one step earlier or later (there it moves the head by less than the tolerance,
   10 µm, which no rounding bit can make more) and where the first candidate's way round crosses a bound
   of ``head_path`` (MIN_TURN, SHORT_TURN), which changes how often the head goes round: every candidate
   of a strike keeps the first's choice, so its corrections are continuous.

The keyed chain is the forward-simulated one; the planned head is the aim, never keys pasted onto it.
This is the Bake operator's planner. It replaced a search over the thesis's hand path (up to 320
candidate strikes through a chain whose head is chaotic in the hand's plan, so a rounding bit could pick
another blow on another CPU, and about 30 tuned constants); docs/design.md has the numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import replace
from typing import TypeVar

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .body import target_segment
from .chain.spec import ChainSpec
from .flail import chain_spec
from .geometry import UP, segment_distance
from .head_path import (
    APPROACH_TURN,
    LOOP_TILT,
    OVER_CLEARANCE,
    HeadPlan,
    Obstacle,
    TipPath,
    approach_point,
    plan_head_path,
    recover,
    spin_basis,
    spin_share,
)
from .params import StrikeParams, Target
from .phases import phase_frames
from .request import StrikeRequest, check_request
from .rig import normalized
from .strike import Strike, strike_planner
from .strike_chain import attach_chains, run_key, simulate_strikes
from .trajectory import SHAPES
from .validation import GROUND_Z, Range, check_number

__all__ = ["HEAD_FIRST_CANDIDATES", "NEWTON_STEPS", "AimNewton", "plan_head_first_strike", "plan_head_first_strikes"]

NEWTON_STEPS = 5  # Newton steps on the aim point, each one chain run (bench grid: 12 of 72 heads over 2 cm off
#   after 5 steps, 12 after 4 and 14 after 6: the far-off ones are close targets whose free flight is chaotic)
STRIKE_DEPTH = 0.001  # m: the head is aimed this far into the target, so the blow touches it at the impact
#   frame: aimed at the touch itself, a head 10 µm short of the aim (NEWTON_TOLERANCE) touched a frame late
NEWTON_TOLERANCE = 1e-5  # m: a simulated head this close to the aim needs no more steps (bench grid: 62 of
#   72 heads get there within the steps, the median after three; each step saved is a candidate, ~8 ms)
MAX_STEP = 0.1  # m: the most one Newton step moves the aim point (a trust region for a poor Jacobian)
JACOBIAN_RCOND = 1e-3  # singular values below this share of the largest are ignored: a direction the head
#   cannot be moved in (pressed on the ground, say) is left alone rather than pushed without end
SECANT_MIN_STEP = 0.002  # m: Broyden's update is skipped after a shorter step (a secant that short measures
#   the chain's rounding, not its slope: from 0.1 mm off, such updates threw the aim 5 mm away)
TOLERANCE = Range(0.001, 1.0, "m")  # the miss beyond which the strike warns
HEAD_FIRST_CANDIDATES = 1 + NEWTON_STEPS  # candidate strikes one aimed strike simulates
CROWD_CHUNK = 64  # fighters planned side by side at most: a chain run's fixed cost is shared well before
#   that, while each fighter planned alongside holds its body, seed and candidate (about 0.8 MB) meanwhile
TARGET_LEAVES = 2  # frames before the impact that Newton's runs take the target out: the last frame's approach is
#   the dip's (dip_before), and the one before it keeps the sinking target away from the arriving head
DIP_SAMPLES = 33  # points along the impact frame's head path searched for its nearest approach to the target


def elbow_sides(spun: np.ndarray, share: np.ndarray) -> np.ndarray:
    """The way the striking elbow points at each frame (F, 3), world: ``spun`` (3,), against the spin's
    axis, where the spin holds the arm (``share`` (F,) 1); where it does not (the guard while the head hangs,
    the recovery), the same way with its upward part taken out. Why: a close, low target turns the
    overhead into a reverse level swing whose axis points down, and an elbow pointed up from the first
    frame held the waiting guard arm over the head (shoulder_cone 170-178° on close step backs). An elbow
    already pointing down is the same at every frame."""
    guard = np.array(spun, dtype=float)
    guard[2] = min(guard[2], 0.0)
    if float(np.linalg.norm(guard)) < 1e-6:  # the spin's axis straight down: no sideways part to keep
        guard = -UP
    return normalized(guard + np.asarray(share, float)[:, None] * (np.asarray(spun, float) - guard))


def capsule_gap(points: np.ndarray, segment: tuple[np.ndarray, np.ndarray, float], radius: float) -> np.ndarray:
    """Gap (...) from spheres of ``radius`` centred at ``points`` (..., 3) to the capsule ``segment``
    (``body.target_segment``'s a, b, r): negative inside it."""
    a, b, r = segment
    return segment_distance(points, a, b) - r - radius


def dip_before(
    start: np.ndarray, end: np.ndarray, dt: float, segment: tuple[np.ndarray, np.ndarray, float], radius: float
) -> float:
    """How much nearer the target capsule the head comes during a frame than at its end (m, <= 0), on the
    cubic through its position and velocity at the frame's ``start`` and ``end`` ((2, 3) each: position,
    velocity; ``dt`` s apart).

    Why: a head that comes down a target's side grazes it, and its free flight dips into the target a few
    milliseconds before the frame it reaches the aim at; met by the target, it touches there and is pushed
    along the surface, centimetres from E. The cubic matches the chain's own substeps within 0.1 mm."""
    path = CubicHermiteSpline([0.0, dt], np.stack([start[0], end[0]]), np.stack([start[1], end[1]]))
    times = np.linspace(0.0, dt, DIP_SAMPLES)
    gaps = capsule_gap(path(times), segment, radius)
    i = int(np.argmin(gaps))
    # finer samples about the nearest; the least of them, or inside them the parabola through the nearest
    # three: within 0.1 µm of the true least, and continuous in the path to that. At the frame's end (a head
    # entering the target) the least is the end itself, and the dip exactly 0
    times = np.linspace(times[max(i - 1, 0)], times[min(i + 1, DIP_SAMPLES - 1)], DIP_SAMPLES)
    fine = capsule_gap(path(times), segment, radius)
    j = int(np.argmin(fine))
    least = float(fine[j])
    if 0 < j < DIP_SAMPLES - 1:
        low, mid, high = fine[j - 1 : j + 2]
        curve = low - 2.0 * mid + high
        if curve > 0.0:
            least = min(least, float(mid - (high - low) ** 2 / (8.0 * curve)))
    return min(least, float(gaps[-1])) - float(gaps[-1])


def on_target(point: np.ndarray, target: Target) -> np.ndarray:
    """``point`` (3,) put on the capsule's straight side: its height held between the side's foot and top, at
    the capsule's radius from the axis, the way it lies from it. Why: formula 3.2 puts E at any height, and
    at a head's height it stood 3.5 cm off the cap (the head aimed at it 3.1 cm from the target), touching it
    a frame late or not at all; and a radius over the half height is cut to it (body.target_segment)."""
    a, b, r = target_segment(target)
    point = np.asarray(point, float)
    out = point - a
    out[2] = 0.0
    return np.array([a[0], a[1], min(max(point[2], a[2]), b[2])]) + r * out / max(float(np.linalg.norm(out)), 1e-9)


def head_centre_aim(aim_point: np.ndarray, target: Target, head_radius: float) -> np.ndarray:
    """Where the head's centre goes so that its surface touches E: one head radius out of the target,
    level (E is on the capsule's straight side: :func:`on_target`)."""
    out = np.asarray(aim_point, float) - np.asarray(target.position, float)
    out[2] = 0.0
    return np.asarray(aim_point, float) + head_radius * out / max(float(np.linalg.norm(out)), 1e-9)


class _Spin:
    """The head plan for a seed strike: its shoulder, the head hanging under the stance's tip, the body's
    axis, and the tip path for an aim point."""

    def __init__(self, seed: Strike, params: StrikeParams, spec: ChainSpec, target: Target) -> None:
        srig, side = seed.frame.rig, params.strike_side
        self.seed, self.params, self.spec = seed, params, spec
        self.target_axis = np.asarray(target.position, float)  # the target capsule's axis (vertical)
        self.touch_radius = target.radius + spec.head_radius  # the head's centre touches it this far out
        top = self.target_axis[2] + 2.0 * target.half_height + spec.head_radius + OVER_CLEARANCE
        self.obstacle = Obstacle(self.target_axis, self.touch_radius, top)
        self.shoulder = seed.frame.to_world(seed.pose.heads[:, srig.index(f"upperarm_{side}")])
        self.hanging = seed.handle_tip[0] - np.array([0.0, 0.0, spec.chain_length])
        self.body_axis = seed.frame.to_world(np.array([*seed.plan.centre, 0.0]))
        # a wind-up lengthened for the feet (issue 16) spins the head only over the thesis's own wind-up
        # and strike, so the blow is as fast as without steps
        self.spin_start = seed.phases["impact"] - phase_frames(params).impact
        # a lunge's body travels during the spin (its last step lands at the blow): the spin's centre follows
        # the shoulder to the spin's start first (head_path._spin_centre); a step back or a turn has stepped
        # by then, and one ease over the whole wind-up kept its arm and chain smoother (docs/design.md)
        self.centre_via = self.spin_start if seed.plan.decision == "lunge" else 0
        self.first: HeadPlan | None = None  # the first candidate's plan, whose rounds and spin start the others keep

    def basis(self, aim: np.ndarray) -> np.ndarray:
        """The spin's basis (3, 3) for a head aimed at ``aim`` (head_path.spin_basis)."""
        params = self.params
        return spin_basis(
            self.shoulder[self.seed.phases["impact"]],
            aim,
            params.strike_side,
            math.radians(SHAPES[params.strike_type].tilt),
            LOOP_TILT[params.strike_type],
            self.body_axis,
            self.target_axis,
            self.touch_radius,
        )

    def tip_path(self, aim: np.ndarray) -> TipPath:
        """The tip that carries the head to ``aim`` at the impact, then back to the stance."""
        seed, params, spec = self.seed, self.params, self.spec
        impact, follow_end = seed.phases["impact"], seed.phases["follow_end"]
        basis = self.basis(aim)
        plan = plan_head_path(
            self.shoulder,
            self.hanging,
            aim,
            basis,
            seed.fps,
            impact,
            follow_end,
            spec.chain_length,
            np.asarray(spec.gravity, float),
            spec.damping,
            self.obstacle,
            math.radians(SHAPES[params.strike_type].follow_turn),
            spin_start=self.spin_start,
            centre_via=self.centre_via,
            first=self.first,
            may_shorten=seed.plan.decision != "lunge",  # head_path.SHORT_TURN says why
        )
        if self.first is None:
            self.first = plan
        tip = recover(plan.tip, seed.handle_tip[-1], self.shoulder, basis, follow_end)
        # under the spin the elbow points against its axis (down, for a level swing): the thesis's per-blow
        # poles were made for its hand paths, and under a spin they flipped the overhead's arm
        share = spin_share(len(tip), plan.spin_start, impact, follow_end)
        return TipPath(tip=tip, elbow_side=elbow_sides(-basis[:, 2], share))


def plan_head_first_strike(
    request: StrikeRequest,
    tolerance: float = 0.05,
    *,
    radii: Mapping[str, float] | None = None,
    ground_z: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
) -> Strike:
    """The strike of ``request`` planned head first, its simulated head landing on the target point
    (module docstring).

    The request's ``footwork`` solves the steps of a lunge or step back (``solvers.footwork.strike_footwork``;
    None: the feet stay put); ``radii`` overrides body capsule radii (``solvers.body.body_parts``); ``ground_z``
    (−1e5 to 1e5 m) is the world ground's height. ``tolerance`` (0.001 to 1 m) only decides whether a
    miss is reported in ``warnings``; ``progress`` hears (candidates simulated, HEAD_FIRST_CANDIDATES)
    after each chain run. The impact frame is the thesis's (``phases['impact']``). An out-of-reach target gives
    ``plan_strike``'s empty Strike.
    """
    (strike,) = plan_head_first_strikes([request], tolerance, radii=radii, ground_z=ground_z, progress=progress)
    return strike


def plan_head_first_strikes(
    requests: Sequence[StrikeRequest],
    tolerance: float = 0.05,
    *,
    radii: Mapping[str, float] | None = None,
    ground_z: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
) -> list[Strike]:
    """:func:`plan_head_first_strike` for many requests (a crowd, or variants of one fighter's blow), each
    strike bit for bit the one it would be alone. Their Newton steps run side by side, and each round's
    candidates share one batched chain run per group that can share it (``strike_chain.run_key``: the same
    frame rate, impact frame, weapon and capsule sizes), so the chain's per-run cost is paid per group, not
    per fighter. ``progress`` hears (candidates simulated, HEAD_FIRST_CANDIDATES × len(requests)), the
    latter the most there can be: a head on the aim early, or a target out of reach, simulates fewer.
    """
    requests = [check_request(r) for r in requests]
    tolerance = check_number("tolerance", tolerance, TOLERANCE)
    ground_z = check_number("ground_z", ground_z, GROUND_Z)
    total = HEAD_FIRST_CANDIDATES * len(requests)
    done = 0

    def simulated(count: int) -> None:
        nonlocal done
        done += count
        if progress is not None:
            progress(done, total)

    out: list[Strike] = []
    for first in range(0, len(requests), CROWD_CHUNK):
        out += _plan_together(requests[first : first + CROWD_CHUNK], tolerance, radii, ground_z, simulated)
    return out


def _plan_together(
    requests: list[StrikeRequest],
    tolerance: float,
    radii: Mapping[str, float] | None,
    ground_z: float,
    simulated: Callable[[int], None],
) -> list[Strike]:
    """:func:`plan_head_first_strikes` on one chunk of its requests; ``simulated`` hears each run's count."""
    aims = [_Aim(request, radii) for request in requests]
    active = [a for a in aims if a.candidate is not None]
    while active:
        for group in _groups(active, lambda a: a.batch_key).values():
            errors = _newton_errors(group, radii, ground_z)
            simulated(len(group))
            for aim, error in zip(group, errors, strict=True):
                aim.take(error)
        active = [a for a in active if a.candidate is not None]
    out: list[Strike | None] = [a.empty for a in aims]  # an out-of-reach target's empty strike as it is
    struck = [k for k, a in enumerate(aims) if a.empty is None]
    for group in _groups(struck, lambda k: aims[k].spec).values():
        finals = attach_chains(
            [replace(aims[k].best, aim_point=aims[k].e_point) for k in group],  # the miss is from the aimed-at E
            aims[group[0]].spec,
            [aims[k].request.target for k in group],
            [aims[k].impact for k in group],
            radii,
            ground_z,
        )
        simulated(len(group))  # the final runs, with the target (the last step's candidate, or the one on the aim)
        for k, aimed in zip(group, finals, strict=True):
            out[k] = aims[k].finished(aimed, tolerance)
    return out


T = TypeVar("T")


def _groups(items: list[T], key: Callable[[T], Hashable]) -> dict[Hashable, list[T]]:
    """``items`` by ``key``, each group in the items' order (so a batch's order never depends on hashing)."""
    groups: dict[Hashable, list[T]] = {}
    for item in items:
        groups.setdefault(key(item), []).append(item)
    return groups


def _newton_errors(aims: list[_Aim], radii: Mapping[str, float] | None, ground_z: float) -> list[np.ndarray]:
    """The simulated heads' errors at the impact for each aim's candidate, in one chain run."""
    first = aims[0]
    impact = first.impact
    # the target meets the chain until TARGET_LEAVES frames before the impact, then leaves: a brush with
    # it on an earlier round is the chain's own motion, which the aim must know (it threw knee-height
    # heads 2-4 cm off E), while Newton aims the blow's free flight (the target would pin the head, and
    # the Jacobian with it); the final run meets the target throughout. The impact frame's motion needs
    # the anchor one frame on, not that frame's simulation.
    motion = simulate_strikes(
        [a.candidate for a in aims],
        [a.request.target for a in aims],
        first.spec,
        impact + 2,
        ground_z,
        radii,
        output_frames=impact + 1,
        target_until=max(impact - TARGET_LEAVES, 0),
    )
    head = motion.head_index
    states = np.stack([motion.positions[:, :, head], motion.velocities[:, :, head]], axis=2)  # (C, F, 2, 3)
    return [aim.error_of(state) for aim, state in zip(aims, states, strict=True)]


class AimNewton:
    """Newton's method on a 3-D aim offset, stepped by the errors its offsets give (module docstring, 4).

    ``offset`` is the one to try; :meth:`take` hears its error and moves it on. The Jacobian starts as the
    identity, the plan's own answer, not finite differences: probes 1 cm apart measured the chaos of a close
    target's free flight as much as its slope (bench grid: 13 heads over 2 cm off, 15 moving over 3 mm per
    mm of target, against 12 and 9 from the identity), and cost three more candidates.
    """

    def __init__(self) -> None:
        self.offset = np.zeros(3)
        self.jacobian = np.eye(3)
        self.steps = 0  # offsets moved on so far (at most NEWTON_STEPS)
        self._step: np.ndarray | None = None
        self._previous: np.ndarray | None = None

    def take(self, error: np.ndarray) -> bool:
        """Move ``offset`` on from its ``error`` (3,). Returns whether the new offset needs its own error
        too; False: on the aim (``offset`` unchanged) or the last step's offset, which is final."""
        if self._step is not None and float(np.linalg.norm(self._step)) >= SECANT_MIN_STEP:
            # Broyden's update: the Jacobian corrected along the step just taken (a secant), the rest kept,
            # so the chain's own response is learnt where the steps go, without probing it
            step = self._step
            self.jacobian = self.jacobian + np.outer(error - self._previous - self.jacobian @ step, step) / float(
                step @ step
            )
        if float(np.linalg.norm(error)) <= NEWTON_TOLERANCE:  # this offset's free flight is on the aim
            return False
        step = -np.linalg.lstsq(self.jacobian, error, rcond=JACOBIAN_RCOND)[0]
        self._step = step * min(1.0, MAX_STEP / max(float(np.linalg.norm(step)), 1e-12))
        self.offset, self._previous = self.offset + self._step, error
        self.steps += 1
        # the last step's offset is final, simulated with the target: its free flight's error would only
        # correct a Jacobian that no later step uses
        return self.steps < NEWTON_STEPS


class _Aim:
    """One strike's aim, stepped from outside so that many strikes' candidates share each chain run:
    ``candidate`` is the strike whose simulated head it needs next (None: done), ``take`` hears that
    head's error, ``best`` is the final candidate; ``empty`` is the empty strike of a target out of reach."""

    def __init__(self, request: StrikeRequest, radii: Mapping[str, float] | None) -> None:
        self.request = request
        weapon, target, params = request.weapon, request.target, request.params
        self.strike_for = strike_planner(request)
        seed = self.strike_for(None)  # the body is solved once, for the seed and every candidate
        self.candidate: Strike | None = None
        self.best: Strike | None = None
        self.runs = 0
        self.empty = seed if seed.frame_count == 0 else None
        if self.empty is not None:
            return
        self.spec = spec = chain_spec(weapon)
        self.impact, self.fps = seed.phases["impact"], seed.fps
        self.spin = spin = _Spin(seed, params, spec, target)
        # E on the side the head comes from (head_path.APPROACH_TURN): the travel is the plan's at E facing
        # the shoulder, known before any chain run, so every candidate aims at the same point
        e_facing = on_target(seed.aim_point, target)
        facing = head_centre_aim(e_facing, target, spec.head_radius)
        travel = spin.basis(facing)[:, 1]
        self.e_point = approach_point(e_facing, spin.target_axis, travel, APPROACH_TURN[params.strike_type])
        self.aim = head_centre_aim(self.e_point, target, spec.head_radius - STRIKE_DEPTH)
        self.normal = normalized(head_centre_aim(self.e_point, target, 1.0) - self.e_point)  # level at E
        self.segment = target_segment(target)
        self.batch_key = (self.impact, self.spec, *run_key(seed, target, radii))
        self.newton = AimNewton()
        self.best = self.candidate = self._planned(self.newton.offset)

    def _planned(self, offset: np.ndarray) -> Strike:
        """The strike whose planned head goes to aim + offset."""
        return self.strike_for(self.spin.tip_path(self.aim + offset))

    def error_of(self, state: np.ndarray) -> np.ndarray:
        """The simulated head's error at the impact from its positions and velocities ``state`` (F, 2, 3):
        along the target's normal it counts the head's dip toward the target before the frame (dip_before
        says why), so the free flight's nearest point in the frame goes to the aim's depth."""
        impact = self.impact
        dip = dip_before(state[impact - 1], state[impact], 1.0 / self.fps, self.segment, self.spec.head_radius)
        return state[impact, 0] - self.aim + dip * self.normal

    def take(self, error: np.ndarray) -> None:
        """The candidate's ``error``: plan the next candidate, or stop (``candidate`` None)."""
        self.runs += 1
        steps = self.newton.steps
        more = self.newton.take(error)
        if self.newton.steps > steps:  # the offset moved on: its strike is the best so far
            self.best = self._planned(self.newton.offset)
        self.candidate = self.best if more else None
        if not more:  # what only the steps needed (the body's solver, the spin): a crowd of a thousand
            self.strike_for = self.spin = None  # holds only its final candidates while their chains run

    def finished(self, aimed: Strike, tolerance: float) -> Strike:
        """The final strike ``aimed`` (``best`` with its chain, its miss measured from the E the head was
        aimed at) with a warning past ``tolerance``, and its chain runs counted (the final one too)."""
        warnings = list(aimed.warnings)
        if aimed.miss_m > tolerance:
            warnings.append(
                f"the head-first strike misses the target point by {aimed.miss_m * 100:.1f} cm at frame "
                f"{self.impact} (tolerance {tolerance * 100:.1f} cm): the chain does not follow the planned "
                "head closely enough here"
            )
        return replace(aimed, warnings=warnings, aim_evaluations=self.runs + 1)
