"""The flail's chain on a strike: simulate it from the handle's tip and measure the blow.

The handle is rigid in the fist, so it follows the weapon socket kinematically and the chain's anchor
is ``strike.handle_tip`` (world). The chain is simulated in world space: gravity along −Z, the ground
plane ``z = ground_z`` (0: Blender's world ground), the wielder's own capsules from its animated pose
(``solvers.body``) and the target's capsule, flagged so the head's touching it is reported. It starts
hanging at rest from the stance's handle tip and settles ``SETTLE_FRAMES`` frames before the clip.
Time step, joint friction and the miss: :mod:`solvers.flail`.

Definitions
-----------
- **Target point** E (``Strike.aim_point``): formula 3.2's height (``h·k/2`` above the capsule's centre)
  on the target capsule's side facing the striking shoulder at the impact; the head-first planner holds
  its height to the capsule's straight side (``solvers.head_first.on_target``) and turns a side swing's
  toward the side the head comes from (``solvers.head_path.approach_point``).
- **Miss** (``Strike.miss_m``): the distance from the head's *surface* to E at the impact frame,
  ``max(0, |head centre − E| − head_radius)``; 0 when the head touches E.
- **Impact frame** (``Strike.impact_frame``): the frame :func:`attach_chain` is given, by default the
  strike's own (``solvers.strike.impact_index``: the thesis's ``phases['impact']`` until a chain is
  attached). ``head_speed`` is the head's speed there; ``contact_point`` and ``contact_frame`` the head's
  first touch of the target capsule in the strike and follow-through.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from .body import body_capsules, body_parts, join_capsules, target_capsule, target_segment
from .chain.simulate import simulate_chain
from .chain.spec import Capsules, ChainMotion, ChainSpec
from .flail import SETTLE_FRAMES, chain_spec, chain_substeps, head_miss
from .params import Target, Weapon
from .quality.chain import chain_length_error
from .strike import Strike, impact_index
from .validation import GROUND_Z, check_number

__all__ = ["attach_chain", "attach_chains", "run_key", "simulate_strikes", "strike_capsules"]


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
    target: Target | Sequence[Target | None] | None,
    spec: ChainSpec,
    frames: int,
    ground_z: float,
    radii: Mapping[str, float] | None,
    output_frames: int | None = None,
    target_until: int | None = None,
) -> ChainMotion:
    """One batched chain run over the first ``frames`` frames of ``strikes`` (all with the same timing and
    capsule radii: :func:`run_key`); ``target`` is one for all or one per strike, None leaves the target's
    capsule out, and ``target_until`` (None: never) takes it out from that frame on
    (``body.target_capsule``'s until). ``output_frames`` (None: ``frames``) simulates only that many: the
    later frames only shape the handle's motion up to them (``simulate_chain``'s frames)."""
    bodies = [strike_capsules(s, None, frames, radii) for s in strikes]
    return _simulate(strikes, bodies, target, spec, frames, ground_z, output_frames, target_until)


def run_key(strike: Strike, target: Target | None, radii: Mapping[str, float] | None) -> tuple:
    """What strikes must share to be simulated in one batched run (the chain batches characters, not
    clocks or capsule sizes): the frame rate and the capsules' radii and target flags."""
    body = body_parts(strike.frame.rig, radii)
    sizes = tuple(part.radius for part in body)
    return float(strike.fps), sizes, None if target is None else target_segment(target)[2]


def _simulate(
    strikes: list[Strike],
    bodies: list[Capsules],
    target: Target | Sequence[Target | None] | None,
    spec: ChainSpec,
    frames: int,
    ground_z: float,
    output_frames: int | None = None,
    target_until: int | None = None,
) -> ChainMotion:
    """:func:`simulate_strikes` on the wielders' capsules ``bodies`` (world, one per strike, ``frames`` long)."""
    anchor = np.stack([s.handle_tip[:frames] for s in strikes])
    targets = [target] * len(strikes) if target is None or isinstance(target, Target) else list(target)
    if len(targets) != len(strikes):
        raise ValueError(f"target: one for all strikes or one per strike ({len(strikes)}); got {len(targets)}")
    bodies = [
        b if t is None else join_capsules(b, target_capsule(t, frames, target_until))
        for b, t in zip(bodies, targets, strict=True)
    ]
    if any(
        not np.array_equal(c.radius, bodies[0].radius) or not np.array_equal(c.is_target, bodies[0].is_target)
        for c in bodies
    ):
        raise ValueError("strikes simulated in one run need the same capsule radii (run_key): run them apart")
    if any(s.fps != strikes[0].fps for s in strikes):
        raise ValueError("strikes simulated in one run need the same frame rate (run_key): run them apart")
    capsules = Capsules(
        a=np.stack([c.a for c in bodies]),
        b=np.stack([c.b for c in bodies]),
        radius=bodies[0].radius,
        is_target=bodies[0].is_target,
    )
    return simulate_chain(
        anchor,
        spec,
        strikes[0].fps,
        substeps=chain_substeps(strikes[0].fps),
        capsules=capsules,
        ground_z=ground_z,
        settle_frames=SETTLE_FRAMES,
        frames=output_frames,
    )


