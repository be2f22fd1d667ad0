"""Each link of a simulated chain as an object: its midpoint and rotation per frame, for the Blender side."""

from __future__ import annotations

import numpy as np

from ..geometry import cross
from .kernels import TINY, dot
from .spec import ChainMotion

__all__ = ["link_frames"]


def link_frames(motion: ChainMotion | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each link's midpoint (..., F, N, 3) and rotation (..., F, N, 3, 3) per frame, for keying links
    as objects. The rotation's columns are the link's local X, Y, Z in the solve frame; local +Y points
    from particle i to i+1.

    Roll: at frame 0 local X is world X made perpendicular to the link (world Y if too close); after
    that it is parallel-transported over time (each frame the minimal rotation taking the link's old
    direction to its new one; Bishop, "There is more than one way to frame a curve", 1975, applied
    along time), so it is deterministic and smooth, with no flips when a link passes through vertical.
    """
    pos = motion.positions if isinstance(motion, ChainMotion) else np.asarray(motion, dtype=np.float64)
    if pos.ndim < 3 or pos.shape[-1] != 3 or pos.shape[-2] < 2 or pos.shape[-3] < 1:
        raise ValueError(f"positions must have shape (..., F, N+1, 3) with F >= 1, N >= 1, got {pos.shape}")
    if not np.isfinite(pos).all():
        raise ValueError("positions must be finite (no NaN/inf)")
    lead, (f, p) = pos.shape[:-3], pos.shape[-3:-1]
    pp = pos.reshape((-1, f, p, 3))
    mid = 0.5 * (pp[:, :, :-1] + pp[:, :, 1:])
    y = pp[:, :, 1:] - pp[:, :, :-1]
    ln = np.sqrt(dot(y, y))
    y = y / np.maximum(ln, TINY)[..., None]
    bad = ln <= TINY
    if bad.any():  # a zero-length link keeps the previous frame's direction (-Z at frame 0)
        for i in range(f):
            prev = y[:, i - 1] if i else np.array([0.0, 0.0, -1.0])
            y[:, i] = np.where(bad[:, i, :, None], prev, y[:, i])
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])

    def perpendicular(ref: np.ndarray, yy: np.ndarray) -> np.ndarray:
        return ref - dot(ref, yy)[..., None] * yy

    def unit(v: np.ndarray) -> np.ndarray:
        return v / np.sqrt(dot(v, v))[..., None]

    xa, xb = perpendicular(np.broadcast_to(ex, y[:, 0].shape), y[:, 0]), perpendicular(ey, y[:, 0])
    x0 = unit(np.where((dot(xa, xa) > 1e-6)[..., None], xa, xb))  # frame 0's local X, (C, N, 3)
    ys = np.moveaxis(y, 1, 0)  # time first: (F, C, N, 3)
    xs = x0[None]
    if f > 1:
        steps = _minimal_rotations(ys[:-1], ys[1:])
        k = 1
        while k < f - 1:  # the transports composed over time in log2(F) batched products: S_i = R_i ··· R_1
            steps = np.concatenate([steps[:k], steps[k:] @ steps[:-k]])
            k *= 2
        xs = np.concatenate([xs, np.einsum("...ij,...j->...i", steps, x0[None])])
    xt = perpendicular(xs, ys)  # rounding aside, already perpendicular: the transport keeps the angle
    fallback = np.where(np.abs(ys[..., :1]) < 0.9, perpendicular(ex, ys), perpendicular(ey, ys))
    xr = np.moveaxis(unit(np.where((dot(xt, xt) > 1e-18)[..., None], xt, fallback)), 0, 1)
    rot = np.stack([xr, y, cross(xr, y)], axis=-1)
    return mid.reshape(lead + (f, p - 1, 3)), rot.reshape(lead + (f, p - 1, 3, 3))


def _minimal_rotations(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The smallest rotation (..., 3, 3) taking each unit vector ``before`` (..., 3) to ``after``:
    c·I + [a]× + a·aᵀ/(1 + c), with a = before × after and c = before · after (Rodrigues); the identity
    where the two are opposite (any axis would do: the link's roll is kept)."""
    cth = dot(before, after)
    ax = cross(before, after)
    opposite = 1.0 + cth <= 1e-9
    rot = np.einsum("...i,...j->...ij", ax, ax) / np.where(opposite, 1.0, 1.0 + cth)[..., None, None]
    for i in range(3):
        rot[..., i, i] += cth
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # the cross-product matrix [a]×
        rot[..., i, j] -= ax[..., k]
        rot[..., j, i] += ax[..., k]
    rot[opposite] = np.eye(3)
    return rot
