"""The flail on a strike: the weapon's chain model, its time step, the impact window and the miss.

A leaf of the solver graph (it needs only the chain's and the weapon's types), shared by the head-first
planner (:mod:`solvers.head_first`) and the quality report (:mod:`solvers.quality.report`), so both simulate
and judge the same chain.

Time step: ``substeps = ceil(CHAIN_RATE / fps)``, about 0.5 ms. Why: a strike whips the chain, and at
the chain's default 8 substeps (4 ms at 30 fps) the head's path is numerically chaotic — moving the hand's
aim by 1 mm moved the head by up to 34 cm at the impact (the built-in fighter's side swing); at 1 ms the
same change moves it by at most 5 mm. Even 1 ms was not enough under the head-first planner's faster
spin: on a lunge's side swing at knee height, moving the target by 10⁻¹² m moved the chain by 1 mm
within one frame of the blow and the keys by 7·10⁻⁴ (the taut whipping chain's integration went
unstable); at 0.5 ms every reduced-grid blow moves by under 10⁻⁶ m, after the impact too.

The weapon's chain also has friction in its joints (``JOINT_DAMPING``, ``solvers.chain``): without it the
light links whip and 1 cm of the hand's aim moved the head by up to 4.8 cm on some blows; with it by at
most 1.3 cm, so where the head lands is a smooth function of the hand's plan.
"""

from __future__ import annotations

import math

import numpy as np

from .chain.spec import ChainSpec
from .params import Weapon

__all__ = [
    "CHAIN_RATE",
    "IMPACT_WINDOW",
    "JOINT_DAMPING",
    "SETTLE_FRAMES",
    "chain_spec",
    "chain_substeps",
    "head_miss",
    "impact_window_frames",
]

CHAIN_RATE = 1920.0  # Hz: chain substeps per second (see the module docstring)
JOINT_DAMPING = 200.0  # 1/s: friction in the weapon's chain joints damps its bending (module docstring)
SETTLE_FRAMES = 2  # frames the chain hangs still before the clip (it starts at rest; contacts settle)
IMPACT_WINDOW = 0.07  # s either side of the hand's impact in which the head may land (2 frames at 24-30 fps)


def chain_spec(weapon: Weapon, **overrides: object) -> ChainSpec:
    """The chain model of ``weapon``: its links, length (handle tip → head centre), masses and head."""
    if not isinstance(weapon, Weapon):
        raise ValueError(f"weapon must be a solvers.params.Weapon; got {type(weapon).__name__}")
    values: dict[str, object] = dict(
        link_count=int(weapon.link_count),
        chain_length=float(weapon.chain_length),
        link_mass=float(weapon.link_mass),
        head_mass=float(weapon.head_mass),
        head_radius=float(weapon.head_radius),
        joint_damping=JOINT_DAMPING,
    )
    values.update(overrides)
    return ChainSpec(**values)  # type: ignore[arg-type]


def chain_substeps(fps: float) -> int:
    """Substeps per frame for a ~0.5 ms step (CHAIN_RATE), at least 1."""
    return max(1, math.ceil(CHAIN_RATE / float(fps) - 1e-9))


def impact_window_frames(fps: float) -> int:
    """Frames either side of the hand's impact the aimed head may land in (IMPACT_WINDOW, at least 1)."""
    return max(1, round(IMPACT_WINDOW * float(fps)))


def head_miss(head: np.ndarray, aim_point: np.ndarray, head_radius: float) -> np.ndarray:
    """Distance (…) from the head's surface to the target point: max(0, |centre − E| − radius), m."""
    d = np.asarray(head, dtype=float) - np.asarray(aim_point, dtype=float)
    return np.maximum(np.sqrt(np.sum(d * d, axis=-1)) - head_radius, 0.0)
