"""Joint positions from IK → bone rotations, with hinge elbows and knees that never bend backwards.

A two-bone limb (upper arm, forearm, hand; thigh, shin, foot) bends about one hinge axis fixed in the
upper bone. The axis comes from the rest pose: the side the limb's end is bent toward at rest, or,
for a straight rest limb, the anatomical bend side given as a hint in the solve frame (arms flex
forward, knees bring the foot backward). Names never enter. Given new mid and end joints, the upper
bone rolls so its hinge axis is normal to the new bend and the lower bone turns about that axis only,
so flexion is ≥ 0 by construction and its upper limit is enforced on the IK target's distance.
Everything is vectorised over leading (frame) dimensions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from .geometry import angle_about, cross, norm
from .ik import two_bone_ik
from .rig import Rig, normalized

STRAIGHT_REST = math.radians(3.0)  # a rest limb bent less than this counts as straight (use the hint)
MAX_FLEXION = math.radians(150.0)  # elbow and knee flexion limit
MIN_ARM_FLEXION = math.radians(8.0)  # the striking arm never locks fully straight (IK singularity)
IMPACT_MAX_FLEXION = math.radians(100.0)  # the striking elbow bends at most this at the impact (the reach range)


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (…, 3, 3) about unit ``axis`` (…, 3 or 3,) by ``angle`` (…) radians (Rodrigues)."""
    k = np.asarray(axis, float)
    angle = np.asarray(angle, float)
    c = np.cos(angle)[..., None, None]
    s = np.sin(angle)[..., None, None]
    # the axis's own terms, broadcast against the angles' at the end (one axis: one 3×3 each)
    skew = np.zeros((*k.shape[:-1], 3, 3))
    skew[..., 0, 1], skew[..., 0, 2] = -k[..., 2], k[..., 1]
    skew[..., 1, 0], skew[..., 1, 2] = k[..., 2], -k[..., 0]
    skew[..., 2, 0], skew[..., 2, 1] = -k[..., 1], k[..., 0]
    outer = k[..., :, None] * k[..., None, :]
    return c * np.eye(3) + s * skew + (1.0 - c) * outer


def any_perpendicular(v: np.ndarray) -> np.ndarray:
    """A deterministic unit vector ⟂ unit ``v`` (…, 3): v × the axis of v's smallest component."""
    v = np.asarray(v, float)
    axis = np.eye(3)[np.argmin(np.abs(v), axis=-1)]
    return normalized(cross(v, axis))


