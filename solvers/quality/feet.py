"""Quality metrics of the legs and feet: slide, ground penetration, knee and ankle angles, balance.

All in the solve frame (metres, +Z up, ground z = 0) on a posed rig (``rig.Pose`` from forward
kinematics, frames leading). The sole is modelled by five contact points per foot taken from the rest
pose and projected to the ground (the rest pose stands on z = 0): heel inner/outer on the foot bone,
ball inner/outer and toe tip on the ball (toe) bone, so a foot rolled onto its ball keeps its ball
points where they were. Each metric comes with the threshold a pose must meet (module constants).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..geometry import SIDES, UP
from ..legs import leg_geometry
from ..rig import Pose, Rig
from .pose import KNEE_RANGE
from .pose import knee_angles as _knee_hinge

__all__ = [
    "ANKLE_FLEX_RANGE",
    "ANKLE_OFF_AXIS_LIMIT",
    "COM_STANCE_LIMIT",
    "COM_STEP_LIMIT",
    "CONTACT_HEIGHT",
    "KNEE_FLEX_RANGE",
    "KNEE_OFF_AXIS_LIMIT",
    "PENETRATION_LIMIT",
    "SEGMENT_MASS_SHARES",
    "SLIDE_LIMIT",
    "FeetReport",
    "SlideSpan",
    "ankle_angles",
    "centre_of_mass",
    "com_outside_support",
    "feet_report",
    "foot_slide",
    "foot_points",
    "foot_slide_spans",
    "ground_penetration",
    "knee_flexion",
    "plant_spans",
    "sole_points",
    "sole_positions",
    "support_distance",
]

SLIDE_LIMIT = 0.005  # m: a planted contact point may drift this much over its plant (below a shoe's give)
PENETRATION_LIMIT = 0.001  # m: no sole point deeper than this below the ground
KNEE_FLEX_RANGE = KNEE_RANGE  # deg (0, 150), quality.pose's: negative = hyperextension (bent backwards)
KNEE_OFF_AXIS_LIMIT = 5.0  # deg: a knee turning off its hinge axis (sideways bend or twist) beyond this
ANKLE_FLEX_RANGE = (-45.0, 50.0)  # deg about the hinge: dorsiflexion to 45 (weight-bearing lunge norms reach
#   35–45°), plantarflexion to 50
ANKLE_OFF_AXIS_LIMIT = 30.0  # deg: inversion/eversion and twist of the foot against the shin together
COM_STANCE_LIMIT = 0.02  # m: with both feet down the CoM's ground point stays over the support (static)
COM_STEP_LIMIT = 0.30  # m: with one foot in the air the CoM may lead the support foot (a step is a controlled
#   fall the landing foot catches): a step moves the body up to half the deepest stance (0.38 m on the
#   built-in fighter), ~86 % of it before touch-down, less the support foot's own length
CONTACT_HEIGHT = 0.005  # m: a sole point this close to the ground touches it
HEEL_BACK_SHARE = 0.3  # the heel point sits this share of ankle→ball behind the ankle (no heel bone)
HEEL_HALF_WIDTH_SHARE = 0.15  # half the heel's width, share of the ankle→toe length
BALL_HALF_WIDTH_SHARE = 0.2  # half the ball's width, share of the ankle→toe length
HEEL_UP_HEIGHT = 0.01  # m: a heel this high is up (a foot may turn on its ball); twice CONTACT_HEIGHT, so a heel
#   flickering just off the ground does not split a plant into pieces measured on their own

# Segment masses as shares of the body (Dempster via Winter, "Biomechanics and Motor Control of Human
# Movement", table 4.1): head+neck 8.1 %, trunk 49.7 %, upper arm 2.8 %, forearm 1.6 %, hand 0.6 %,
# thigh 10 %, shank 4.65 %, foot 1.45 %; the trunk is split over pelvis and spine bones.
SEGMENT_MASS_SHARES: dict[str, float] = {
    "head": 0.069,
    "neck": 0.012,
    "pelvis": 0.142,
    "spine_01": 0.120,
    "spine_02": 0.120,
    "spine_03": 0.115,
    **{f"upperarm_{s}": 0.028 for s in SIDES},
    **{f"lowerarm_{s}": 0.016 for s in SIDES},
    **{f"hand_{s}": 0.006 for s in SIDES},
    **{f"thigh_{s}": 0.100 for s in SIDES},
    **{f"calf_{s}": 0.0465 for s in SIDES},
    **{f"foot_{s}": 0.0145 for s in SIDES},
}


@dataclass(frozen=True)
class SolePoints:
    """Per side: contact points in the foot bone's rest frame and in the ball bone's rest frame."""

    foot_bone: tuple[int, int]  # bone index per side [left, right]
    ball_bone: tuple[int, int]
    on_foot: np.ndarray  # (2, 2, 3): heel inner, heel outer, relative to the foot head, foot rest frame
    on_ball: np.ndarray  # (2, 3, 3): ball inner, ball outer, toe tip, relative to the ball head


def sole_points(rig: Rig) -> SolePoints:
    """The five sole contact points of each foot, from the rest pose projected to the ground (z = 0)."""
    on_foot, on_ball, feet, balls = [], [], [], []
    for side in SIDES:
        fi, bi = rig.index(f"foot_{side}"), rig.index(f"ball_{side}")
        ankle, ball, toe = rig.heads[fi], rig.heads[bi], rig.tails[bi]
        fwd = (ball - ankle) * [1.0, 1.0, 0.0]
        length = float(np.linalg.norm((toe - ankle)[:2]))
        if np.linalg.norm(fwd) < 1e-6 or length < 1e-6:
            raise ValueError(f"rig foot '{side}': the ball must lie ahead of the ankle on the ground plane")
        fwd = fwd / np.linalg.norm(fwd)
        lateral = np.cross(fwd, UP)  # points to the character's right for a foot along −Y
        heel = np.array([ankle[0], ankle[1], 0.0]) - HEEL_BACK_SHARE * np.linalg.norm((ball - ankle)[:2]) * fwd
        ball_g = np.array([ball[0], ball[1], 0.0])
        hw, bw = HEEL_HALF_WIDTH_SHARE * length, BALL_HALF_WIDTH_SHARE * length
        heels = np.stack([heel - hw * lateral, heel + hw * lateral])
        fronts = np.stack([ball_g - bw * lateral, ball_g + bw * lateral, np.array([toe[0], toe[1], 0.0])])
        on_foot.append((heels - ankle) @ rig.rest_rotations[fi])
        on_ball.append((fronts - ball) @ rig.rest_rotations[bi])
        feet.append(fi)
        balls.append(bi)
    return SolePoints((feet[0], feet[1]), (balls[0], balls[1]), np.stack(on_foot), np.stack(on_ball))


SOLE_HEELS, SOLE_BALLS = (0, 1), (2, 3)  # sole_positions' points per foot: heel ×2, ball ×2, then the toe tip


def sole_positions(rig: Rig, pose: Pose) -> np.ndarray:
    """World positions (F, 2, 5, 3) of each foot's sole points: heel ×2, ball ×2, toe."""
    sp = sole_points(rig)
    out = []
    for k in range(2):
        f, b = sp.foot_bone[k], sp.ball_bone[k]
        heel = pose.heads[..., f, None, :] + np.einsum("...ij,pj->...pi", pose.rotations[..., f, :, :], sp.on_foot[k])
        front = pose.heads[..., b, None, :] + np.einsum("...ij,pj->...pi", pose.rotations[..., b, :, :], sp.on_ball[k])
        out.append(np.concatenate([heel, front], axis=-2))
    return np.stack(out, axis=-3)


