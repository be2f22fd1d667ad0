"""The geometry every solver shares: the solve frame's axes, the sides' order, rotations, signed angles.

A leaf: it imports numpy only, so any solver module may use it. Solve frame (:mod:`solvers.frame`):
metres, +Z up, the fighter's rest forward −Y, its left +X; yaw is counter-clockwise seen from above
(+ = turning left). Every function is vectorised over leading dimensions.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "FORWARD",
    "SIDES",
    "UP",
    "angle_about",
    "cross",
    "dot",
    "heading_angle",
    "norm",
    "rodrigues",
    "rot_x",
    "rot_z",
    "segment_distance",
    "signed_angle",
    "yaw_vectors",
]

UP = np.array([0.0, 0.0, 1.0])
FORWARD = np.array([0.0, -1.0, 0.0])
SIDES: tuple[str, ...] = ("l", "r")  # index 0 = left, 1 = right in every per-side array ((F, 2, ...) feet)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Written out, not einsum: einsum's rounding varies with the batch size (a 1-item batch differs),
    and the solvers promise per-item results independent of what else is in the batch."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm(v: np.ndarray) -> np.ndarray:
    """``|v|`` over the last axis (3): the bits of np.linalg.norm(v, axis=-1), which sums the squares in
    this order, without its wrapper's cost."""
    return np.sqrt(dot(v, v))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis, the bits of np.cross (the same products and differences); its axis
    handling costs ~5x the arithmetic on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotations (…, 3, 3) about +Z by ``angle`` (radians, counter-clockwise seen from above)."""
    return _axis_rotation(angle, 0, 1)


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rotations (…, 3, 3) about +X (the character's left at rest): + lifts the heel about the ball."""
    return _axis_rotation(angle, 1, 2)


def _axis_rotation(angle: np.ndarray, i: int, j: int) -> np.ndarray:
    """Rotations (…, 3, 3) by ``angle`` turning axis i toward j, the third (3 − i − j) fixed; filled in place,
    as np.stack costs more than the arithmetic."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((*a.shape, 3, 3))
    m[..., 3 - i - j, 3 - i - j] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


def yaw_vectors(v: np.ndarray, yaw: np.ndarray | float) -> np.ndarray:
    """Vectors (…, 3) turned about +Z by ``yaw`` radians (per frame when ``yaw`` is (F,))."""
    v = np.asarray(v, float)
    yaw = np.asarray(yaw, float)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = v[..., 0], v[..., 1]
    return np.stack([c * x - s * y, s * x + c * y, np.broadcast_to(v[..., 2], np.broadcast(x, c).shape)], axis=-1)


def rodrigues(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (…, 3) turned about unit ``axis`` (…, 3) by ``angle`` (…) radians (Rodrigues' formula)."""
    c = np.cos(angle)[..., None]
    s = np.sin(angle)[..., None]
    return v * c + cross(axis, v) * s + axis * np.sum(axis * v, axis=-1, keepdims=True) * (1 - c)


def heading_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed angle a → b seen from above (only x and y count), radians, counter-clockwise (left) positive.

    atan2(a × b, a · b): the same magnitude as the arccos of formula 3.4, but exact near 0 and π.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.arctan2(cross, dot)


def signed_angle(forward: np.ndarray, to_target: np.ndarray) -> float | np.ndarray:
    """Formula 3.4 (cos a = a·b / |a||b|) with its sign from the cross product: degrees, left (+X) positive
    (:func:`heading_angle` in degrees); a float for two vectors, else an array over the leading dimensions."""
    angle = np.degrees(heading_angle(forward, to_target))
    return float(angle) if angle.ndim == 0 else angle


def angle_about(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Signed angle a → b about unit ``axis`` (both projected onto its plane), radians."""
    a_p = a - np.sum(a * axis, -1, keepdims=True) * axis
    b_p = b - np.sum(b * axis, -1, keepdims=True) * axis
    return np.arctan2(np.sum(axis * cross(a_p, b_p), -1), np.sum(a_p * b_p, -1))


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (…) from points ``p`` to the segments a → b (…, 3; broadcast), m."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)