def frame_from_two(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frames (…, 3, 3), columns: primary, secondary ⟂ primary, their cross product."""
    p = normalized(primary)
    q = normalized(secondary - np.sum(secondary * p, axis=-1, keepdims=True) * p)
    return np.stack([p, q, cross(p, q)], axis=-1)


@dataclass(frozen=True)
class Limb:
    """A two-bone limb of the rig: bone indices, segment lengths, the rest hinge and rest relations.

    The lower segment may lean out of the hinge plane by a fixed *carrying angle* ε (a rest limb that
    is almost straight but not quite, or a real elbow's carrying angle): the hinge stays a pure rotation
    about ``hinge_local`` and the upper bone's roll absorbs ε, so positions stay exact.
    """

    upper: int
    lower: int
    end: int
    length_upper: float  # |mid − root| at rest
    length_lower: float  # |end − mid| at rest
    hinge_local: np.ndarray  # hinge axis in the upper bone's rest frame; +rotation = flexion
    segment_local: np.ndarray  # root→mid direction in the upper bone's frame
    rest_flexion: float  # in-plane flexion of the rest pose (radians; 0 straight, < 0 hyperextended)
    carry_sin: float  # sin ε: the rest lower segment's component along the hinge axis
    lower_relative: np.ndarray  # upper rest⁻¹ · lower rest
    end_relative: np.ndarray  # lower rest⁻¹ · end rest
    rest_mid_offset: np.ndarray  # mid − root at rest (solve frame)
    rest_end_offset: np.ndarray  # end − mid at rest (solve frame)

    @property
    def max_reach(self) -> float:
        return self.length_upper + self.length_lower

    def reach_at(self, flexion: float) -> float:
        """Root→end distance at an in-plane flexion angle (law of cosines, with the carrying angle)."""
        a, b = self.length_upper, self.length_lower
        cos_eps = math.sqrt(max(1.0 - self.carry_sin**2, 0.0))
        return math.sqrt(max(a * a + b * b + 2 * a * b * cos_eps * math.cos(flexion), 0.0))


def limb_from_rig(rig: Rig, upper_role: str, lower_role: str, end_role: str, bend_hint: np.ndarray) -> Limb:
    """Measure a limb in ``rig``'s rest pose; ``bend_hint`` is the side its end swings to when it flexes.

    A rest limb bent by more than STRAIGHT_REST toward the hint's side takes its hinge from that bend
    (exactly planar); otherwise (straight, or bent against the anatomy) the hint sets the hinge plane.
    Measured once per rig and arguments (Rig.derived).
    """
    hint = np.asarray(bend_hint, float)
    key = ("limb", upper_role, lower_role, end_role, hint.tobytes())
    return rig.derived(key, lambda: _measure_limb(rig, upper_role, lower_role, end_role, hint))


def _measure_limb(rig: Rig, upper_role: str, lower_role: str, end_role: str, hint: np.ndarray) -> Limb:
    """:func:`limb_from_rig`'s measuring."""
    iu, il, ie = rig.index(upper_role), rig.index(lower_role), rig.index(end_role)
    r0, m0, e0 = rig.heads[iu], rig.heads[il], rig.heads[ie]
    s1, s2 = m0 - r0, e0 - m0
    l1, l2 = float(np.linalg.norm(s1)), float(np.linalg.norm(s2))
    if l1 < 1e-6 or l2 < 1e-6:
        raise ValueError(
            f"rig: the {upper_role}→{lower_role}→{end_role} joints coincide; allowed range: segments >= 1e-6 m"
        )
    y1 = s1 / l1
    hint_perp = hint - (hint @ y1) * y1
    if np.linalg.norm(hint_perp) < 1e-9:
        hint_perp = np.cross(y1, [1.0, 0.0, 0.0]) if abs(y1[0]) < 0.9 else np.cross(y1, [0.0, 1.0, 0.0])
    bend = s2 - (s2 @ y1) * y1
    bent = np.linalg.norm(bend) / l2 > math.sin(STRAIGHT_REST)
    if bent and bend @ hint_perp >= 0.0:
        side = normalized(bend)
    else:  # straight, or bent against the anatomy (hyperextended rest): trust the hint
        side = normalized(hint_perp)
    axis = normalized(np.cross(y1, side))
    v0 = s2 / l2
    in_plane = np.cross(axis, y1)  # where +flexion swings the lower segment
    upper_rest, lower_rest, end_rest = (rig.rest_rotations[i] for i in (iu, il, ie))
    return Limb(
        upper=iu,
        lower=il,
        end=ie,
        length_upper=l1,
        length_lower=l2,
        hinge_local=upper_rest.T @ axis,
        segment_local=upper_rest.T @ y1,
        rest_flexion=float(np.arctan2(v0 @ in_plane, v0 @ y1)),
        carry_sin=float(np.clip(v0 @ axis, -1.0, 1.0)),
        lower_relative=upper_rest.T @ lower_rest,
        end_relative=lower_rest.T @ end_rest,
        rest_mid_offset=s1,
        rest_end_offset=s2,
    )


def offset_limb(limb: Limb, rig: Rig, end_offset_local: np.ndarray) -> Limb:
    """``limb`` whose end is a point rigid with its end bone held as the lower bone carries it (no wrist
    motion): ``end_offset_local`` (3,) from the end bone's head in the end bone's rest frame, e.g. a
    weapon's tip in the fist. The hinge stays the limb's own; the point's lean off the hinge plane is the
    new limb's carrying angle, so :func:`solve_limb` puts that point exactly on reachable targets."""
    upper_rest = rig.rest_rotations[limb.upper]
    y1 = upper_rest @ limb.segment_local
    axis = upper_rest @ limb.hinge_local
    s2 = limb.rest_end_offset + rig.rest_rotations[limb.end] @ np.asarray(end_offset_local, float)
    l2 = float(np.linalg.norm(s2))
    if l2 < 1e-6:
        raise ValueError("end_offset_local puts the limb's end on its mid joint; allowed: a point >= 1e-6 m from it")
    v0 = s2 / l2
    in_plane = np.cross(axis, y1)
    return replace(
        limb,
        length_lower=l2,
        rest_flexion=float(np.arctan2(v0 @ in_plane, v0 @ y1)),
        carry_sin=float(np.clip(v0 @ axis, -1.0, 1.0)),
        rest_end_offset=s2,
    )


@dataclass(frozen=True)
class LimbPose:
    """A solved limb per frame: joints, world rotations of the upper and lower bone, flexion."""

    mid: np.ndarray  # (…, 3)
    end: np.ndarray  # (…, 3)
    upper_rotation: np.ndarray  # (…, 3, 3)
    lower_rotation: np.ndarray  # (…, 3, 3)
    flexion: np.ndarray  # (…,) radians, >= 0 (in the hinge plane)
    target_error: np.ndarray  # (…,) distance from the asked target to the reached end


def limb_rotations(limb: Limb, root: np.ndarray, mid: np.ndarray, end: np.ndarray, pole: np.ndarray) -> LimbPose:
    """World rotations for new joint positions (…, 3): each segment exactly along its bone, hinge about the rest axis.

    The flexion θ ≥ 0 follows from the angle between the segments (cos = cos ε·cos θ); the upper bone
    is then turned so that its segment and its lower segment at θ land on the new ones, so the elbow
    bends the way the hinge allows and never backwards. For a straight limb the pole picks the plane
    (the mid joint's side: the end would swing away from it).
    """
    y1 = normalized(mid - root)
    y2 = normalized(end - mid)
    cos_eps = math.sqrt(max(1.0 - limb.carry_sin**2, 0.0))
    c = np.sum(y1 * y2, axis=-1)
    # cos θ = c / cos ε and cos ε·sin θ = sqrt(|y1 × y2|² − sin² ε): atan2 keeps θ exact near straight
    cross2 = np.sum(cross(y1, y2) ** 2, axis=-1)
    flexion = np.arctan2(np.sqrt(np.maximum(cross2 - limb.carry_sin**2, 0.0)), c)
    # the lower segment at θ in the upper bone's frame, and its part off the upper segment
    s = limb.segment_local
    a = limb.hinge_local
    b = cross(a, s)
    v_perp = cos_eps * np.sin(flexion)[..., None] * b + limb.carry_sin * a
    v_perp = np.where(norm(v_perp)[..., None] > 1e-12, v_perp, b)
    # the same in the world: the new lower segment's part off the new upper segment
    w_perp = y2 - c[..., None] * y1
    toward_pole = pole - root
    away = -(toward_pole - np.sum(toward_pole * y1, axis=-1, keepdims=True) * y1)
    straight = norm(w_perp)[..., None] < 1e-9
    w_perp = np.where(straight, away, w_perp)
    plane = norm(w_perp)[..., None] > 1e-12
    if not plane.all():  # segments along one line and the pole on it too: any plane
        w_perp = np.where(plane, w_perp, any_perpendicular(y1))
    local = frame_from_two(np.broadcast_to(s, v_perp.shape), v_perp)
    world = frame_from_two(y1, w_perp)
    upper = world @ np.swapaxes(local, -1, -2)
    hinge = axis_angle_matrix(a, flexion - limb.rest_flexion)
    lower = upper @ hinge @ limb.lower_relative
    return LimbPose(mid, end, upper, lower, flexion, np.zeros(flexion.shape))


def solve_limb(
    limb: Limb,
    root: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray,
    min_flexion: float = 0.0,
    max_flexion: float = MAX_FLEXION,
) -> LimbPose:
    """Two-bone IK toward ``target`` (…, 3) with the flexion kept in [min, max] by clamping the distance.

    The clamp runs along the root→target line, so an unreachable or too-near target gives the nearest
    allowed end; ``target_error`` reports how far that is from what was asked.
    """
    root = np.asarray(root, float)
    target = np.asarray(target, float)
    lo, hi = limb.reach_at(max_flexion), limb.reach_at(min_flexion)
    offset = target - root
    direction = normalized(offset, fallback=normalized(limb.rest_mid_offset + limb.rest_end_offset))
    return _solve_along(limb, root, target, direction, pole, lo, hi)


def solve_limb_path(
    limb: Limb,
    root: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray,
    *,
    max_turn: float = math.inf,
    parent_rotation: np.ndarray | None = None,
    min_flexion: float = 0.0,
    max_flexion: float = MAX_FLEXION,
) -> LimbPose:
    """:func:`solve_limb` for a limb moving along a path: axis 0 of ``target`` and ``pole`` (F, 3) is time.

    Two things a single frame cannot define are carried from the frame before instead of guessed
    (:func:`reach_directions`, :func:`elbow_poles`): where the end goes when the target is nearer the
    root than the fully folded limb reaches, and which side of the root→end line the elbow is on when the
    pole lies (almost) on that line. And where the pole's side would turn the upper bone by more than
    ``max_turn`` radians in a frame (e.g. ARM_TURN_RATE / fps; against ``parent_rotation`` (F, 3, 3) where
    given), the elbow's side lags the pole instead of flipping with it (:func:`limit_side_turn`). Frames
    where all of it is well defined and slow enough get exactly ``solve_limb``'s answer.
    """
    target = np.asarray(target, float)
    root = np.broadcast_to(np.asarray(root, float), target.shape)
    pole = np.broadcast_to(np.asarray(pole, float), target.shape)
    lo, hi = limb.reach_at(max_flexion), limb.reach_at(min_flexion)
    fallback = normalized(limb.rest_mid_offset + limb.rest_end_offset)
    direction = reach_directions(target - root, lo, fallback)
    side_pole = elbow_poles(root, direction, pole, limb.max_reach)
    pose = _solve_along(limb, root, target, direction, side_pole, lo, hi)
    return limit_side_turn(pose, root, max_turn, parent_rotation)


def _solve_along(
    limb: Limb, root: np.ndarray, target: np.ndarray, direction: np.ndarray, pole: np.ndarray, lo: float, hi: float
) -> LimbPose:
    """The IK with the end on the ray root + t·``direction``, t clamped to the reach [lo, hi]."""
    dist = norm(target - root)[..., None]
    reach = np.clip(dist, lo, hi)
    goal = root + direction * reach
    mid_guess = root + limb.rest_mid_offset
    end_guess = mid_guess + limb.rest_end_offset
    mid, end = two_bone_ik(root, mid_guess, end_guess, goal, pole)
    pose = limb_rotations(limb, root, mid, end, pole)
    error = norm(end - target)
    return LimbPose(pose.mid, pose.end, pose.upper_rotation, pose.lower_rotation, pose.flexion, error)


# --------------------------------------------------------------------------------------------------
# continuity along a path: what one frame leaves undefined, the frame before decides

POLE_FADE = math.sin(math.radians(10.0))  # a pole closer than 10° to the root→end line loses its pull on the
#   elbow's side in proportion (1 at 10°, 0 on the line), and the side the elbow was on is carried instead;
#   the continuity comes from the carrying, this only sets how wide the hand-over is
ARM_TURN_RATE = math.radians(2250.0)  # rad/s the upper arm may turn against its parent where the IK has a
#   choice (the elbow's side about the shoulder→hand line). The pole asks for more only where it swings round
#   that line within a frame: a hand path sweeping the line past the pole, or a pole point hung near the
#   shoulder, up to 175° a frame (a flip). The bound is the quality report's bone_turn_rate limit (2,300°/s:
#   the peak elbow extension of pitchers, Fleisig et al. 1995, solvers.quality.report) less 50°/s for
#   Blender's float32 keys, so the IK holds back only what the report would fail, and what it held back passes
HAND_TURN_RATE = ARM_TURN_RATE  # rad/s the hand may turn against the forearm where its roll (pronation,
#   supination) is free, by the same bound: the roll that brings the handle round is undefined where the
#   handle's wanted direction lies along the forearm, and there it jumped by up to 170° a frame
ARM_TURN_STEP = math.radians(88.0)  # rad a frame, at any fps: the report's bone_turn_step limit (90°, where
#   Blender's shorter-arc interpolation between keys stops showing the motion asked for) less 2°; below 25.6 fps
#   it binds before ARM_TURN_RATE does
TURN_TEST_MARGIN = 1e-9  # limit_side_turn tests each frame exactly unless it is this far within the bound


def arm_turn_bound(fps: float, rate: float = ARM_TURN_RATE) -> float:
    """Radians an arm bone may turn in one frame at ``fps`` where the IK has a choice: ``rate`` / fps, and never
    more than ARM_TURN_STEP."""
    return min(rate / fps, ARM_TURN_STEP)


def turn_toward(a: np.ndarray, b: np.ndarray, share: float) -> np.ndarray:
    """Unit vector ``a`` (3,) turned ``share`` (0..1) of the way toward unit ``b`` on the great circle."""
    axis = cross(a, b)
    sin = float(np.linalg.norm(axis))
    angle = math.atan2(sin, float(a @ b))
    if sin < 1e-12:  # parallel (nothing to do) or opposite (any great circle: a fixed one)
        if angle < 0.5 * math.pi:
            return a
        axis, sin = any_perpendicular(a), 1.0
    k = axis / sin
    phi = share * angle
    return a * math.cos(phi) + cross(k, a) * math.sin(phi)


def reach_directions(offset: np.ndarray, lo: float, fallback: np.ndarray) -> np.ndarray:
    """Unit directions (F, 3) from the root toward where the limb's end goes, for root→target ``offset`` (F, 3).

    A target at least ``lo`` (the folded limb's reach) from the root: its own direction, as in
    :func:`solve_limb`. A nearer one cannot be reached, and the nearest reachable end (along its
    direction) jumps around the root when the target passes close by it: a hand planned 10 cm from the
    shoulder moving 7 cm a frame turns that direction 60–85° a frame. No rule of the frame alone can
    avoid that (a continuous map from the ball onto its surface that fixes the surface does not exist:
    Brouwer's no-retraction theorem), so inside the ball the end moves as if the target's step had
    been made on the ball's surface, from where the end was the frame before, and is drawn toward the
    target's own direction by depth r/lo (fully at the surface, where this meets the outside exactly).
    """
    offset = np.asarray(offset, float)
    r = norm(offset)
    direction = normalized(offset, fallback=fallback)
    inside = np.flatnonzero(r < lo)
    if offset.ndim != 2 or not inside.size:
        return direction
    for f in inside[inside > 0]:
        carried = normalized(lo * direction[f - 1] + (offset[f] - offset[f - 1]), fallback=direction[f - 1])
        direction[f] = turn_toward(carried, direction[f], float(r[f]) / lo)
    return direction


def transport(side: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Unit ``side`` (3,) ⟂ unit ``before`` carried by the smallest rotation taking ``before`` to ``after``
    (parallel transport): it stays ⟂ the line and turns about it not at all."""
    c = float(before @ after)
    if c <= -1.0 + 1e-12:  # the line reversed in one frame: no smallest rotation, keep the side
        return normalized(side - (side @ after) * after, fallback=any_perpendicular(after))
    return side - (side @ after) / (1.0 + c) * (before + after)


def elbow_poles(root: np.ndarray, direction: np.ndarray, pole: np.ndarray, length: float) -> np.ndarray:
    """Poles (F, 3) that put the elbow on a side of the root→end line (unit ``direction`` (F, 3)) that turns
    continuously: ``pole`` itself where it lies at least POLE_FADE (sine) off the line; nearer the line,
    the side the elbow was on the frame before, carried with the line, and turned toward the pole's side
    by the pole's sine / POLE_FADE. A pole on the line picks no side (the old rule then spun the elbow
    about the arm, the upper arm rolling with it)."""
    pole = np.asarray(pole, float)
    if pole.ndim != 2:
        return pole
    out = np.array(pole)
    to_pole = pole - root
    along = np.sum(to_pole * direction, axis=-1, keepdims=True)
    perp = to_pole - along * direction
    sine = norm(perp) / np.maximum(norm(to_pole), 1e-12)
    wanted = normalized(perp, fallback=lambda: any_perpendicular(direction))
    side = wanted[0]
    for f in range(1, len(pole)):
        if sine[f] >= POLE_FADE:
            side = wanted[f]
            continue
        carried = normalized(transport(side, direction[f - 1], direction[f]), fallback=wanted[f])
        side = turn_toward(carried, wanted[f], float(sine[f]) / POLE_FADE)
        out[f] = root[f] + length * side
    return out


def turn_about_line(before: np.ndarray, after: np.ndarray, axis: np.ndarray) -> tuple[float, float, float]:
    """How the turn from rotation ``before`` to ``after`` (3, 3) changes when ``after`` is turned by ψ about
    unit ``axis`` (world, on the left): (a, r, ψ*) with 1 + 2·cos(turn) = a + r·cos(ψ − ψ*).

    With M = after·beforeᵀ, tr(Rot(axis, ψ)·M) = axisᵀM·axis + b·cos ψ + c·sin ψ (Rodrigues), where
    b = tr M − axisᵀM·axis and c = tr([axis]× M); so ψ* = atan2(c, b) turns ``after`` least from ``before``.
    """
    m = after @ before.T
    along = float(axis @ m @ axis)
    b = float(np.trace(m)) - along
    # tr([k]× M) = −k · (M₃₂ − M₂₃, M₁₃ − M₃₁, M₂₁ − M₁₂)
    c = -float(axis @ np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]))
    return along, math.hypot(b, c), math.atan2(c, b)


def limit_side_turn(
    pose: LimbPose, root: np.ndarray, max_turn: float, parent_rotation: np.ndarray | None = None
) -> LimbPose:
    """``pose`` (a path, axis 0 time) turned about its root→end line wherever the pole's side would turn
    the upper bone more than ``max_turn`` radians from the frame before (a copy); measured against
    ``parent_rotation`` (F, 3, 3, world: the upper bone's parent) where given, as the quality report does.

    The elbow may lie anywhere on a circle about the root→end line; the pole picks the point, and the pose
    turned about that line by ψ is the pose for a pole turned by ψ (the IK is symmetric about the line). So
    at each frame the upper bone's turn from the frame before is a function of ψ alone
    (:func:`turn_about_line`). Where ψ = 0 (the pole's own side) turns it by more than ``max_turn``, the
    limb takes the ψ nearest 0 that does not; where no ψ keeps within it (the end's path alone turns the
    limb faster), the ψ of least turn. Frames within the bound are untouched; after a held-back frame the
    elbow catches up with its pole at that pace.
    """
    upper = np.array(pose.upper_rotation)
    if upper.ndim != 3 or not math.isfinite(max_turn):
        return pose
    lower, mid = np.array(pose.lower_rotation), np.array(pose.mid)
    root = np.broadcast_to(np.asarray(root, float), mid.shape)
    axis = normalized(pose.end - root, fallback=normalized(mid - root))
    parent = np.broadcast_to(np.eye(3) if parent_rotation is None else parent_rotation, upper.shape)
    least = 1.0 + 2.0 * math.cos(max_turn)  # 1 + 2·cos(turn) must reach this
    # on the pole's own side 1 + 2·cos(turn) = a + r·cos ψ* = tr(after·beforeᵀ): where that trace, for all
    # frames at once, clears the bound by TURN_TEST_MARGIN (far more than the two roundings differ, ~1e-15),
    # the frame's own test below would pass, so it is skipped, unless the frame before was turned
    relative = np.swapaxes(parent, -1, -2) @ upper
    clear = np.einsum("fij,fij->f", relative[1:], relative[:-1]) >= least + TURN_TEST_MARGIN
    turned = False
    for f in range(1, len(upper)):
        if clear[f - 1] and not turned:
            continue
        turned = False
        # in the parent's frame: Pᵀ·Rot(axis, ψ)·U = Rot(Pᵀ·axis, ψ)·Pᵀ·U
        before, after = parent[f - 1].T @ upper[f - 1], parent[f].T @ upper[f]
        along, reach, best = turn_about_line(before, after, parent[f].T @ axis[f])
        if along + reach * math.cos(best) >= least:
            continue  # the pole's own side is slow enough
        spare = (least - along) / reach if reach > 1e-12 else 2.0
        if spare >= 1.0:
            psi = best  # no side keeps within max_turn: the least turn
        else:  # the end of the allowed arc best ± acos(spare) nearer the pole's side (ψ = 0)
            width = math.acos(max(spare, -1.0))
            psi = min((best - width, best + width), key=lambda a: abs(math.remainder(a, 2.0 * math.pi)))
        turn = Rotation.from_rotvec(math.remainder(psi, 2.0 * math.pi) * axis[f]).as_matrix()
        upper[f], lower[f] = turn @ upper[f], turn @ lower[f]
        mid[f] = root[f] + turn @ (mid[f] - root[f])
        turned = True
    return replace(pose, mid=mid, upper_rotation=upper, lower_rotation=lower)


def swing_twist_clamp(local: np.ndarray, cone: float, twist_limit: float) -> np.ndarray:
    """Clamp rotations (…, 3, 3) to a cone about local +Y (swing ≤ ``cone``) and a twist about +Y.

    Decomposed as swing · twist with the twist about Y: each part keeps its axis, its angle is capped.
    """
    shape = local.shape[:-2]
    rot = Rotation.from_matrix(local.reshape(-1, 3, 3))
    x, y, z, w = rot.as_quat().T
    twist_angle = 2.0 * np.arctan2(y, w)
    twist_angle = np.arctan2(np.sin(twist_angle), np.cos(twist_angle))
    twist = Rotation.from_rotvec(np.stack([np.zeros_like(y), twist_angle, np.zeros_like(y)], axis=-1))
    swing = rot * twist.inv()
    sv = swing.as_rotvec()
    s_angle = np.linalg.norm(sv, axis=-1, keepdims=True)
    sv = np.where(s_angle > cone, sv * (cone / np.maximum(s_angle, 1e-12)), sv)
    t_clamped = np.clip(twist_angle, -twist_limit, twist_limit)
    out = Rotation.from_rotvec(sv) * Rotation.from_rotvec(
        np.stack([np.zeros_like(y), t_clamped, np.zeros_like(y)], axis=-1)
    )
    return out.as_matrix().reshape(*shape, 3, 3)


def aim_end(
    limb: Limb,
    lower_rotation: np.ndarray,
    axis_local: np.ndarray,
    wanted: np.ndarray,
    cone: float,
    twist_limit: float,
    max_turn: float = math.inf,
) -> np.ndarray:
    """The end bone's (hand's) world rotation (F, 3, 3) pointing its ``axis_local`` (the handle) at ``wanted``.

    From the hand following the forearm: first a roll about the hand's own axis (the forearm's
    pronation, up to ``twist_limit``) that brings the handle round toward ``wanted``, then a bend of the
    wrist toward it of at most ``cone`` (the hand's axis moves no more than that off the forearm). The
    roll is unwrapped over the frames (axis 0) so it never flips between ±limit. Where ``wanted`` passes
    close to the forearm's axis that roll swings by up to 180° in a frame; wherever the hand would so turn
    against the forearm by more than ``max_turn`` radians in a frame (e.g. HAND_TURN_RATE / fps), its roll
    goes only as far toward the wanted one as keeps within it (:func:`_hold_roll`).
    """
    follow = lower_rotation @ limb.end_relative
    y = follow[..., :, 1]
    d = normalized(np.asarray(wanted, float))
    axis_local = np.asarray(axis_local, float)
    h0 = np.einsum("...ij,j->...i", follow, axis_local)
    d_perp = d - np.sum(d * y, axis=-1, keepdims=True) * y
    roll = np.where(np.linalg.norm(d_perp, axis=-1) > 1e-6, angle_about(h0, d, y), 0.0)  # along the forearm: none
    if roll.ndim:
        roll = np.unwrap(roll, axis=0)
    roll = np.clip(roll, -twist_limit, twist_limit)
    hand = _rolled_and_bent(follow, axis_local, d, roll, cone)
    if roll.ndim == 1 and math.isfinite(max_turn):
        hand = _hold_roll(hand, follow, axis_local, d, roll, cone, max_turn)
    return hand


def _rolled_and_bent(follow: np.ndarray, axis_local: np.ndarray, d: np.ndarray, roll: np.ndarray, cone: float):
    """The hand (…, 3, 3): ``follow`` rolled by ``roll`` about its own Y, then bent toward unit ``d`` by at
    most ``cone``."""
    rolled = axis_angle_matrix(follow[..., :, 1], roll) @ follow
    h1 = np.einsum("...ij,j->...i", rolled, axis_local)
    raw = np.cross(h1, d)
    sin = np.linalg.norm(raw, axis=-1)
    angle = np.arctan2(sin, np.sum(h1 * d, axis=-1))
    bend_axis = np.where(sin[..., None] > 1e-12, raw / np.maximum(sin, 1e-12)[..., None], any_perpendicular(h1))
    return axis_angle_matrix(bend_axis, np.minimum(angle, cone)) @ rolled


HOLD_BISECTIONS = 30  # halvings of the roll's step where the hand is held back: 1e-9 of a step, below float32


def _hold_roll(
    hand: np.ndarray,
    follow: np.ndarray,
    axis_local: np.ndarray,
    d: np.ndarray,
    roll: np.ndarray,
    cone: float,
    max_turn: float,
) -> np.ndarray:
    """``hand`` (F, 3, 3) where, frame by frame, a hand turning against the forearm (``follow``) by more than
    ``max_turn`` from the frame before gets the roll the largest share of the way from the frame before's
    roll toward its own that keeps within it (bisection; the turn grows with the share); none, where even
    the frame before's roll turns it faster. Frames within the bound are untouched (a copy)."""
    relative = np.swapaxes(follow, -1, -2) @ hand
    if rotation_angle(np.swapaxes(relative[:-1], -1, -2) @ relative[1:]).max(initial=0.0) <= max_turn:
        return hand  # slow enough throughout
    out, relative, roll = np.array(hand), np.array(relative), np.array(roll)

    def turn(f: int, share: float) -> tuple[float, np.ndarray, float]:
        r = roll[f - 1] + share * (roll[f] - roll[f - 1])
        h = _rolled_and_bent(follow[f], axis_local, d[f], np.asarray(r), cone)
        return float(rotation_angle(relative[f - 1].T @ follow[f].T @ h)), h, r

    for f in range(1, len(out)):
        if float(rotation_angle(relative[f - 1].T @ relative[f])) <= max_turn:
            continue
        low, high = 0.0, 1.0
        angle, held, r = turn(f, 0.0)
        if angle <= max_turn:
            for _ in range(HOLD_BISECTIONS):
                mid = 0.5 * (low + high)
                if turn(f, mid)[0] <= max_turn:
                    low = mid
                else:
                    high = mid
            angle, held, r = turn(f, low)
        out[f], roll[f] = held, r
        relative[f] = follow[f].T @ held
    return out


def rotation_angle(m: np.ndarray) -> np.ndarray:
    """Angle (…,) in radians of rotation matrices (…, 3, 3), accurate near 0 and near 180°.

    atan2 of the axis part |vee(M − Mᵀ)|/2 = sin θ against (tr M − 1)/2 = cos θ, so neither end loses
    digits the way arccos of the trace alone does near 0."""
    vee = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], axis=-1)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    return np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), 0.5 * (trace - 1.0))