def plant_spans(planted: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a (F,) mask as (start, stop) frame ranges, stop exclusive."""
    p = np.asarray(planted, dtype=bool).reshape(-1)
    edges = np.diff(np.concatenate([[0], p.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


@dataclass(frozen=True)
class SlideSpan:
    """One plant of one foot and how far its contact points drifted over it (m)."""

    foot: int
    start: int
    stop: int  # exclusive
    slide: float


def foot_slide_spans(
    points: np.ndarray, planted: np.ndarray, in_contact: np.ndarray | None = None, *, turn_on_ball: bool = False
) -> list[SlideSpan]:
    """Per plant span: the largest horizontal distance of a touching contact point from where it first touched.

    ``points`` (F, 2, P, 3), ``planted`` (F, 2); ``in_contact`` (F, 2, P) says which points touch
    (default: within CONTACT_HEIGHT of the ground), so a heel that lifts is not counted as sliding.

    With ``turn_on_ball`` the points are :func:`sole_positions`' five, and a foot with its heel up (both
    heel points over HEEL_UP_HEIGHT) may turn on its ball (a pivot, issue 16): then only the ball's centre
    (between the ball points) must stay, over the whole plant, and the points count from where they touch
    anew once the heel is down again. A flat foot that swivels still slides.
    """
    pts = np.asarray(points, dtype=float)
    plant = np.asarray(planted, dtype=bool)
    if pts.ndim != 4 or pts.shape[1] != 2 or pts.shape[-1] != 3 or plant.shape != pts.shape[:2]:
        raise ValueError(f"points must be (F, 2, P, 3) and planted (F, 2); got {pts.shape} and {plant.shape}")
    if turn_on_ball and pts.shape[2] != len(SOLE_HEELS) + len(SOLE_BALLS) + 1:
        raise ValueError(f"turn_on_ball: points must be sole_positions' five per foot; got {pts.shape[2]}")
    touch = pts[..., 2] <= CONTACT_HEIGHT if in_contact is None else np.asarray(in_contact, dtype=bool)
    spans = []
    for foot in range(2):
        for start, stop in plant_spans(plant[:, foot]):
            xy = pts[start:stop, foot, :, :2]
            on = touch[start:stop, foot]
            if not turn_on_ball:
                spans.append(SlideSpan(foot, start, stop, _drift(xy, on)))
                continue
            flat = (pts[start:stop, foot, SOLE_HEELS, 2] <= HEEL_UP_HEIGHT).any(axis=-1)  # the whole sole holds
            slide = max((_drift(xy[a:b], on[a:b]) for a, b in plant_spans(flat)), default=0.0)
            ball = xy[:, SOLE_BALLS].mean(axis=1, keepdims=True)
            slide = max(slide, _drift(ball, on[:, SOLE_BALLS].any(axis=-1, keepdims=True)))
            spans.append(SlideSpan(foot, start, stop, slide))
    return spans


def _drift(xy: np.ndarray, on: np.ndarray) -> float:
    """The largest distance of a point (xy (n, P, 2)) from where it first touched (on (n, P)), while touching."""
    first = np.argmax(on, axis=0)  # first touching frame of each point (0 if it never touches)
    ref = xy[first, np.arange(xy.shape[1])]
    drift = np.linalg.norm(xy - ref, axis=-1)
    return float(np.max(np.where(on, drift, 0.0), initial=0.0))


def foot_slide(
    points: np.ndarray, planted: np.ndarray, in_contact: np.ndarray | None = None, *, turn_on_ball: bool = False
) -> float:
    """The worst slide over all plant spans (m); threshold SLIDE_LIMIT (``turn_on_ball``: foot_slide_spans)."""
    return max((s.slide for s in foot_slide_spans(points, planted, in_contact, turn_on_ball=turn_on_ball)), default=0.0)


def ground_penetration(points: np.ndarray) -> float:
    """How far the lowest point is below z = 0 (m, 0 if none is); threshold PENETRATION_LIMIT."""
    z = np.asarray(points, dtype=float)[..., 2]
    return float(max(0.0, -np.min(z, initial=0.0)))


def foot_points(rig: Rig, pose: Pose, soles: np.ndarray | None = None) -> np.ndarray:
    """Sole points plus foot and ball bone heads and tails, (F, 2, 9, 3): everything that could dig in.
    ``soles``: :func:`sole_positions` of the same pose, where the caller has them already."""
    soles = sole_positions(rig, pose) if soles is None else soles
    bones = []
    for side in SIDES:
        f, b = rig.index(f"foot_{side}"), rig.index(f"ball_{side}")
        bones.append(
            np.stack([pose.heads[..., f, :], pose.tails[..., f, :], pose.heads[..., b, :], pose.tails[..., b, :]], -2)
        )
    return np.concatenate([soles, np.stack(bones, axis=-3)], axis=-2)


def _twist_swing(basis: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed twist about unit ``axis`` and unsigned swing off it (radians) of rotations (…, 3, 3).

    Swing-twist split q = swing · twist: the twist keeps q's vector part along the axis, and the swing's
    angle follows from what is left, 2·atan2(|v⊥|, sqrt(w² + (v·a)²)).
    """
    lead = basis.shape[:-2]
    q = Rotation.from_matrix(basis.reshape(-1, 3, 3)).as_quat()  # x, y, z, w
    q = np.where(q[:, 3:] < 0, -q, q)
    along = q[:, :3] @ axis
    perp = np.linalg.norm(q[:, :3] - along[:, None] * axis, axis=-1)
    twist = 2.0 * np.arctan2(along, q[:, 3])
    swing = 2.0 * np.arctan2(perp, np.hypot(q[:, 3], along))
    return twist.reshape(lead), swing.reshape(lead)


