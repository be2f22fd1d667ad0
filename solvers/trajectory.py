"""The hand's path (thesis section 3.3) and its timing over the four phases.

Three points shape the blow: the start A (stance hand) moved by the wind-up offset (formula 3.1) to
A¹, the end B set from the target (formula 3.2), and C off the middle of AB by formula 3.3. The
nine-step construction is written out below as functions, one per step. Timing adds what the thesis
leaves to its base animation: the wind-up (stance → A¹), the strike (A¹ → C → B, fastest near the
impact), the follow-through (the arm keeps swinging past B, it never stops at the impact) and the
recovery back to the stance (flowchart step 8). Position and velocity are continuous everywhere.

Everything is in the *body frame*: the solve frame of the fighter as it stands at the impact (after
any planned turn and lunge), so the blow is planned as if the target were where the body will face.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from .geometry import UP, rodrigues, yaw_vectors
from .params import StrikeParams
from .phases import Phases, phase_curve
from .rig import normalized

SPEED_PEAK = 0.9  # share of the strike phase at which the hand is fastest (just before the impact)
FOLLOW_RADIUS_SHARE = 0.8  # the arm draws in to this share of its impact extension by the follow-through's end
ARC_SAMPLES = 257  # samples of the strike spline for its arc-length table
FOLLOW_MAX_AZIMUTH = math.radians(80.0)  # the follow-through ends at most this far round from the chest's front
FOLLOW_MIN_TURN = math.radians(20.0)  # ... but sweeps on at least this far (when the blow is that fast)
HANDLE_LAG = 0.2  # how far the handle trails the hand's motion, as a share of the top speed's direction
AXIS_BLEND = math.radians(40.0)  # swept angle by which the follow-through's axis has turned to the blow's own
SWEEP_SAMPLES = 65  # samples of the follow-through's sweep curve


# --------------------------------------------------------------------------------------------------
# formulas 3.1–3.3


def start_offset(deviation: float, scale: float, quality: float) -> float:
    """Formula 3.1: Sp = i·r·q, how far the wind-up takes the hand from its start (m)."""
    return deviation * scale * quality


def end_point_height(half_height: float, k: float) -> float:
    """Formula 3.2: Ep = h·k/2, the aimed point's height above the target capsule's centre (m)."""
    return half_height * k / 2.0


def middle_offset(s: float, alpha_deg: float) -> float:
    """Formula 3.3: Mp = s·tan(α)/2, C's offset from the middle of AB (m); chapter 4's sin form is a typo."""
    return s * math.tan(math.radians(alpha_deg)) / 2.0


# --------------------------------------------------------------------------------------------------
# the nine steps of section 3.3


def segment_length(a: np.ndarray, b: np.ndarray) -> float:
    """Step 3: |AB|."""
    return float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float)))


def segment_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Step 4: the angle of AB about the origin in the ground plane (degrees from +X, counter-clockwise)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    return float(np.degrees(np.arctan2(d[1], d[0])))


def construction_basis(a: np.ndarray, b: np.ndarray, tilt_deg: float, body_axis: np.ndarray) -> np.ndarray:
    """Steps 4–5 in 3D: columns e1 along AB, e2 the side C bulges to, e3 = e1 × e2.

    With tilt 0 the bulge is horizontal, away from the body's vertical axis (the thesis's plane with Z
    ignored); tilt 90 turns it upward (overhead). Deviation: we keep Z in the plane so height
    differences and tilted blows survive; for A, B level and tilt 0 it is the thesis's yaw rotation.
    """
    a = np.asarray(a, float)
    e1 = normalized(np.asarray(b, float) - a, fallback=np.array([0.0, -1.0, 0.0]))
    side = np.cross(UP, e1)
    if np.linalg.norm(side) < 1e-9:
        side = np.array([1.0, 0.0, 0.0])
    side = normalized(side)
    mid = 0.5 * (a + np.asarray(b, float))
    away = (mid - np.asarray(body_axis, float)) * [1.0, 1.0, 0.0]
    if away @ side < 0:
        side = -side
    up = normalized(UP - (UP @ e1) * e1, fallback=np.cross(e1, side))
    t = math.radians(tilt_deg)
    e2 = normalized(math.cos(t) * side + math.sin(t) * up)
    e2 = normalized(e2 - (e2 @ e1) * e1)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=1)


def to_plane(points: np.ndarray, a: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Step 5: coordinates in the construction plane with A at the origin and B at (|AB|, 0, 0)."""
    return (np.asarray(points, float) - a) @ basis