def rotate_toward(
    rotation: np.ndarray, direction: np.ndarray, goal: np.ndarray, share: float, max_angle: float
) -> np.ndarray:
    """Turn world rotations (…, 3, 3) so ``direction`` moves ``share`` of the way toward ``goal`` (capped).

    Used for the clavicle's slight follow of the hand.
    """
    d = normalized(direction)
    g = normalized(goal)
    axis = np.cross(d, g)
    sin = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(sin, np.sum(d * g, axis=-1))
    turn = np.minimum(share * angle, max_angle)
    axis = normalized(axis, fallback=np.array([1.0, 0.0, 0.0]))
    return axis_angle_matrix(axis, np.where(sin > 1e-12, turn, 0.0)) @ rotation


def hip_positions(rig: Rig, pelvis_rotation: np.ndarray, pelvis_head: np.ndarray, side: str) -> np.ndarray:
    """Where the thigh's head is (…, 3) for a posed pelvis, the thigh hanging rigidly below it."""
    ip, it = rig.index("pelvis"), rig.index(f"thigh_{side}")
    offset = rig.rest_rotations[ip].T @ (rig.heads[it] - rig.heads[ip])
    return pelvis_head + np.einsum("...ij,j->...i", pelvis_rotation, offset)


def limit_rotation_rate(rotations: np.ndarray, first: int, max_step: float) -> np.ndarray:
    """World rotations (F, 3, 3) from frame ``first`` on, each turned from the one before by at most
    ``max_step`` radians toward its own (a copy; frames up to ``first`` are kept).

    Why: after the follow-through the hand comes back in close to the shoulder, where the arm's IK
    turns the forearm, and with it the handle, by up to 28° a frame; a handle turning that fast whips
    the spent chain faster than the blow did.
    """
    out = np.array(rotations, dtype=float)
    first = max(first, 0)
    if first + 1 >= len(out):
        return out  # no frame after ``first``
    steps = Rotation.from_matrix(np.einsum("fji,fjk->fik", out[first:-1], out[first + 1 :])).magnitude()
    if steps.max() <= max_step:
        return out  # slow enough throughout: nothing to hold back
    for i in range(first + 1, len(out)):
        step = Rotation.from_matrix(out[i - 1].T @ out[i])
        angle = float(step.magnitude())
        if angle > max_step:
            out[i] = out[i - 1] @ Rotation.from_rotvec(step.as_rotvec() * (max_step / angle)).as_matrix()
    return out
