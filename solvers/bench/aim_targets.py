"""Targets placed by the striking zone, for the aim's benchmark (``scripts/bench_aim.py``) and its tests."""

from __future__ import annotations

import math

import numpy as np

from ..decision import centre_of, plan, standing_centre
from ..params import StrikeParams, Target, Weapon
from ..rig import Rig

TARGET_RADIUS = 0.3  # m


def zone_target(
    rig: Rig,
    weapon: Weapon,
    params: StrikeParams,
    share: float,
    angle: float,
    half: float,
    world: np.ndarray | None = None,
) -> Target:
    """A target whose surface lies ``share`` of the way from the too-close radius to the striking distance
    (negative: inside the too-close radius; above 1: past the striking distance), ``angle`` degrees off
    the fighter's front (left positive; behind, from where the pivot turn leaves the fighter), with half
    height ``half``, placed in the world by ``world`` (whose scale is the armature's unit; None: the
    identity)."""
    m = np.eye(4) if world is None else world
    r = plan(rig, weapon, np.array([0.0, -1.5, 0.0]), half, TARGET_RADIUS, params).radii
    d = r.too_close + share * (r.strike - r.too_close) + TARGET_RADIUS
    a = math.radians(angle)
    rot = m[:3, :3] / np.cbrt(np.linalg.det(m[:3, :3]))
    standing = standing_centre(rig, angle, params) - centre_of(rig)  # behind: where the pivot turn leaves it
    position = tuple(rot @ np.array([standing[0] + d * math.sin(a), standing[1] - d * math.cos(a), 0.0]) + m[:3, 3])
    return Target(position=position, half_height=half, radius=TARGET_RADIUS)
