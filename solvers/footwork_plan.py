"""The footwork's types: what plan_strike asks the footwork hook for and gets back, and the footwork's plan.

A leaf of the solver graph: :mod:`solvers.strike` calls a :data:`Footwork` hook with a
:class:`FootworkRequest` and reads its :class:`FootworkResult`; :mod:`solvers.footwork` is the built-in
hook, which plans a :class:`FootworkPlan` (its :class:`Step` s) and solves the legs for it
(:func:`solvers.legs.solve_legs`). Solve frame (:mod:`solvers.geometry`); feet are indexed [left, right].
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .decision import Plan
from .geometry import SIDES
from .params import StrikeParams
from .phases import Phases
from .rig import Rig

__all__ = ["LEG_ROLES", "Footwork", "FootworkPlan", "FootworkRequest", "FootworkResult", "Step"]

LEG_ROLES = tuple(f"{p}_{s}" for s in SIDES for p in ("thigh", "calf", "foot", "ball"))


@dataclass(frozen=True)
class FootworkRequest:
    """What the footwork needs: the plan, the timing and the pelvis as the upper body moves it (body frame)."""

    rig: Rig  # the solve-frame rig
    plan: Plan
    phases: Phases
    params: StrikeParams
    pelvis_rotation: np.ndarray  # (F, 3, 3) pelvis world rotation in the body frame (its share of the twist)
    pelvis_head: np.ndarray  # (F, 3) pelvis head in the body frame (with the stance crouch)


@dataclass(frozen=True)
class FootworkResult:
    """What the footwork gives back.

    ``body_transform`` (F, 4, 4) maps the body frame into the solve frame per frame (a turn about +Z
    and a move on the ground: the lunge, the step back, the turn of the behind zone); it should reach
    the plan's ``turn_deg`` and ``turn_shift + displacement`` by the impact. ``leg_rotations`` are world
    rotations in the solve frame for the leg roles (thigh/calf/foot/ball _l/_r); roles left out follow their parents.
    ``pelvis_offset`` moves the pelvis head (and the upper body with it) on top of the request's
    ``pelvis_head``, which already carries the stance crouch; the legs must be solved for that pelvis.
    The upper body is planned after the footwork, so the hands stay exact whatever the body does.
    """

    body_transform: np.ndarray
    leg_rotations: Mapping[str, np.ndarray]
    pelvis_offset: np.ndarray | None = None  # (F, 3) solve frame: sway/drop added to the pelvis head
    warnings: tuple[str, ...] = ()


Footwork = Callable[[FootworkRequest], FootworkResult]


@dataclass(frozen=True)
class Step:
    """One foot's step: lift-off at ``start``, touch-down at ``end`` (seconds), toe-off from ``push_start``.

    The ball joint's ground path is ``pivot + R(s·turn)(from_ball − pivot) + s·shift`` (formula 3.9
    plus the turn about the pivot); ``to_ball`` is its end, given exactly. A foot ``on_ball`` does not
    lift: it turns on its ball with the heel up (the pivot of a turn, and its return).
    """

    foot: int  # 0 left, 1 right
    kind: str  # 'pivot', 'turn', 'advance', 'lunge', 'step_back' or 'return'
    push_start: float
    start: float
    end: float
    pivot: np.ndarray  # (2,)
    turn: float  # rad
    shift: np.ndarray  # (2,)
    from_ball: np.ndarray  # (2,) ground position of the ball joint
    to_ball: np.ndarray  # (2,)
    from_yaw: float  # the foot's yaw: the stance's plus its toe-out
    to_yaw: float
    from_toe: float = 0.0  # the foot's yaw against the stance (toe-out toward a diagonal move)
    to_toe: float = 0.0
    on_ball: bool = False  # turns on its ball on the ground instead of stepping

    def stance_yaw(self, s: np.ndarray) -> np.ndarray:
        """The stance's (the body's) yaw as this foot sees it at progress s: it turns by ``turn`` only."""
        s = np.asarray(s, dtype=float)
        return np.where(s >= 1.0, self.to_yaw - self.to_toe, self.from_yaw - self.from_toe + s * self.turn)

    def path(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground position (…, 2) and yaw (…) at progress s in [0, 1]; s = 1 gives the end exactly."""
        s = np.asarray(s, dtype=float)
        a = s * self.turn
        c, sn = np.cos(a)[..., None], np.sin(a)[..., None]
        rel = self.from_ball - self.pivot
        turned = np.concatenate([c * rel[0] - sn * rel[1], sn * rel[0] + c * rel[1]], axis=-1)
        pos = self.pivot + turned + s[..., None] * self.shift
        yaw = self.from_yaw + s * (self.to_yaw - self.from_yaw)
        end = s >= 1.0
        return np.where(end[..., None], self.to_ball, pos), np.where(end, self.to_yaw, yaw)


@dataclass(frozen=True)
class FootworkPlan:
    """Per-frame footwork in the solve frame; F frames, feet [left, right].

    The character's motion is ``x ↦ centre + Rz(root_yaw)·(x − rest_centre)`` on the ground (rest_centre
    = the rest pelvis over the ground); ``root_translation`` is where it carries the root bone's head
    (the armature origin if the rig has no root). ``pelvis_position`` = that motion applied to the
    rest pelvis head + ``pelvis_offset`` (sway and drop, world axes); ``pelvis_rotation`` is
    ``Rz(root_yaw) @ rest`` before any torso twist. Foot arrays are the plan for this pelvis;
    :func:`solvers.legs.solve_legs` may lift a heel further for a twisted pelvis (a planted ball stays)
    and turns a foot in the air into its leg's plane.
    """

    root_translation: np.ndarray  # (F, 3)
    root_yaw: np.ndarray  # (F,) rad, + = left
    centre: np.ndarray  # (F, 2) the body's centre on the ground
    pelvis_offset: np.ndarray  # (F, 3) sway (x, y) and drop (−z) relative to the root motion
    pelvis_position: np.ndarray  # (F, 3) pelvis head, world
    pelvis_rotation: np.ndarray  # (F, 3, 3) pelvis world rotation without the torso twist
    foot_positions: np.ndarray  # (F, 2, 3) ankle (foot bone head) targets
    foot_rotations: np.ndarray  # (F, 2, 3, 3) foot bone world rotations
    ball_positions: np.ndarray  # (F, 2, 3) ball joint (ball bone head) positions
    ball_rotations: np.ndarray  # (F, 2, 3, 3) ball (toe) bone world rotations, level unless high in the air
    foot_yaw: np.ndarray  # (F, 2) rad
    heel_roll: np.ndarray  # (F, 2) rad, + = heel up about the ball
    lift: np.ndarray  # (F, 2) m: formula 3.7's height of each foot's ball joint over its ground line
    planted: np.ndarray  # (F, 2) bool: on the ground and not moving (flat or on the ball)
    ball_contact: np.ndarray  # (F, 2) bool: planted with the heel up (only the ball bone touches)
    steps: tuple[Step, ...]
    step_duration: float  # s, the swing of one approach step (π/V unless compressed)
    return_step_duration: float  # s, the swing of one return step (0 without a return)
    compressed: bool  # the approach did not fit before the impact at speed V and was sped up
    return_compressed: bool  # the return did not fit in the recovery at speed V and was sped up
    shortfall: float  # m of |displacement| the steps do not cover (beyond one advance-lunge)
