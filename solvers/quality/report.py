"""The motion-quality report: every naturalness metric of a strike, with its threshold, in one table.

The thesis judged naturalness by eye (chapter 5). This module turns "does it look right" into numbers
a test can assert and a person can scan: joint angles against anatomical limits, feet that slide or
dig in, balance, the flail inside its wielder, jerky paths, the speeds and their timing, the chain's
length and the miss. Each metric is one number (the worst over the clip), compared with a threshold
documented next to its constant; the worst metric is the one closest to (or furthest past) its limit.

It runs on a :class:`MotionSample`: per-frame world heads, tails and orientations of the rig's bones
plus the chain's particles. A solved :class:`~solvers.strike.Strike` gives one
(:func:`sample_from_strike`) and so does an action read back from Blender (``flail_addon.readback``),
so the same metrics judge the solver's arrays and what Blender actually plays. Metrics are computed in
the solve frame (ground z = 0, rest forward −Y): a Strike's own, or for a read-back one rebuilt from the
armature's world matrix and rest pose.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..body import body_capsules
from ..chain.spec import Capsules, ChainSpec
from ..flail import chain_spec, head_miss
from ..frame import SolveFrame, decompose_world_matrix
from ..geometry import SIDES, segment_distance
from ..params import Weapon
from ..rig import Pose, Rig
from ..strike import Strike, impact_index
from ..validation import FPS, check_number
from .chain import LENGTH_ERROR_MAX, SUSPICIOUS_HEAD_SPEED, chain_length_error, head_body_penetration
from .feet import (
    ANKLE_FLEX_RANGE,
    ANKLE_OFF_AXIS_LIMIT,
    COM_STANCE_LIMIT,
    COM_STEP_LIMIT,
    CONTACT_HEIGHT,
    KNEE_OFF_AXIS_LIMIT,
    PENETRATION_LIMIT,
    SLIDE_LIMIT,
    ankle_angles,
    com_outside_support,
    foot_points,
    foot_slide,
    sole_positions,
)
from .kinematics import HAND_PEAK_WINDOW, HEAD_PEAK_WINDOW, JERK_LIMIT, arrival_speed, jerk_series, path_speed
from .pose import (
    ELBOW_RANGE,
    KNEE_RANGE,
    SHOULDER_CONE,
    bone_length_error,
    bone_turns,
    elbow_angles,
    joint_offset_error,
    knee_angles,
    shoulder_cone,
    spine_twist,
)

__all__ = [
    "BODY_PENETRATION_LIMIT",
    "BONE_STRETCH_LIMIT",
    "BONE_TURN_RATE_LIMIT",
    "BONE_TURN_STEP_LIMIT",
    "ELBOW_OFF_AXIS_LIMIT",
    "FLEXION_TOLERANCE",
    "HAND_SPEED_LIMIT",
    "HEAD_JERK_LIMIT",
    "HYPEREXTENSION_LIMIT",
    "IMPACT_SPEED_MIN",
    "METRICS",
    "MIN_BLOW_SPEED",
    "MISS_LIMIT",
    "PELVIS_JERK_LIMIT",
    "SPINE_TWIST_LIMIT",
    "Metric",
    "MetricSpec",
    "MotionSample",
    "MotionSeries",
    "QualityReport",
    "chain_from_link_centres",
    "chain_spec_for",
    "motion_report",
    "motion_series",
    "report_from_series",
    "sample_from_armature",
    "sample_from_strike",
    "strike_report",
]

# Thresholds this module adds (the others come from quality.pose, .feet and .chain), each with why.
HYPEREXTENSION_LIMIT = 1.0  # deg an elbow or knee may bend backwards past straight: the anatomical stop is 0;
#   1° covers Blender's float32 keys and is far below the 5–15° that reads as a broken joint
FLEXION_TOLERANCE = 0.01  # deg past the 150° flexion limit: the IK clamps at the limit exactly, this is rounding
#   (float64 lands 1e-13 past it, Blender's float32 keys 1e-5)
ELBOW_OFF_AXIS_LIMIT = KNEE_OFF_AXIS_LIMIT  # deg (5): an elbow leaning off its hinge plane reads as dislocated
SPINE_TWIST_LIMIT = 90.0  # deg of the chest against the feet: the thoracolumbar spine turns about ±45° and
#   the pelvis about ±45° on planted hips; StrikeParams.twist_limit (default 70) stays inside it
BONE_STRETCH_LIMIT = 1e-3  # relative: 1 mm per metre of bone is invisible; FK is exact, float32 keys ~1e-6
PELVIS_JERK_LIMIT = 2.0e3  # m/s³ peak: the pelvis carries the body's mass, so it moves far more smoothly than the
#   hand (JERK_LIMIT 1e4); at 30 fps 2e3 is an acceleration change of 67 m/s² (~7 g) within one frame, where a
#   lunging trunk gains about 1 g over a tenth of a second: above it the whole body visibly jolts
HEAD_JERK_LIMIT = 2.0e3  # m/s³ peak: the skull rides on the trunk and the neck damps it, so the trunk's limit
HAND_SPEED_LIMIT = 15.0  # m/s: the fastest human hands (a boxer's straight, a tennis serve) reach 10–14 m/s
BODY_PENETRATION_LIMIT = 0.01  # m the flail may sink into its wielder's body capsules (solvers.body, the ones
#   the chain collides with): 1 cm is the capsules' own fit to the body mesh, so deeper shows through it
MISS_LIMIT = 0.05  # m from the head's surface to the aimed point E at the impact (solvers.strike_chain's
#   definition and the aim's default tolerance): the head's own radius again, closer reads as the blow
#   landing where it was aimed
IMPACT_SPEED_MIN = 8.0  # m/s the flail head must at least be moving at the impact: a boxer's straight lands at
#   about 8-10 m/s with a glove's mass behind it; a 1.5 kg head slower than a punch is a touch, not a blow
MIN_BLOW_SPEED = 0.5  # m/s: a hand or head never faster than a slow walk strikes no blow whose peak could be timed
BONE_TURN_RATE_LIMIT = 2300.0  # deg/s a bone may turn against its parent (the root: the world), frame to frame.
#   The fastest joint motions measured in people are in overhand throwing: Fleisig, Andrews, Dillman and
#   Escamilla (1995), "Kinetics of baseball pitching with implications about injury mechanisms", Am. J. Sports
#   Med. 23(2):233–239, report elbow extension peaking near 2,300°/s and shoulder internal rotation near
#   7,000°/s. Both whip a 0.145 kg ball; the 7,000 is the humerus spinning about its own long axis, with
#   almost no load, for a few milliseconds (less than one 30 fps frame). A 1.5 kg head on a chain pulls the
#   fist with hundreds of newtons at speed, so a flail arm is no faster than a pitcher's elbow: 2,300°/s,
#   measured as the whole turn of the joint between two keys (all three axes), is the ceiling
BONE_TURN_STEP_LIMIT = 90.0  # deg a bone may turn between two keys at any fps: Blender interpolates the keys'
#   rotations along the shorter arc, so a turn near 180° may play either way round, and past 90° the in-between
#   pose no longer looks like the motion asked for (at 30 fps the rate limit binds first: 2,300°/s is 77°)


@dataclass(frozen=True)
class MetricSpec:
    """One row of the table: what is measured, in which unit, and the limit it must not exceed (or, with
    ``at_least``, must reach)."""

    name: str
    unit: str
    threshold: float
    description: str
    at_least: bool = False


METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("elbow_hyperextension", "deg", HYPEREXTENSION_LIMIT, "an elbow bent backwards past straight"),
    MetricSpec("elbow_flexion", "deg", ELBOW_RANGE[1] + FLEXION_TOLERANCE, "the most an elbow folds"),
    MetricSpec("elbow_off_axis", "deg", ELBOW_OFF_AXIS_LIMIT, "an elbow leaning off its hinge plane"),
    MetricSpec("knee_hyperextension", "deg", HYPEREXTENSION_LIMIT, "a knee bent backwards past straight"),
    MetricSpec("knee_flexion", "deg", KNEE_RANGE[1] + FLEXION_TOLERANCE, "the most a knee folds"),
    MetricSpec("knee_off_axis", "deg", KNEE_OFF_AXIS_LIMIT, "a knee turning off its hinge"),
    MetricSpec("ankle_dorsiflexion", "deg", -ANKLE_FLEX_RANGE[0], "the shin over the foot"),
    MetricSpec("ankle_plantarflexion", "deg", ANKLE_FLEX_RANGE[1], "the foot pointed"),
    MetricSpec("ankle_off_axis", "deg", ANKLE_OFF_AXIS_LIMIT, "inversion/eversion and twist of a foot"),
    MetricSpec("shoulder_cone", "deg", SHOULDER_CONE, "the upper arm off its rest direction"),
    MetricSpec("spine_twist", "deg", SPINE_TWIST_LIMIT, "the chest turned against the feet"),
    MetricSpec("bone_stretch", "-", BONE_STRETCH_LIMIT, "a bone or joint stretched (relative)"),
    MetricSpec("bone_turn_rate", "deg/s", BONE_TURN_RATE_LIMIT, "the fastest turn of a bone against its parent"),
    MetricSpec("bone_turn_step", "deg", BONE_TURN_STEP_LIMIT, "the most a bone turns against its parent in a frame"),
    MetricSpec(
        "foot_slide", "m", SLIDE_LIMIT, "a touching sole point drifting while planted (heel up: the ball's centre)"
    ),
    MetricSpec("ground_penetration", "m", PENETRATION_LIMIT, "a foot below the ground"),
    MetricSpec("com_stance", "m", COM_STANCE_LIMIT, "centre of mass outside the support, both feet down"),
    MetricSpec("com_step", "m", COM_STEP_LIMIT, "centre of mass outside the support, one foot down"),
    MetricSpec("head_in_body", "m", BODY_PENETRATION_LIMIT, "the flail head inside its wielder"),
    MetricSpec("chain_in_body", "m", BODY_PENETRATION_LIMIT, "a chain link inside its wielder"),
    MetricSpec("hand_jerk", "m/s³", JERK_LIMIT, "peak jerk of the striking wrist"),
    MetricSpec("pelvis_jerk", "m/s³", PELVIS_JERK_LIMIT, "peak jerk of the pelvis"),
    MetricSpec("head_jerk", "m/s³", HEAD_JERK_LIMIT, "peak jerk of the wielder's head (skull centre)"),
    MetricSpec("hand_speed", "m/s", HAND_SPEED_LIMIT, "peak speed of the striking wrist"),
    MetricSpec("hand_peak_timing", "s", HAND_PEAK_WINDOW, "|time of the hand's peak speed − impact|"),
    MetricSpec("head_speed", "m/s", SUSPICIOUS_HEAD_SPEED, "peak speed of the flail head"),
    MetricSpec("head_peak_timing", "s", HEAD_PEAK_WINDOW, "|time of the head's peak speed − impact|"),
    MetricSpec("impact_speed", "m/s", IMPACT_SPEED_MIN, "the flail head's speed arriving at the impact", at_least=True),
    MetricSpec("chain_length_error", "-", LENGTH_ERROR_MAX, "a link or the chain stretched (relative)"),
    MetricSpec("miss_distance", "m", MISS_LIMIT, "head surface to the aimed point E at the impact"),
)  # the table's rows, in order


@dataclass(frozen=True)
class Metric:
    """A measured metric: its worst value over the clip, the frame where it happens and its limit."""

    name: str
    value: float
    threshold: float
    unit: str
    frame: int | None = None  # sample frame of the worst value (None: not tied to one frame)
    description: str = ""
    at_least: bool = False  # the value must reach the threshold rather than stay under it
    where: str | None = None  # the bone (or part) where the worst value is, where the metric names one

    @property
    def ratio(self) -> float:
        """How close to failing: value / threshold (threshold / value for an ``at_least`` metric); 1 is at
        the limit, above fails."""
        if self.at_least:
            return self.threshold / self.value if self.value > 0.0 else math.inf
        return self.value / self.threshold

    @property
    def passed(self) -> bool:
        return bool(self.value >= self.threshold if self.at_least else self.value <= self.threshold)

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "value": self.value,
            "threshold": self.threshold,
            "unit": self.unit,
            "passed": self.passed,
            "frame": self.frame,
        }
        if self.where is not None:
            out["where"] = self.where
        return out


@dataclass(frozen=True)
class QualityReport:
    """Every metric of one clip; ``skipped`` names metrics the sample had no data for (and why)."""

    metrics: tuple[Metric, ...]
    skipped: Mapping[str, str] = field(default_factory=dict)
    details: Mapping[str, float] = field(default_factory=dict)  # signed timings etc., for reading

    def __getitem__(self, name: str) -> Metric:
        for m in self.metrics:
            if m.name == name:
                return m
        raise KeyError(f"no metric '{name}' in the report (skipped: {self.skipped.get(name, 'unknown name')})")

    def __contains__(self, name: object) -> bool:
        return any(m.name == name for m in self.metrics)

    @property
    def passed(self) -> bool:
        return all(m.passed for m in self.metrics)

    @property
    def failures(self) -> tuple[Metric, ...]:
        return tuple(m for m in self.metrics if not m.passed)

    @property
    def worst(self) -> Metric | None:
        """The metric with the largest value/threshold ratio (None for an empty report)."""
        return max(self.metrics, key=lambda m: m.ratio, default=None)

    @property
    def quality(self) -> str:
        return "pass" if self.passed else "fail"

    def values(self) -> dict[str, float]:
        return {m.name: m.value for m in self.metrics}

    def as_dict(self) -> dict[str, object]:
        worst = self.worst
        return {
            "quality": self.quality,
            "worst_metric": worst.name if worst else None,
            "worst_ratio": worst.ratio if worst else None,
            "metrics": {m.name: m.as_dict() for m in self.metrics},
            "skipped": dict(self.skipped),
            "details": dict(self.details),
        }

    def summary_json(self) -> str:
        """Compact JSON of name → [value, threshold] for a custom property on a Blender action."""
        return json.dumps({m.name: [float(f"{m.value:.6g}"), m.threshold] for m in self.metrics}, sort_keys=True)

    def table(self) -> str:
        """The report as a markdown table."""
        rows = ["| metric | value | threshold | unit | frame | |", "|---|---:|---:|---|---:|---|"]
        for m in self.metrics:
            frame = "" if m.frame is None else str(m.frame)
            if m.where:
                frame = f"{frame} ({m.where})"
            verdict = "ok" if m.passed else "FAIL"
            limit = f"≥ {m.threshold:.4g}" if m.at_least else f"{m.threshold:.4g}"
            rows.append(f"| {m.name} | {m.value:.4g} | {limit} | {m.unit} | {frame} | {verdict} |")
        return "\n".join(rows)


# --------------------------------------------------------------------------------------------------
# the sample


@dataclass(frozen=True)
class MotionSample:
    """What the metrics read: a clip as world-space arrays, from the solver or from Blender.

    ``heads``/``tails`` (F, B, 3) and ``rotations`` (F, B, 3, 3) (columns: the bone's unit X, Y, Z axes)
    for every bone of ``rig``, in world space; ``rig`` is the rest pose in armature space (as Blender
    stores it) with its role map, placed by ``world_matrix``. ``chain`` (F, N+1, 3) world particle
    positions: 0 the anchor (handle tip), N the head's centre; None when there is no flail motion.
    ``phases['impact']`` is the sample frame of the blow (for an aimed strike the frame its head lands on E).

    A sample from a Strike (:func:`sample_from_strike`) also carries what the strike already computed, so
    the metrics need not rebuild it: ``frame`` its solve frame, ``pose`` its pose there (the one ``heads``,
    ``tails`` and ``rotations`` show in world space) and ``body_capsules`` the wielder's world capsules its
    chain was simulated against. Without them (Blender's read-back) they are rebuilt from the world arrays.
    """

    rig: Rig
    world_matrix: np.ndarray  # (4, 4)
    heads: np.ndarray
    tails: np.ndarray
    rotations: np.ndarray
    fps: float
    phases: Mapping[str, int]
    strike_side: str = "r"
    chain: np.ndarray | None = None
    chain_spec: ChainSpec | None = None
    aim_point: np.ndarray | None = None  # (3,) world: E, where the head should land at the impact
    miss_m: float | None = None  # the solver's own miss, used when there is no aim point to measure against
    frame: SolveFrame | None = None  # the solve frame, when known (a Strike's own)
    pose: Pose | None = None  # the bones in ``frame`` (set with it)
    body_capsules: Capsules | None = None  # (F, K) world: the capsules the chain collided with, when known

    def __post_init__(self) -> None:
        b = self.rig.bone_count
        heads = np.asarray(self.heads, float)
        if heads.ndim != 3 or heads.shape[1:] != (b, 3):
            raise ValueError(f"heads must have shape (F, {b}, 3) for the rig's {b} bones; got {heads.shape}")
        f = heads.shape[0]
        tails, rots = np.asarray(self.tails, float), np.asarray(self.rotations, float)
        if tails.shape != heads.shape or rots.shape != (f, b, 3, 3):
            raise ValueError(f"tails must be (F, {b}, 3) and rotations (F, {b}, 3, 3); got {tails.shape}, {rots.shape}")
        if self.chain is not None:
            chain = np.asarray(self.chain, float)
            if chain.ndim != 3 or chain.shape[0] != f or chain.shape[-1] != 3 or chain.shape[1] < 2:
                raise ValueError(f"chain must have shape ({f}, N+1, 3); got {chain.shape}")
            object.__setattr__(self, "chain", chain)
        if (self.pose is None) != (self.frame is None):
            raise ValueError("frame and pose come together: the pose is in that solve frame")
        if self.pose is not None and np.shape(self.pose.heads) != heads.shape:
            raise ValueError(f"pose must have the heads' shape {heads.shape}; got {np.shape(self.pose.heads)}")
        object.__setattr__(self, "fps", check_number("fps", self.fps, FPS))
        object.__setattr__(self, "heads", heads)
        object.__setattr__(self, "tails", tails)
        object.__setattr__(self, "rotations", rots)
        object.__setattr__(self, "world_matrix", np.asarray(self.world_matrix, float))

    @property
    def frame_count(self) -> int:
        return int(self.heads.shape[0])

    @property
    def impact(self) -> int:
        return int(self.phases["impact"])

    def solve_frame(self) -> SolveFrame:
        return SolveFrame.from_armature(self.world_matrix, self.rig) if self.frame is None else self.frame

    def solve_pose(self, frame: SolveFrame | None = None) -> Pose:
        """The sample's bones in the solve frame (metres, ground z = 0), as ``frame.rig`` poses."""
        if self.pose is not None and (frame is None or frame is self.frame):
            return self.pose
        frame = self.solve_frame() if frame is None else frame
        return Pose(
            rotations=np.einsum("ij,...jk->...ik", frame.rotation, self.rotations),
            heads=frame.to_solve(self.heads),
            tails=frame.to_solve(self.tails),
        )


def chain_from_link_centres(centres: np.ndarray, head: np.ndarray) -> np.ndarray:
    """Chain particles (F, N+1, 3) from the N link midpoints (F, N, 3) and the head's centre (F, 3).

    Links are keyed at the midpoints of consecutive particles, so walking back from the head,
    p_i = 2·c_i − p_(i+1) recovers every particle exactly (a stretched link stays stretched).
    """
    c = np.asarray(centres, float)
    h = np.asarray(head, float)
    if c.ndim != 3 or c.shape[-1] != 3 or h.shape != (c.shape[0], 3):
        raise ValueError(f"centres must be (F, N, 3) and head (F, 3); got {c.shape} and {h.shape}")
    n = c.shape[1]
    # p_i = (−1)^i·Σ_{j≥i} 2·(−1)^j·c_j + (−1)^(N−i)·h: an alternating reverse cumulative sum
    sign = (-1.0) ** np.arange(n)  # (−1)^j
    weighted = 2.0 * sign[None, :, None] * c
    tail_sums = np.cumsum(weighted[:, ::-1], axis=1)[:, ::-1]  # Σ_{j≥i}
    p = np.empty((c.shape[0], n + 1, 3))
    p[:, n] = h
    p[:, :n] = sign[None, :, None] * tail_sums + ((-1.0) ** (n - np.arange(n)))[None, :, None] * h[:, None, :]
    return p


def sample_from_strike(strike: Strike) -> MotionSample:
    """The Strike's clip as a MotionSample: its FK pose in world space and its chain (if simulated), with
    the solve frame, the pose there and the chain's body capsules the strike already holds."""
    frame = strike.frame
    if frame is None or strike.pose is None or strike.frame_count == 0:
        raise ValueError("the strike has no frames to judge (out of reach, or built without a pose)")
    world = frame.pose_to_world(strike.pose)
    chain = strike.chain
    return MotionSample(
        rig=frame.armature_rig,
        world_matrix=frame.world_matrix,
        heads=world.heads,
        tails=world.tails,
        rotations=world.rotations,
        fps=float(strike.fps),
        phases=dict(strike.phases, impact=impact_index(strike)),
        strike_side=strike.strike_side,
        chain=None if chain is None else np.asarray(chain.positions, float),
        chain_spec=None if chain is None else chain.spec,
        aim_point=None if strike.aim_point is None else np.asarray(strike.aim_point, float),
        miss_m=strike.miss_m,
        frame=frame,
        pose=strike.pose,
        body_capsules=strike.body_capsules,
    )


def sample_from_armature(
    rig: Rig,
    world_matrix: np.ndarray,
    pose_matrices: np.ndarray,
    pose_tails: np.ndarray,
    fps: float,
    phases: Mapping[str, int],
    *,
    strike_side: str = "r",
    link_centres: np.ndarray | None = None,
    head_positions: np.ndarray | None = None,
    chain_spec: ChainSpec | None = None,
    aim_point: np.ndarray | None = None,
) -> MotionSample:
    """A MotionSample from what Blender stores: pose-bone matrices (F, B, 4, 4) and tails (F, B, 3) in
    armature space, the armature's world matrix, and the world midpoints of the chain's link objects
    (F, N, 3) with the head object's world position (F, 3). The chain's particles are rebuilt from
    those (:func:`chain_from_link_centres`)."""
    m = np.asarray(world_matrix, float)
    mats = np.asarray(pose_matrices, float)
    rot, _, _ = decompose_world_matrix(m)
    heads = mats[..., :3, 3] @ m[:3, :3].T + m[:3, 3]
    tails = np.asarray(pose_tails, float) @ m[:3, :3].T + m[:3, 3]
    axes = mats[..., :3, :3] / np.linalg.norm(mats[..., :3, :3], axis=-2, keepdims=True)  # a scaled bone's too
    chain = None
    if link_centres is not None and head_positions is not None:
        chain = chain_from_link_centres(link_centres, head_positions)
    return MotionSample(
        rig=rig,
        world_matrix=m,
        heads=heads,
        tails=tails,
        rotations=np.einsum("ij,...jk->...ik", rot, axes),
        fps=float(fps),
        phases=dict(phases),
        strike_side=strike_side,
        chain=chain,
        chain_spec=chain_spec,
        aim_point=None if aim_point is None else np.asarray(aim_point, float),
    )


def chain_spec_for(weapon: Weapon, link_count: int | None = None) -> ChainSpec:
    """The chain model the strike was simulated with (``solvers.flail.chain_spec``), for a weapon."""
    return chain_spec(weapon) if link_count is None else chain_spec(weapon, link_count=int(link_count))


# --------------------------------------------------------------------------------------------------
# helpers that the metrics above them lacked


def _worst(values: np.ndarray) -> tuple[float, int | None]:
    """Largest value of a (F, …) series (NaN ignored) and its frame; no frame when it is never above 0."""
    v = np.asarray(values, float)
    v = np.where(np.isnan(v), -np.inf, v)
    if v.size == 0 or not np.isfinite(v).any():
        return 0.0, None
    flat = int(np.argmax(v))
    worst = float(v.flat[flat])
    return worst, (int(np.unravel_index(flat, v.shape)[0]) if worst > 0.0 else None)


def _worst_bone(turns: np.ndarray) -> tuple[float, int | None, int | None]:
    """The largest turn (deg) of a (F, B) bone-turn series, the frame it ends on and the bone (None: no turn)."""
    if turns.size == 0 or not np.any(turns > 0.0):
        return 0.0, None, None
    frame, bone = np.unravel_index(int(np.argmax(turns)), turns.shape)
    return float(turns[frame, bone]), int(frame), int(bone)


@dataclass(frozen=True)
class MotionSeries:
    """The per-frame measurements behind the report (sample frames leading), for plots and the metrics.

    ``series`` maps a name to an (F,) or (F, 2) array ([left, right] for paired joints); ``scalars``
    holds the metrics that are not per frame (slide over a plant, stretch over the clip).
    """

    fps: float
    impact: int
    series: Mapping[str, np.ndarray]
    scalars: Mapping[str, float]
    skipped: Mapping[str, str]
    bone_names: tuple[str, ...] = ()  # the columns of ``series['bone_turn']``

    @property
    def time(self) -> np.ndarray:
        """Seconds from the impact per frame."""
        n = len(next(iter(self.series.values())))
        return (np.arange(n) - self.impact) / self.fps


def motion_series(sample: MotionSample) -> MotionSeries:
    """Every per-frame measurement of a sample, in the solve frame; what a sample lacks is skipped."""
    frame = sample.solve_frame()
    rig = frame.rig
    pose = sample.solve_pose(frame)
    fps = sample.fps
    out: dict[str, np.ndarray] = {}
    scalars: dict[str, float] = {}
    skipped: dict[str, str] = {}

    # joints
    for joint, measure in (("elbow", elbow_angles), ("knee", knee_angles)):
        angles = [measure(rig, pose, side) for side in SIDES]
        out[f"{joint}_flexion"] = np.stack([a.flexion for a in angles], axis=-1)  # (F, 2)
        out[f"{joint}_off_axis"] = np.stack([a.off_axis for a in angles], axis=-1)
    out["ankle_flexion"], out["ankle_off_axis"] = ankle_angles(rig, pose)
    out["shoulder_cone"] = np.stack([shoulder_cone(rig, pose, s) for s in SIDES], axis=-1)
    out["spine_twist"] = spine_twist(rig, pose)
    located = tuple(rig.index(r) for r in ("root", "pelvis") if rig.has_role(r))
    scalars["bone_stretch"] = max(bone_length_error(rig, pose), joint_offset_error(rig, pose, located))
    turns = np.zeros((sample.frame_count, rig.bone_count))
    turns[1:] = bone_turns(rig, pose)  # row f: the turn from frame f − 1 to f
    out["bone_turn"] = turns

    # feet: a foot is planted where a sole point touches the ground (what a viewer sees)
    soles = sole_positions(rig, pose)  # (F, 2, 5, 3)
    planted = np.any(soles[..., 2] <= CONTACT_HEIGHT, axis=-1)
    out["planted"] = planted
    scalars["foot_slide"] = foot_slide(soles, planted, turn_on_ball=True)
    out["ground_depth"] = np.maximum(-foot_points(rig, pose, soles)[..., 2], 0.0).max(axis=(-2, -1))
    out["com_outside"] = com_outside_support(rig, pose, planted, soles)

    # paths
    hand = pose.heads[:, rig.index(f"hand_{sample.strike_side}")]
    ih = rig.index("head")
    skull = 0.5 * (pose.heads[:, ih] + pose.tails[:, ih])
    out["hand_jerk"] = jerk_series(hand, fps)
    out["pelvis_jerk"] = jerk_series(pose.heads[:, rig.index("pelvis")], fps)
    out["head_jerk"] = jerk_series(skull, fps)
    out["hand_speed"] = path_speed(hand, fps)

    # the flail (its collision capsules: the chain's own, solvers.body)
    if sample.chain is None:
        chain_metrics = ("head_in_body", "chain_in_body", "head_speed", "head_peak_timing", "impact_speed")
        for name in (*chain_metrics, "chain_length_error"):
            skipped[name] = "no chain in the sample"
    else:
        chain = frame.to_solve(sample.chain)
        out["head_speed"] = path_speed(chain[:, -1], fps)
        out["head_arrival_speed"] = arrival_speed(chain[:, -1], fps)
        spec = sample.chain_spec
        if spec is None:
            for name in ("head_in_body", "chain_in_body", "chain_length_error"):
                skipped[name] = "no chain spec (weapon) to measure against"
        else:
            if sample.body_capsules is None:
                at, body = chain, body_capsules(rig, pose)  # the solve frame's
            else:  # the strike's own, world
                at, body = sample.chain, sample.body_capsules
            out["head_in_body"] = head_body_penetration(at, body, spec)
            out["chain_in_body"] = _link_penetration(at, body, spec)
            err = chain_length_error(chain, spec)
            out["chain_length_error"] = np.maximum(err["per_link"], err["total"])
            if sample.aim_point is not None:
                out["miss"] = head_miss(sample.chain[:, -1], sample.aim_point, spec.head_radius)
    if "miss" not in out and sample.miss_m is not None:
        scalars["miss_distance"] = float(sample.miss_m)
    elif "miss" not in out:
        skipped["miss_distance"] = "no chain and aim point (or solver miss) to measure the miss with"
    return MotionSeries(
        fps=fps, impact=sample.impact, series=out, scalars=scalars, skipped=skipped, bone_names=rig.names
    )


def report_from_series(ms: MotionSeries) -> QualityReport:
    """Reduce the per-frame series to one worst value per metric of :data:`METRICS`."""
    s, impact, fps = ms.series, ms.impact, ms.fps
    found: dict[str, tuple[float, int | None]] = {name: (value, None) for name, value in ms.scalars.items()}
    details: dict[str, float] = {}
    where: dict[str, str] = {}
    if "bone_turn" in s:
        step, frame, bone = _worst_bone(s["bone_turn"])
        found["bone_turn_step"] = (step, frame)
        found["bone_turn_rate"] = (step * fps, frame)
        if bone is not None and bone < len(ms.bone_names):
            where["bone_turn_step"] = where["bone_turn_rate"] = ms.bone_names[bone]
    for joint in ("elbow", "knee"):
        found[f"{joint}_hyperextension"] = _worst(np.maximum(-s[f"{joint}_flexion"], 0.0))
        found[f"{joint}_flexion"] = _worst(s[f"{joint}_flexion"])
        found[f"{joint}_off_axis"] = _worst(s[f"{joint}_off_axis"])
    found["ankle_dorsiflexion"] = _worst(np.maximum(-s["ankle_flexion"], 0.0))
    found["ankle_plantarflexion"] = _worst(np.maximum(s["ankle_flexion"], 0.0))
    found["ankle_off_axis"] = _worst(s["ankle_off_axis"])
    found["shoulder_cone"] = _worst(s["shoulder_cone"])
    found["spine_twist"] = _worst(np.abs(s["spine_twist"]))
    found["ground_penetration"] = _worst(s["ground_depth"])
    down = s["planted"].sum(axis=-1)
    found["com_stance"] = _worst(np.where(down == 2, s["com_outside"], 0.0))
    found["com_step"] = _worst(np.where(down == 1, s["com_outside"], 0.0))
    for name in ("hand_jerk", "pelvis_jerk", "head_jerk", "hand_speed", "head_in_body", "chain_in_body"):
        if name in s:
            found[name] = _worst(s[name])
    if "chain_length_error" in s:
        found["chain_length_error"] = _worst(s["chain_length_error"])
    skipped = dict(ms.skipped)
    for part in ("hand", "head"):
        if f"{part}_speed" in s:
            peak = int(np.argmax(s[f"{part}_speed"]))
            found[f"{part}_speed"] = (float(s[f"{part}_speed"][peak]), peak)
            if s[f"{part}_speed"][peak] < MIN_BLOW_SPEED:
                skipped[f"{part}_peak_timing"] = f"the {part} never moves faster than {MIN_BLOW_SPEED} m/s"
                continue
            details[f"{part}_peak_minus_impact_s"] = (peak - impact) / fps
            found[f"{part}_peak_timing"] = (abs(peak - impact) / fps, peak)
    if "head_peak_minus_impact_s" in details and "hand_peak_minus_impact_s" in details:
        details["hand_peak_before_head_s"] = details["head_peak_minus_impact_s"] - details["hand_peak_minus_impact_s"]
    if "miss" in s:
        found["miss_distance"] = (float(s["miss"][impact]), impact)
    if "head_speed" in s:
        if "head_peak_timing" in skipped:  # the head never moves: a still clip, no blow to measure
            skipped["impact_speed"] = skipped["head_peak_timing"]
        else:
            found["impact_speed"] = (float(s["head_arrival_speed"][impact]), impact)
    metrics = tuple(
        Metric(
            spec.name, float(found[spec.name][0]), spec.threshold, spec.unit, found[spec.name][1],
            spec.description, spec.at_least, where.get(spec.name),
        )
        for spec in METRICS
        if spec.name in found
    )  # fmt: skip
    return QualityReport(metrics=metrics, skipped=skipped, details=details)


def motion_report(sample: MotionSample) -> QualityReport:
    """Measure every metric of :data:`METRICS` on a sample; metrics without data are listed as skipped."""
    return report_from_series(motion_series(sample))


def _link_penetration(chain: np.ndarray, body: Capsules, spec: ChainSpec) -> np.ndarray:
    """(F, N−1) overlap of each inner chain particle (radius ``spec.link_radius``) with the body capsules, m."""
    p = chain[:, 1:-1, None, :]  # (F, N−1, 1, 3): the anchor is in the hand's grip, the head measured apart
    dist = segment_distance(p, body.a[:, None], body.b[:, None])  # (F, N−1, K); capsules (F, 1, K, 3)
    return np.maximum(body.radius + spec.link_radius - dist, 0.0).max(axis=-1)


def strike_report(strike: Strike) -> QualityReport:
    """The quality report of a solved Strike (its sample: :func:`sample_from_strike`)."""
    return motion_report(sample_from_strike(strike))