def _check_strike(strike: object) -> Strike:
    if not isinstance(strike, Strike):
        raise ValueError(f"strike must be a solvers.strike.Strike; got {type(strike).__name__}")
    if strike.frame_count and (strike.pose is None or strike.frame is None or strike.aim_point is None):
        raise ValueError("strike must come from plan_strike (it needs its pose, solve frame and aim point)")
    return strike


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

    ``impact_frame`` (0 to frame_count − 1) defaults to ``impact_index(strike)`` (``phases['impact']``
    unless a chain was attached before); ``radii`` overrides body capsule radii
    (``solvers.body.body_parts``); ``ground_z`` (−1e5 to 1e5 m) is the world ground's height.
    A strike with no frames (out of reach) comes back unchanged.
    """
    strike = _check_strike(strike)
    spec = chain_spec(weapon)
    if not isinstance(target, Target):
        raise ValueError(f"target must be a solvers.params.Target; got {type(target).__name__}")
    ground_z = check_number("ground_z", ground_z, GROUND_Z)
    if strike.frame_count == 0:
        return strike
    frames = strike.frame_count
    impact = impact_index(strike) if impact_frame is None else impact_frame
    if isinstance(impact, bool) or not isinstance(impact, int | np.integer) or not 0 <= impact < frames:
        raise ValueError(f"impact_frame must be a whole number in 0 to {frames - 1}; got {impact_frame!r}")
    (aimed,) = attach_chains([strike], spec, [target], [int(impact)], radii, ground_z)
    return aimed


def attach_chains(
    strikes: Sequence[Strike],
    spec: ChainSpec,
    targets: Sequence[Target],
    impact_frames: Sequence[int],
    radii: Mapping[str, float] | None,
    ground_z: float,
) -> list[Strike]:
    """:func:`attach_chain` for many strikes, each with frames and an impact frame in them, all their chains
    in one batched run per group of the same length and :func:`run_key`: each comes out as it would alone,
    bit for bit."""
    for strike, impact in zip(strikes, impact_frames, strict=True):
        strike = _check_strike(strike)
        if strike.frame_count == 0 or not 0 <= int(impact) < strike.frame_count:
            raise ValueError(f"attach_chains needs strikes with frames and impact frames in them; got {impact!r}")
    groups: dict[tuple, list[int]] = {}
    for k, (strike, target) in enumerate(zip(strikes, targets, strict=True)):
        groups.setdefault((strike.frame_count, *run_key(strike, target, radii)), []).append(k)
    out: list[Strike | None] = [None] * len(strikes)
    for members in groups.values():
        batch = [strikes[k] for k in members]
        frames = batch[0].frame_count
        bodies = [strike_capsules(s, None, frames, radii) for s in batch]
        motion = _simulate(batch, bodies, [targets[k] for k in members], spec, frames, ground_z)
        for c, k in enumerate(members):
            out[k] = _measured(strikes[k], _unbatch(motion, c), bodies[c], spec, int(impact_frames[k]))
    return out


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


def _measured(strike: Strike, motion: ChainMotion, body: Capsules, spec: ChainSpec, impact: int) -> Strike:
    """``strike`` with the chain fields filled from ``motion`` (unbatched, all frames) and ``body``, the
    wielder's capsules it was simulated against."""
    head = motion.positions[:, motion.head_index]
    window = slice(strike.phases["strike_start"], strike.phases["follow_end"] + 1)
    touched = np.nonzero(motion.contact[window])[0]
    contact_frame = int(touched[0] + window.start) if touched.size else None
    err = chain_length_error(motion.positions, spec)
    return replace(
        strike,
        chain=motion,
        body_capsules=body,
        impact_frame=impact,
        head_speed=float(motion.head_speed[impact]),
        miss_m=float(head_miss(head[impact], strike.aim_point, spec.head_radius)),
        contact_point=None if contact_frame is None else motion.contact_point[contact_frame].copy(),
        contact_frame=contact_frame,
        chain_stretch_max=float(max(err["max_per_link"], err["max_total"])),
    )