def middle_point(s: float, alpha_deg: float) -> np.ndarray:
    """Step 6: C in the plane, off the middle of AB by formula 3.3."""
    return np.array([s / 2.0, middle_offset(s, alpha_deg), 0.0])


def windup_point(offset_direction_plane: np.ndarray, sp: float) -> np.ndarray:
    """Step 7: A¹ = A moved by the wind-up offset Sp (formula 3.1) along a unit direction (plane coords)."""
    return sp * normalized(np.asarray(offset_direction_plane, float))


def spline_through(a1: np.ndarray, c: np.ndarray, b: np.ndarray) -> CubicSpline:
    """Step 8: a cubic spline through A¹, C, B, parametrised by chord length on u ∈ [0, 1]."""
    pts = np.stack([a1, c, b])
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    chords = np.maximum(chords, 1e-6)
    u = np.concatenate([[0.0], np.cumsum(chords)]) / chords.sum()
    return CubicSpline(u, pts, bc_type="natural")


def from_plane(local: np.ndarray, a: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Step 9: rotate plane coordinates back by the basis of step 4 (and add A)."""
    return np.asarray(a, float) + np.asarray(local, float) @ basis.T


@dataclass(frozen=True)
class StrikeCurve:
    """The result of the nine steps: the points, the construction plane and the spline (body frame)."""

    a: np.ndarray
    a1: np.ndarray
    c: np.ndarray
    b: np.ndarray
    length: float  # |AB|, step 3
    angle: float  # step 4, degrees
    basis: np.ndarray  # (3, 3), steps 4/5/9
    plane_spline: CubicSpline  # step 8, in plane coordinates
    arc_length: float  # length of the spline from A¹ to B, m
    u_of_share: PchipInterpolator  # spline parameter at a share of the arc length (monotone, C¹)
    origin: np.ndarray  # where the plane coordinates start: A (or A¹ for a chord from the wind-up)

    def __call__(self, u: np.ndarray, nu: int = 0) -> np.ndarray:
        """Points (or their ``nu``-th derivative in u) of the strike curve, body frame."""
        local = self.plane_spline(np.asarray(u, float), nu)
        return local @ self.basis.T + (self.origin if nu == 0 else 0.0)

    def at_share(self, share: np.ndarray) -> np.ndarray:
        """Points at shares of the arc length, so a timing law sets the hand's real speed."""
        return self(self.u_of_share(np.clip(share, 0.0, 1.0)))

    def unit_tangent(self, share: float) -> np.ndarray:
        return normalized(self(self.u_of_share(share), 1))


def build_strike_curve(
    a: np.ndarray,
    b: np.ndarray,
    alpha_deg: float,
    sp: float,
    windup_direction: np.ndarray,
    tilt_deg: float,
    body_axis: np.ndarray,
    chord_from_windup: bool = False,
) -> StrikeCurve:
    """Steps 1–9: A (stance hand), B (impact hand), α (3.3), Sp (3.1) along ``windup_direction`` (body frame).

    ``chord_from_windup`` measures steps 3–6 on A¹B instead of AB (step 7 first). Deviation, for the
    overhead only: its blow starts behind the shoulder, so the arc over the top must span A¹→B; on AB
    (stance → impact, short and rising) C would bulge backward instead of over the head.
    """
    a = np.asarray(a, float)  # step 1
    b = np.asarray(b, float)  # step 2 (B placed by end_point, formula 3.2)
    a1_world = a + sp * normalized(np.asarray(windup_direction, float))  # step 7's point, in world terms
    origin = a1_world if chord_from_windup else a
    s = segment_length(origin, b)  # step 3
    angle = segment_angle(origin, b)  # step 4
    basis = construction_basis(origin, b, tilt_deg, body_axis)
    b_local = to_plane(b, origin, basis)  # step 5: (s, 0, 0)
    c_local = middle_point(s, alpha_deg)  # step 6
    if chord_from_windup:
        a1_local = np.zeros(3)
    else:
        a1_local = windup_point(to_plane(a + windup_direction, a, basis), sp)  # step 7
    spline = spline_through(a1_local, c_local, b_local)  # step 8
    u = np.linspace(0.0, 1.0, ARC_SAMPLES)
    seg = np.linalg.norm(np.diff(spline(u), axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = max(float(arc[-1]), 1e-9)
    share = arc / total
    keep = np.concatenate([[True], np.diff(share) > 1e-12])  # strictly increasing knots for the inverse
    return StrikeCurve(
        a=a,
        a1=from_plane(a1_local, origin, basis),  # step 9
        c=from_plane(c_local, origin, basis),
        b=from_plane(b_local, origin, basis),
        length=s,
        angle=angle,
        basis=basis,
        plane_spline=spline,
        arc_length=total,
        u_of_share=PchipInterpolator(share[keep], u[keep]),
        origin=origin,
    )


# --------------------------------------------------------------------------------------------------
# blow types


@dataclass(frozen=True)
class StrikeShape:
    """What makes a blow type; vectors are (out, back, up) in the body frame for the striking side."""

    tilt: float  # degrees: construction plane tilt (0 level bulge, 90 upward bulge)
    windup: tuple[float, float, float]  # direction of the wind-up offset from A
    stance_handle: tuple[float, float, float]  # where the handle points in the stance
    # where the elbow points at stance, wind-up end, impact, follow-through end
    poles: tuple[tuple[float, float, float], ...]
    follow_turn: float  # degrees: most the follow-through sweeps on round the shoulder
    windup_gain: float  # multiplies Sp (formula 3.1): i is "the deviation for the wanted strike position"
    chord_from_windup: bool  # steps 3–6 on A¹B (the blow starts behind the shoulder) rather than AB


SHAPES: dict[str, StrikeShape] = {
    # a level arc at chest height from behind the striking shoulder around to the front
    "side_swing": StrikeShape(
        tilt=10.0,
        windup=(0.55, 0.8, 0.15),
        stance_handle=(0.3, -0.5, 0.8),
        poles=((0.5, 0.3, -0.8), (0.5, 0.2, -0.7), (0.6, 0.2, -0.6), (0.3, 0.0, -0.9)),
        # 75 stopped a fast spin's tip so short after the blow that the wrist's jerk peaked at 1.0-1.24·10⁴ m/s³
        # (over the report's 10⁴) on turns behind; 85 passes five of the seven. The stop's first jerk grows as
        # rate³ / follow_turn² (head_path._slowing); this is also the thesis hand path's follow-through sweep
        follow_turn=85.0,
        windup_gain=1.0,
        chord_from_windup=False,
    ),
    # the hand goes up behind the shoulder, then whips forward and down over the top
    "overhead": StrikeShape(
        tilt=80.0,
        windup=(0.1, 0.6, 0.8),
        stance_handle=(0.3, -0.5, 0.8),
        poles=((0.5, 0.3, -0.8), (0.7, -0.4, 0.3), (0.5, 0.2, -0.6), (0.4, 0.2, -0.8)),
        follow_turn=100.0,
        windup_gain=1.6,
        chord_from_windup=True,
    ),
}


def body_vector(out_back_up: tuple[float, float, float] | np.ndarray, side: str) -> np.ndarray:
    """(out, back, up) → body-frame xyz; out is −X for the right side (the fighter's left is +X)."""
    v = np.asarray(out_back_up, float)
    out_sign = -1.0 if side == "r" else 1.0
    return np.stack([out_sign * v[..., 0], v[..., 1], v[..., 2]], axis=-1)


STANCE_HAND = (0.21, -0.5, -0.39)  # (out, back, up) × arm length from the shoulder: the attacking stance
GUARD_HAND = (-0.09, -0.54, -0.32)  # off hand: in front of the chest, a little inward


def stance_hand(shoulder: np.ndarray, arm_length: float, side: str) -> np.ndarray:
    """The striking hand's stance position A: raised in front of the striking shoulder, elbow bent."""
    return np.asarray(shoulder, float) + arm_length * body_vector(STANCE_HAND, side)


def guard_hand(shoulder: np.ndarray, arm_length: float, side: str) -> np.ndarray:
    """The off hand's guard position in front of the chest (the thesis's shield hand barely moves)."""
    return np.asarray(shoulder, float) + arm_length * body_vector(GUARD_HAND, side)


def end_point(
    shoulder: np.ndarray,
    target_base: np.ndarray,
    half_height: float,
    k: float,
    target_radius: float,
    weapon_reach: float,
    min_reach: float,
    max_reach: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Step 2: B, where the hand is at the impact, and E, the aimed point on the target's surface.

    E sits at formula 3.2's height on the capsule's side facing the shoulder (a height above the straight
    side puts it off the capsule; the head-first planner holds it to the side, ``solvers.head_first.on_target``);
    B lies on the line shoulder→E, ``weapon_reach`` (grip + handle + chain + head) short of it, within the arm's reach.
    Returns (B, E, shortfall) with shortfall > 0 when even the full reach stops short of E.
    """
    s = np.asarray(shoulder, float)
    base = np.asarray(target_base, float)
    aim_z = base[2] + half_height + end_point_height(half_height, k)
    toward = (s - base) * [1.0, 1.0, 0.0]
    horiz = normalized(toward, fallback=np.array([0.0, 1.0, 0.0]))
    e = np.array([base[0], base[1], aim_z]) + target_radius * horiz
    d = e - s
    dist = float(np.linalg.norm(d))
    u = normalized(d, fallback=np.array([0.0, -1.0, 0.0]))
    want = dist - weapon_reach
    hand = float(np.clip(want, min_reach, max_reach))
    return s + hand * u, e, max(want - max_reach, 0.0)


# --------------------------------------------------------------------------------------------------
# timing


def _hermite(tau: np.ndarray, p0: np.ndarray, m0: np.ndarray, p1: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """Cubic Hermite on τ ∈ [0, 1] (tangents per unit τ); value arrays broadcast over trailing dims."""
    t = np.asarray(tau, float)[..., None] if np.ndim(p0) else np.asarray(tau, float)
    t2, t3 = t * t, t * t * t
    return (2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * m1


def strike_progress(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Share of the strike curve covered at strike time share τ, and its rate: s = aτ² + bτ³.

    s(0) = 0, s'(0) = 0 (the wind-up ends at rest), s(1) = 1, speed peaks at τ = SPEED_PEAK.
    """
    b = 1.0 / (1.0 - 3.0 * SPEED_PEAK)
    a = 1.0 - b
    t = np.asarray(tau, float)
    return a * t * t + b * t * t * t, 2 * a * t + 3 * b * t * t


def sweep_angle(tau: np.ndarray, rate: float, total: float) -> np.ndarray:
    """Angle swept by τ ∈ [0, 1]: starts at ``rate`` (per unit τ), ends at rest at ``total``, never turns back.

    A cubic Hermite is monotone while rate <= 3·total; beyond that (a short sweep after a fast blow)
    total·(1 − (1 − τ)^n) with n = rate/total keeps the start rate and still ends at rest.
    """
    t = np.clip(np.asarray(tau, float), 0.0, 1.0)
    if total <= 0.0:
        return np.zeros_like(t)
    if rate <= 3.0 * total:
        return _hermite(t, 0.0, rate, total, 0.0)
    return total * (1.0 - (1.0 - t) ** (rate / total))


def _integrate_sweep(start: np.ndarray, axes: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Directions (N, 3) from ``start`` turned step by step about ``axes`` (the mean of each step's two,
    made ⟂ to the current direction). Plain floats: 64 steps on 3-vectors, numpy's call cost would dominate."""
    ux, uy, uz = (float(v) for v in start)
    out = [(ux, uy, uz)]
    ax_list = axes.tolist()
    for k, step in enumerate(steps.tolist(), start=1):
        (ax0, ay0, az0), (ax1, ay1, az1) = ax_list[k - 1], ax_list[k]
        ax, ay, az = 0.5 * (ax0 + ax1), 0.5 * (ay0 + ay1), 0.5 * (az0 + az1)
        d = ax * ux + ay * uy + az * uz
        ax, ay, az = ax - d * ux, ay - d * uy, az - d * uz
        n = math.sqrt(ax * ax + ay * ay + az * az) or 1e-12
        ax, ay, az = ax / n, ay / n, az / n
        c, s = math.cos(step), math.sin(step)
        cx, cy, cz = ay * uz - az * uy, az * ux - ax * uz, ax * uy - ay * ux  # axis × u (u ⟂ axis)
        ux, uy, uz = ux * c + cx * s, uy * c + cy * s, uz * c + cz * s
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / n, uy / n, uz / n
        out.append((ux, uy, uz))
    return np.array(out)


def around_body(p0: np.ndarray, p1: np.ndarray, tau: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """From rest at ``p0`` to rest at ``p1`` (smoothstep in τ) round the body's vertical axis, not through it.

    Radius, height and azimuth about the axis are eased together; the shorter way round is taken unless
    it crosses the back (azimuth ±180° from the front, −Y), so the hand never passes behind the fighter.
    """
    c = np.asarray(centre, float)
    r0, r1 = np.asarray(p0, float)[:2] - c, np.asarray(p1, float)[:2] - c
    az0, az1 = math.atan2(r0[0], -r0[1]), math.atan2(r1[0], -r1[1])  # from −Y, left (+X) positive
    d = (az1 - az0 + math.pi) % (2.0 * math.pi) - math.pi
    if not -math.pi <= az0 + d <= math.pi:  # the short way passes behind: go round the front instead
        d -= math.copysign(2.0 * math.pi, d)
    x = np.clip(np.asarray(tau, float), 0.0, 1.0)
    s = x * x * (3.0 - 2.0 * x)
    rad = np.linalg.norm(r0) + s * (np.linalg.norm(r1) - np.linalg.norm(r0))
    az = az0 + s * d
    z = p0[2] + s * (p1[2] - p0[2])
    return np.stack([c[0] + rad * np.sin(az), c[1] - rad * np.cos(az), z], axis=-1)


def body_push(points: np.ndarray, centre: np.ndarray, radius: float, width: float, z_range: tuple) -> np.ndarray:
    """Push points out of a vertical cylinder round the torso, smoothly (C¹), so paths stay C¹.

    r' = R + w·g((r − R)/w) with g(x) = (x + 1)²/4 on [−1, 1]: identity beyond R + w, never inside R.
    The push fades in and out over z with a smoothstep so the map stays C¹ in z as well.
    """
    p = np.asarray(points, float)
    rel = p[..., :2] - centre
    r = np.linalg.norm(rel, axis=-1)
    x = np.clip((r - radius) / width, -1.0, 1.0)
    pushed = np.where(r >= radius + width, r, radius + width * (x + 1.0) ** 2 / 4.0)
    z0, z1, fade = z_range
    lo = np.clip((p[..., 2] - (z0 - fade)) / fade, 0.0, 1.0)
    hi = np.clip(((z1 + fade) - p[..., 2]) / fade, 0.0, 1.0)
    w = (lo * lo * (3 - 2 * lo)) * (hi * hi * (3 - 2 * hi))
    new_r = r + w * (pushed - r)
    direction = normalized(np.concatenate([rel, np.zeros((*rel.shape[:-1], 1))], axis=-1), fallback=[0.0, -1.0, 0.0])
    out = p.copy()
    out[..., :2] = centre + direction[..., :2] * new_r[..., None]
    return out


@dataclass(frozen=True)
class HandTrajectory:
    """The striking hand's planned motion, sampled per frame (body frame), plus the curve that shaped it."""

    positions: np.ndarray  # (F, 3) wrist (hand bone head)
    velocities: np.ndarray  # (F, 3) m/s
    rotations: np.ndarray  # (F, 3, 3) wanted hand orientation
    handle_directions: np.ndarray  # (F, 3) where the handle should point
    poles: np.ndarray  # (F, 3) elbow pole points
    phases: Phases
    curve: StrikeCurve
    aim_point: np.ndarray  # E, the point on the target the head should reach
    follow_point: np.ndarray  # D, where the follow-through ends
    shortfall: float  # m the full reach falls short of E (0 when reachable)
    position_at: Callable[[np.ndarray], np.ndarray]  # continuous path (times in s → (…, 3))


def _phase_function(
    phases: Phases,
    a: np.ndarray,
    curve: StrikeCurve,
    pivot: np.ndarray,
    min_reach: float,
    max_reach: float,
    limits: tuple[float, float],
    push: Callable[[np.ndarray], np.ndarray],
    max_turn: float,
    level: bool,
    body_centre: np.ndarray,
    azimuth: Callable[[np.ndarray], np.ndarray],
) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray]:
    """The whole path as a function of time: wind-up, strike, follow-through, recovery (C¹ joins).

    ``level`` picks the follow-through's sweep axis: vertical (a level blow) or across the body.
    """
    t0, ts, ti, tf, te = phases.times
    t_wind, t_strike, t_follow, t_rec = ts - t0, ti - ts, tf - ti, te - tf
    _, rate_end = strike_progress(np.array(1.0))
    v_b = curve.unit_tangent(1.0) * curve.arc_length * float(rate_end) / t_strike  # impact velocity, m/s
    # follow-through: keep sweeping round the shoulder, slowing to rest. The sweep axis starts as the
    # impact's angular velocity (so velocity is continuous: at angle 0 only the axis's value matters)
    # and turns toward the blow plane's normal, so a level blow stays level and an overhead one drops.
    rel = curve.b - pivot
    r_b = float(np.linalg.norm(rel))
    rhat = rel / r_b
    r_dot = float(v_b @ rhat)
    omega = np.cross(rhat, v_b - r_dot * rhat) / r_b
    w = float(np.linalg.norm(omega))
    axis0 = omega / w if w > 1e-9 else normalized(np.cross(rhat, UP), fallback=[1.0, 0.0, 0.0])
    # the blow type's own sweep axis: vertical for a level blow, across the body for a vertical one
    normal = UP.copy() if level else normalized(np.cross(UP, rhat), fallback=np.array([1.0, 0.0, 0.0]))
    normal = normal * (1.0 if normal @ axis0 >= 0 else -1.0)
    normal = normalized(normal - (normal @ rhat) * rhat, fallback=axis0)  # keep the sweep off the radius
    r_d = float(np.clip(FOLLOW_RADIUS_SHARE * r_b, min_reach, max_reach))
    r_lo, r_hi = limits  # the follow-through may reach a little past the impact's extension, not past these

    # the sweep as a curve of the swept angle: its direction turns with angular velocity along an axis
    # that blends from the impact's to the blow's own over the first AXIS_BLEND; integrating it (not
    # rotating by the total angle about a moving axis) keeps the speed r·dφ/dt, with no surge
    wanted = min(t_follow * w / 2.0, max_turn)
    grid = np.linspace(0.0, max(wanted, 1e-9), SWEEP_SAMPLES)
    x = np.clip(grid / AXIS_BLEND, 0.0, 1.0)
    blend = (x * x * (3 - 2 * x))[:, None]
    axes = normalized((1.0 - blend) * axis0 + blend * normal, fallback=normal)
    dirs = _integrate_sweep(rhat, axes, np.diff(grid))
    direction_at = CubicSpline(grid, dirs)
    # linear slowing would cover half of w·T; less if that carries the hand round past the chest's side
    ends = pivot + r_d * dirs
    ok = np.abs(azimuth(ends - np.array([*body_centre, 0.0]))) <= FOLLOW_MAX_AZIMUTH
    last = int(np.argmin(ok)) - 1 if not ok.all() else SWEEP_SAMPLES - 1
    turn = float(grid[max(last, 0)])
    turn = max(turn, min(wanted, FOLLOW_MIN_TURN))  # never stop dead at the impact
    m = w * t_follow  # angular rate at the impact, per unit τ

    def follow(tau: np.ndarray) -> np.ndarray:
        phi = sweep_angle(tau, m, turn)
        r = np.clip(_hermite(tau, r_b, r_dot * t_follow, r_d, 0.0), r_lo, r_hi)
        return pivot + r[..., None] * normalized(direction_at(phi))

    d_point = follow(np.array([1.0]))[0]

    def position(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        out = np.empty((*t.shape, 3))
        wind = t < ts
        strike = (t >= ts) & (t < ti)
        foll = (t >= ti) & (t < tf)
        rec = t >= tf
        tau = np.clip((t[wind] - t0) / t_wind, 0.0, 1.0)
        out[wind] = around_body(a, curve.a1, tau, body_centre)
        s, _ = strike_progress((t[strike] - ts) / t_strike)
        out[strike] = curve.at_share(s)
        out[foll] = follow((t[foll] - ti) / t_follow)
        if t_rec > 0:
            tau = np.clip((t[rec] - tf) / t_rec, 0.0, 1.0)
            out[rec] = around_body(d_point, a, tau, body_centre)
        else:
            out[rec] = d_point
        return push(out)

    return position, d_point


def hand_rotation(y_world: np.ndarray, h_world: np.ndarray, h_local: np.ndarray) -> np.ndarray:
    """Rotations (…, 3, 3) taking the local handle axis exactly to ``h_world`` and local +Y toward ``y_world``.

    The handle's direction is what the blow needs; the hand's own axis only says which way the fist
    turns about it (the wrist limits in limbs.py then decide how much of it the hand can follow).
    """
    y_l = np.array([0.0, 1.0, 0.0])
    h_l = normalized(np.asarray(h_local, float))
    y_perp = y_l - (y_l @ h_l) * h_l
    y_perp = normalized(y_perp if np.linalg.norm(y_perp) > 1e-6 else np.cross(h_l, [1.0, 0.0, 0.0]))
    local = np.stack([h_l, y_perp, np.cross(h_l, y_perp)], axis=-1)
    h = normalized(h_world)
    y = y_world - np.sum(y_world * h, axis=-1, keepdims=True) * h
    bad = np.linalg.norm(y, axis=-1, keepdims=True) < 1e-6
    alt = np.cross(h, UP)
    alt = np.where(np.linalg.norm(alt, axis=-1, keepdims=True) > 1e-6, alt, np.cross(h, [1.0, 0.0, 0.0]))
    y = normalized(np.where(bad, alt, y))
    world = np.stack([h, y, np.cross(h, y)], axis=-1)
    return world @ local.T


def _envelope(t: np.ndarray, rise_end: float, fall_start: float, fall_end: float) -> np.ndarray:
    """0 → 1 by ``rise_end``, 1 until ``fall_start``, back to 0 at ``fall_end`` (smoothsteps)."""

    def smooth(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0.0, 1.0)
        return x * x * (3 - 2 * x)

    up = smooth(t / max(rise_end, 1e-9))
    if fall_end > fall_start:
        down = 1.0 - smooth((t - fall_start) / (fall_end - fall_start))
    else:
        down = np.ones_like(t)
    return up * down


@dataclass(frozen=True)
class ArmSetup:
    """The striking arm's measures (m) and the hand's handle axis (hand-local unit vector)."""

    length: float  # shoulder → wrist with the arm straight
    min_reach: float  # nearest the wrist comes to the shoulder at the impact
    max_reach: float  # farthest it reaches at the impact (a little short of straight)
    limit_min: float  # nearest the wrist can come at all (the elbow's flexion limit)
    limit_max: float  # farthest it can reach at all (the arm all but straight)
    weapon_reach: float  # wrist → grip → handle → chain → head's far side
    handle_axis_local: np.ndarray  # the handle's direction in the hand bone's frame


@dataclass(frozen=True)
class AimTarget:
    """The target capsule in the body frame."""

    base: np.ndarray  # (3,) capsule base on the ground
    half_height: float  # h of formula 3.2
    radius: float


@dataclass(frozen=True)
class BodyCylinder:
    """A vertical cylinder round the torso that hand paths are pushed out of (body frame)."""

    centre: np.ndarray  # (2,) axis position on the ground
    radius: float  # torso radius + hand clearance
    z_range: tuple[float, float]  # from the hips to the shoulders


def hand_trajectory(
    params: StrikeParams,
    phases: Phases,
    shoulder_path: np.ndarray,
    arm: ArmSetup,
    target: AimTarget,
    body: BodyCylinder,
    chest_yaw: np.ndarray | None = None,
    stepping: bool = False,
) -> HandTrajectory:
    """Plan the striking hand over all frames (body frame).

    ``shoulder_path`` (F, 3) is the striking shoulder after the torso turn and ``chest_yaw`` (F,) that
    turn (radians, left positive): the wind-up, the stance handle and the elbow poles are set relative
    to the turned chest, and the follow-through ends in front of it. ``stepping``: the feet step before
    the blow (a lunge or step back), so the wind-up is measured from the shoulder at the strike's start.
    """
    side = params.strike_side
    shape = SHAPES[params.strike_type]
    shoulder_path = np.asarray(shoulder_path, float)
    frames = phases.frame_count
    yaw = np.zeros(frames) if chest_yaw is None else np.asarray(chest_yaw, float)
    a = stance_hand(shoulder_path[0], arm.length, side)
    pivot = shoulder_path[phases.impact]
    b, e, shortfall = end_point(
        pivot,
        target.base,
        target.half_height,
        params.k,
        target.radius,
        arm.weapon_reach,
        arm.min_reach,
        arm.max_reach,
    )
    sp = shape.windup_gain * start_offset(params.windup_deviation, params.windup_scale, params.quality)
    windup_dir = yaw_vectors(body_vector(shape.windup, side), yaw[phases.strike_start])
    centre = np.asarray(body.centre, float)
    axis_point = np.array([centre[0], centre[1], 0.0])
    # a stepping blow (lunge, step back): the wind-up is the stance hand drawn back from where the shoulder
    # is when the blow starts, carried there by the step, the crouch and the torso's twist (in a lunge, a
    # wind-up point set from the frame-0 shoulder brought the hand within 8 cm of it and spun the forearm).
    # Only then: in place the shoulder moves by the twist alone, and measuring from it made in-place blows
    # land worse (bench_aim 66/72 against 71/72)
    carried = shoulder_path[phases.strike_start] - shoulder_path[0] if stepping else np.zeros(3)
    a_strike = a + carried
    curve = build_strike_curve(
        a_strike, b, params.alpha, sp, windup_dir, shape.tilt, axis_point, chord_from_windup=shape.chord_from_windup
    )

    def push(p: np.ndarray) -> np.ndarray:
        return body_push(p, centre, body.radius, 0.5 * body.radius, (*body.z_range, 0.1))

    yaw_end = float(yaw[phases.follow_end])

    def azimuth(v: np.ndarray) -> np.ndarray:
        ang = np.arctan2(v[..., 0], -v[..., 1]) - yaw_end  # from −Y, left (+X) positive
        return np.arctan2(np.sin(ang), np.cos(ang))

    position_at, d_point = _phase_function(
        phases,
        a,
        curve,
        pivot,
        arm.min_reach,
        arm.max_reach,
        (arm.limit_min, arm.limit_max),
        push,
        math.radians(shape.follow_turn),
        shape.tilt < 45.0,
        centre,
        azimuth,
    )
    fps = phases.fps
    t = np.arange(frames) / fps
    positions = position_at(t)
    velocities = np.gradient(positions, 1.0 / fps, axis=0) if frames > 1 else np.zeros_like(positions)

    # wanted orientation: the handle outward from the shoulder, lagging the hand a little as the head
    # does when it is pulled round; the fist's own axis toward shoulder→hand (the forearm's way)
    radial = normalized(positions - shoulder_path)
    vmax = max(float(np.linalg.norm(velocities, axis=1).max()), 1e-6)
    swing = normalized(radial - HANDLE_LAG * velocities / vmax)
    stance_dir = yaw_vectors(normalized(body_vector(shape.stance_handle, side)), yaw)
    _, ts, _, tf, te = phases.times
    beta = _envelope(t, 0.5 * ts, tf, te)[:, None]
    handle = normalized((1.0 - beta) * stance_dir + beta * swing)
    # the fist's own axis leads along the swing (a forehand: forearm across, handle outward); at rest,
    # with no swing to follow, it points down the arm
    speed = np.linalg.norm(velocities, axis=1, keepdims=True)
    lead = normalized(velocities + (0.05 * vmax) * radial * (speed < 0.05 * vmax))
    rotations = hand_rotation(lead, handle, np.asarray(arm.handle_axis_local, float))

    poles = elbow_poles(params, phases, shoulder_path, positions, arm.length, yaw)
    return HandTrajectory(
        positions=positions,
        velocities=velocities,
        rotations=rotations,
        handle_directions=handle,
        poles=poles,
        phases=phases,
        curve=curve,
        aim_point=e,
        follow_point=d_point,
        shortfall=shortfall,
        position_at=position_at,
    )


def elbow_poles(
    params: StrikeParams,
    phases: Phases,
    shoulders: np.ndarray,
    hands: np.ndarray,
    arm_length: float,
    chest_yaw: np.ndarray | None = None,
) -> np.ndarray:
    """Pole points (F, 3) for the striking elbow: the blow type's pole directions over the phases, turned
    with the chest and about the shoulder→hand line by ``elbow_pole_offset``."""
    shape = SHAPES[params.strike_type]
    p = [body_vector(v, params.strike_side) for v in shape.poles]
    keys = np.stack([p[0], p[1], p[2], p[3], p[0]])
    t = np.arange(phases.frame_count) / phases.fps
    direction = normalized(phase_curve(phases, keys, t))
    if chest_yaw is not None:
        direction = yaw_vectors(direction, chest_yaw)
    axis = normalized(hands - shoulders)
    angle = np.full(len(t), math.radians(params.elbow_pole_offset))
    if params.strike_side == "l":
        angle = -angle
    direction = rodrigues(direction, axis, angle)
    mid = 0.5 * (shoulders + hands)
    return mid + 0.5 * arm_length * direction