def knee_flexion(rig: Rig, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Knee flexion (F, 2) degrees about the posed hinge (+ bent, − hyperextended) and off-hinge lean.

    quality.pose's hinge measure for both legs; thresholds KNEE_FLEX_RANGE, KNEE_OFF_AXIS_LIMIT.
    """
    angles = [_knee_hinge(rig, pose, side) for side in SIDES]
    return np.stack([a.flexion for a in angles], axis=-1), np.stack([a.off_axis for a in angles], axis=-1)


def ankle_angles(rig: Rig, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Ankle flexion (F, 2) degrees (+ plantar, − dorsiflexion) and its off-axis part (inversion, twist).

    The foot's rotation against the shin, relative to the rest pose, split into a twist about the
    knee's rest hinge axis (flexion) and the swing left over; thresholds ANKLE_FLEX_RANGE and
    ANKLE_OFF_AXIS_LIMIT.
    """
    rot = pose.rotations
    flex, off = [], []
    for side in SIDES:
        geom = leg_geometry(rig, side)
        calf, foot = geom.limb.lower, geom.foot
        hinge_world = rig.rest_rotations[geom.limb.upper] @ geom.limb.hinge_local
        hinge = rig.rest_rotations[foot].T @ hinge_world
        rest_rel = rig.rest_rotations[calf].T @ rig.rest_rotations[foot]
        rel = np.swapaxes(rot[..., calf, :, :], -1, -2) @ rot[..., foot, :, :]
        twist, swing = _twist_swing(rest_rel.T @ rel, hinge / np.linalg.norm(hinge))
        flex.append(np.degrees(twist))
        off.append(np.degrees(swing))
    return np.stack(flex, axis=-1), np.stack(off, axis=-1)


def centre_of_mass(rig: Rig, pose: Pose) -> np.ndarray:
    """Mass-weighted centre (F, 3) of bone midpoints with SEGMENT_MASS_SHARES (missing spine → spine_01)."""
    weights = np.zeros(rig.bone_count)
    for role, share in SEGMENT_MASS_SHARES.items():
        if rig.has_role(role):
            weights[rig.index(role)] += share
        elif role.startswith("spine_"):
            weights[rig.index("spine_01")] += share
    mid = 0.5 * (pose.heads + pose.tails)
    return np.einsum("b,...bi->...i", weights, mid) / weights.sum()


def support_distance(point: np.ndarray, support: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Distance (…,) of 2D ``point`` (…, 2) outside the convex hull of ``support`` (…, N, 2); 0 inside.

    Exact and vectorised: for a point outside a convex set the distance is the largest
    ``n·q − max_p n·p`` over unit n, attained at the normal of the nearest hull edge or the direction
    to the nearest vertex, both of which are among the candidates (pair normals, vertex directions).
    Points off ``mask`` are not part of the support; no support at all gives inf.
    """
    q = np.asarray(point, dtype=float)
    p = np.asarray(support, dtype=float)
    m = np.ones(p.shape[:-1], dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    n_pts = p.shape[-2]
    i, j = np.triu_indices(n_pts, k=1)
    edge = p[..., j, :] - p[..., i, :]
    normals = np.stack([edge[..., 1], -edge[..., 0]], axis=-1)
    edge_ok = m[..., i] & m[..., j] & (np.linalg.norm(edge, axis=-1) > 1e-12)
    to_q = q[..., None, :] - p
    vert_ok = m & (np.linalg.norm(to_q, axis=-1) > 1e-12)
    cands = np.concatenate([normals, -normals, to_q], axis=-2)
    ok = np.concatenate([edge_ok, edge_ok, vert_ok], axis=-1)
    length = np.linalg.norm(cands, axis=-1, keepdims=True)
    units = cands / np.where(length > 0, length, 1.0)
    proj = np.einsum("...ck,...pk->...cp", units, p)
    reach = np.max(np.where(m[..., None, :], proj, -np.inf), axis=-1)
    gap = np.einsum("...ck,...k->...c", units, q) - reach
    best = np.max(np.where(ok, gap, -np.inf), axis=-1, initial=-np.inf)
    return np.where(m.any(axis=-1), np.maximum(best, 0.0), np.inf)


def com_outside_support(rig: Rig, pose: Pose, planted: np.ndarray, soles: np.ndarray | None = None) -> np.ndarray:
    """Per frame, how far (m) the CoM's ground point lies outside the planted feet's touching sole points.
    ``soles``: :func:`sole_positions` of the same pose, where the caller has them already."""
    soles = sole_positions(rig, pose) if soles is None else soles  # (F, 2, 5, 3)
    touch = (soles[..., 2] <= CONTACT_HEIGHT) & np.asarray(planted, dtype=bool)[..., None]
    frames = soles.shape[:-3]
    flat = soles[..., :2].reshape(*frames, 10, 2)
    return support_distance(centre_of_mass(rig, pose)[..., :2], flat, touch.reshape(*frames, 10))


@dataclass(frozen=True)
class FeetReport:
    """The worst value of each metric over a clip and whether it meets its threshold."""

    slide: float  # m
    penetration: float  # m
    knee_min: float  # deg
    knee_max: float
    knee_off_axis: float
    ankle_min: float
    ankle_max: float
    ankle_off_axis: float
    com_stance: float  # m outside the support, worst frame with both feet planted
    com_step: float  # m outside the support, worst frame with one foot planted

    @property
    def passed(self) -> dict[str, bool]:
        return {
            "slide": self.slide < SLIDE_LIMIT,
            "penetration": self.penetration < PENETRATION_LIMIT,
            "knee": KNEE_FLEX_RANGE[0] - 1e-6 <= self.knee_min and self.knee_max <= KNEE_FLEX_RANGE[1],
            "knee_off_axis": self.knee_off_axis <= KNEE_OFF_AXIS_LIMIT,
            "ankle": ANKLE_FLEX_RANGE[0] <= self.ankle_min and self.ankle_max <= ANKLE_FLEX_RANGE[1],
            "ankle_off_axis": self.ankle_off_axis <= ANKLE_OFF_AXIS_LIMIT,
            "com_stance": self.com_stance <= COM_STANCE_LIMIT,
            "com_step": self.com_step <= COM_STEP_LIMIT,
        }


def feet_report(rig: Rig, pose: Pose, planted: np.ndarray) -> FeetReport:
    """All feet metrics of a posed clip (frames leading) with the footwork's ``planted`` (F, 2) mask.

    Frames with no foot planted (a jump) have no support and are left out of both CoM values.
    """
    soles = sole_positions(rig, pose)
    knee, knee_off = knee_flexion(rig, pose)
    ankle, ankle_off = ankle_angles(rig, pose)
    com = com_outside_support(rig, pose, planted, soles)
    feet_down = np.asarray(planted, dtype=bool).sum(axis=-1)
    return FeetReport(
        slide=foot_slide(soles, planted, turn_on_ball=True),
        penetration=ground_penetration(foot_points(rig, pose, soles)),
        knee_min=float(knee.min()),
        knee_max=float(knee.max()),
        knee_off_axis=float(knee_off.max()),
        ankle_min=float(ankle.min()),
        ankle_max=float(ankle.max()),
        ankle_off_axis=float(ankle_off.max()),
        com_stance=float(np.max(com[feet_down == 2], initial=0.0)),
        com_step=float(np.max(com[feet_down == 1], initial=0.0)),
    )
