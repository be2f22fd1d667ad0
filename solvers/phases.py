"""The strike's timing: the five phase boundaries (wind-up, strike, follow-through, recovery), quantised to
whole frames, and values eased between them.

A leaf of the solver graph (numpy and the parameters only): the trajectory, the torso, the footwork and the
strike all time their motion by a :class:`Phases`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .params import StrikeParams

__all__ = ["MIN_PHASE_FRAMES", "PHASE_KEYS", "PHASE_NAMES", "Phases", "phase_curve", "phase_frames", "phase_seconds"]

MIN_PHASE_FRAMES = 2  # every phase spans at least this many frames
PHASE_KEYS: tuple[str, ...] = ("windup_start", "strike_start", "impact", "follow_end", "recovery_end")  # boundaries
PHASE_NAMES: tuple[str, ...] = ("windup", "strike", "follow", "recovery")  # the phases between the five boundaries


@dataclass(frozen=True)
class Phases:
    """Frame indices of the phase boundaries (frame 0 is the clip's first frame)."""

    windup_start: int
    strike_start: int
    impact: int
    follow_end: int
    recovery_end: int
    fps: float

    @property
    def frame_count(self) -> int:
        return self.recovery_end + 1

    @property
    def times(self) -> np.ndarray:
        """Boundary times in seconds: windup_start, strike_start, impact, follow_end, recovery_end."""
        return np.array(
            [self.windup_start, self.strike_start, self.impact, self.follow_end, self.recovery_end], float
        ) / float(self.fps)

    def as_dict(self) -> dict[str, int]:
        """The boundaries by name (PHASE_KEYS, in order)."""
        return {key: getattr(self, key) for key in PHASE_KEYS}


def phase_seconds(boundaries: Mapping[str, int], fps: float) -> dict[str, float]:
    """Each phase's length in seconds, from the boundary frames (``Phases.as_dict``, ``Strike.phases``)."""
    return {
        name: (boundaries[b] - boundaries[a]) / fps
        for name, a, b in zip(PHASE_NAMES, PHASE_KEYS[:-1], PHASE_KEYS[1:], strict=True)
    }


def phase_frames(params: StrikeParams, approach_frames: int = 0, return_frames: int = 0) -> Phases:
    """Quantise the phase durations to whole frames so the impact is exactly on a frame.

    Boundaries are rounded cumulatively (no drift); each phase gets at least MIN_PHASE_FRAMES, and the
    recovery none when ``return_to_stance`` is off. The wind-up lasts as long as the feet need:
    ``approach_frames`` from its start to the impact, and the recovery ``return_frames`` (issue 16: a step
    is never squeezed below the thesis's π/V; the strike, follow-through and recovery keep their lengths).
    """
    fps = float(params.fps)
    times = params.phase_times
    bounds = [0]
    elapsed = 0.0
    for k, duration in enumerate(times):
        elapsed += duration
        if k == 3 and duration == 0.0:
            bounds.append(bounds[-1])
            continue
        bounds.append(max(int(round(elapsed * fps)), bounds[-1] + MIN_PHASE_FRAMES))
    wait = max(0, approach_frames - bounds[2])  # the wind-up waits for the feet
    bounds = [bounds[0], *(b + wait for b in bounds[1:])]
    if bounds[4] > bounds[3]:
        bounds[4] = max(bounds[4], bounds[3] + return_frames)
    return Phases(*bounds, fps=fps)


def phase_curve(phases: Phases, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values (5, …) at the phase boundaries joined by smoothsteps (zero rate at each boundary, C¹)."""
    knots = phases.times
    values = np.asarray(values, float)
    idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    span = np.maximum(knots[idx + 1] - knots[idx], 1e-12)
    x = np.clip((t - knots[idx]) / span, 0.0, 1.0)
    s = x * x * (3 - 2 * x)
    s = s.reshape(s.shape + (1,) * (values.ndim - 1))
    return values[idx] + s * (values[idx + 1] - values[idx])
