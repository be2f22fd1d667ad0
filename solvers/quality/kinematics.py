"""Kinematics of a path for the quality metrics: speed, jerk, and the windows the peaks must fall in.

A leaf (numpy only), for the quality report's metrics. Paths are (F, 3) per frame, world or solve frame
(only differences count), in metres.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "HAND_PEAK_WINDOW",
    "HEAD_PEAK_WINDOW",
    "JERK_LIMIT",
    "arrival_speed",
    "jerk",
    "jerk_series",
    "jerk_stats",
    "path_speed",
]

JERK_LIMIT = 1.0e4  # m/s³: peak finite-difference jerk of a hand path; these strikes peak at 2–8·10³ at 30 fps
HEAD_PEAK_WINDOW = 0.1  # s between the flail head's peak speed and the impact: the blow lands at the head's
#   fastest, within three frames at 30 fps (a third of the default strike phase)
HAND_PEAK_WINDOW = 0.25  # s between the hand's peak speed and the impact: the hand leads the head (a whip)
#   and keeps driving through the blow, so its peak lies within the strike phase around the impact


def path_speed(path: np.ndarray, fps: float) -> np.ndarray:
    """Speed (…, F) of paths (…, F, 3), m/s, by central differences (one-sided at the ends): what a viewer
    of the keyed frames sees."""
    p = np.asarray(path, float)
    if p.shape[-2] < 2:
        return np.zeros(p.shape[:-1])
    return np.linalg.norm(np.gradient(p, 1.0 / fps, axis=-2), axis=-1)


def arrival_speed(path: np.ndarray, fps: float) -> np.ndarray:
    """Speed (…, F) at which paths (…, F, 3) arrive at each frame from the one before, m/s (frame 0: as
    frame 1). Why not central differences for an impact: a head that stops on the target at the impact
    frame would be measured at half the speed it struck with."""
    p = np.asarray(path, float)
    if p.shape[-2] < 2:
        return np.zeros(p.shape[:-1])
    step = np.linalg.norm(np.diff(p, axis=-2), axis=-1) * fps
    return np.concatenate([step[..., :1], step], axis=-1)


def _third_difference(path: np.ndarray) -> np.ndarray:
    """The third finite difference of a path (F, 3) over its frames (F − 3 rows, none under 4 frames), m."""
    p = np.asarray(path, float)
    if len(p) < 4:
        return np.zeros((0, p.shape[-1]))
    return np.diff(p, n=3, axis=0)


def jerk(path: np.ndarray, fps: float) -> np.ndarray:
    """Third finite difference of a path (F, 3) times fps³: m/s³ per frame (F − 3 rows)."""
    return _third_difference(path) * fps**3


def jerk_series(path: np.ndarray, fps: float) -> np.ndarray:
    """|third difference| · fps³ per frame (F,), m/s³, at the frame after its centre; NaN at the ends.

    The magnitude of :func:`jerk` aligned to the frames, scaled after the norm (as the report has always
    measured it: the same number to the last bit, which the aimed search's ranking depends on).
    """
    out = np.full(len(path), np.nan)
    if len(path) >= 4:
        out[2 : len(path) - 1] = np.linalg.norm(_third_difference(path), axis=-1) * fps**3
    return out


def jerk_stats(path: np.ndarray, fps: float) -> tuple[float, float]:
    """(RMS, peak) magnitude of the path's jerk, m/s³."""
    j = np.linalg.norm(jerk(path, fps), axis=-1)
    if j.size == 0:
        return 0.0, 0.0
    return float(math.sqrt(np.mean(j * j))), float(j.max())
