"""The solver's bone rotations in the rotation mode a bone already has (Euler, axis-angle, quaternion).

A bake keys each bone in its own mode, so it never switches a user's bone to quaternions (an Euler-keyed
action of theirs must still play as it did). Keys are interpolated per channel, so each mode's values
are made continuous from frame to frame: the quaternion's hemisphere, and for Euler the equivalent
triple nearest the previous frame's (what Blender's own "compatible Euler" does when it keys).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .rig import continuous_hemisphere

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
ROTATION_MODES = ("QUATERNION", "AXIS_ANGLE", *EULER_ORDERS)
AXIS_WHEN_STILL = np.array([0.0, 1.0, 0.0])  # Blender's default axis-angle axis, for a zero angle
_CHANNELS = {"QUATERNION": 4, "AXIS_ANGLE": 4} | dict.fromkeys(EULER_ORDERS, 3)


def quats_from_matrices(rotations: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices as (..., 4) quaternions, w first (an object keyed in QUATERNION mode)."""
    return Rotation.from_matrix(rotations).as_quat()[..., [3, 0, 1, 2]]


def still_quats(frame_count: int) -> np.ndarray:
    """(F, 4) identity quaternions, w first: an object that is keyed but never turns (the flail's head)."""
    return np.tile([1.0, 0.0, 0.0, 0.0], (frame_count, 1))


def channel_count(mode: str) -> int:
    """How many F-curve channels a rotation in ``mode`` has (4 for quaternion and axis-angle, 3 for Euler)."""
    return _CHANNELS[_checked(mode)]


def identity_values(mode: str) -> tuple[float, ...]:
    """The rest rotation's channel values in ``mode``: what Clear puts back."""
    if _checked(mode) == "QUATERNION":
        return (1.0, 0.0, 0.0, 0.0)
    if mode == "AXIS_ANGLE":
        return (0.0, *AXIS_WHEN_STILL)
    return (0.0, 0.0, 0.0)


def quats_in_mode(quats: np.ndarray, mode: str) -> np.ndarray:
    """Rotations in a bone's own mode, continuous over frames.

    quats: (F, ..., 4) w-first unit quaternions, frames first. Returns (F, ..., 3) Euler angles in
    radians (x, y, z, as ``rotation_euler`` holds them, whatever the order), or (F, ..., 4)
    ``rotation_axis_angle`` values (angle, x, y, z), or the hemisphere-continuous quaternions.
    """
    q = continuous_hemisphere(np.asarray(quats, dtype=float))
    if _checked(mode) == "QUATERNION":
        return q
    if mode == "AXIS_ANGLE":
        return _axis_angle(q)
    return _continuous_euler(q, mode)


def _checked(mode: str) -> str:
    if mode not in _CHANNELS:
        raise ValueError(f"rotation mode {mode!r} is unknown; allowed: {', '.join(ROTATION_MODES)}")
    return mode


def _axis_angle(q: np.ndarray) -> np.ndarray:
    """(angle, axis) of hemisphere-continuous quaternions: the angle runs over [0, 2π) without jumps."""
    vector = q[..., 1:]
    sine = np.linalg.norm(vector, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sine, q[..., :1])
    axis = np.where(sine > 1e-12, vector / np.where(sine > 1e-12, sine, 1.0), AXIS_WHEN_STILL)
    return np.concatenate([angle, axis], axis=-1)


def _continuous_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (x, y, z) for Blender's ``order``, each frame the equivalent triple nearest the last.

    Blender's order names the axes in the order they apply, about fixed axes: scipy's extrinsic
    (lower-case) sequence. Every rotation has two triples, (a, b, c) and (a + π, π − b, c + π) in the
    sequence's own order, each up to whole turns per angle.
    """
    flat = q.reshape(len(q), -1, 4)
    sequence = order.lower()
    angles = Rotation.from_quat(flat.reshape(-1, 4)[:, [1, 2, 3, 0]]).as_euler(sequence)
    angles = angles.reshape(flat.shape[0], flat.shape[1], 3)
    other = angles + np.array([np.pi, 0.0, np.pi])
    other[..., 1] = np.pi - angles[..., 1]
    result = np.empty_like(angles)
    result[0] = _nearest_of(angles[0], other[0], np.zeros_like(angles[0]))
    for f in range(1, len(angles)):
        result[f] = _nearest_of(angles[f], other[f], result[f - 1])
    to_xyz = [sequence.index(axis) for axis in "xyz"]
    return result[..., to_xyz].reshape(*q.shape[:-1], 3)


def _nearest_of(first: np.ndarray, second: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Of two equivalent triples (B, 3), each wrapped by whole turns toward ``previous``, the nearer."""
    candidates = []
    for triple in (first, second):
        candidates.append(previous + np.remainder(triple - previous + np.pi, 2 * np.pi) - np.pi)
    distances = [np.sum((c - previous) ** 2, axis=-1) for c in candidates]
    return np.where((distances[1] < distances[0])[:, None], candidates[1], candidates[0])
