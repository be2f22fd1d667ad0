"""Quality metrics for a simulated flail chain (``solvers.chain``), each with its pass threshold.

- ``chain_length_error``: how much the links stretched or shrank. Threshold: below
  ``LENGTH_ERROR_MAX`` = 0.5 % at every frame, per link and in total (a real chain does not stretch
  visibly; 0.5 % of a 40 cm chain is 2 mm).
- ``head_body_penetration``: how deep the head's sphere sinks into any capsule. Threshold: 0 (to
  rounding, ``PENETRATION_TOL``) at every frame.
- ``head_speed_profile``: the head's speed per frame and its peak. No pass/fail: it is for inspecting
  the blow's timing; a peak above ``SUSPICIOUS_HEAD_SPEED`` = 50 m/s (about an elite golfer's club-head
  speed, the fast end of hand-swung implements) means the anchor jumped rather than swung.

All take arrays with optional leading batch axes: positions are (..., F, N+1, 3).
"""

from __future__ import annotations

import numpy as np

from ..chain.spec import Capsules, ChainMotion, ChainSpec
from ..validation import FPS, check_number
from .kinematics import path_speed

__all__ = [
    "LENGTH_ERROR_MAX",
    "PENETRATION_TOL",
    "SUSPICIOUS_HEAD_SPEED",
    "chain_length_error",
    "head_body_penetration",
    "head_speed_profile",
]

LENGTH_ERROR_MAX = 0.005  # relative, per link and total
PENETRATION_TOL = 1e-9  # m: what counts as "0" after floating-point rounding
SUSPICIOUS_HEAD_SPEED = 50.0  # m/s


def _positions(positions: ChainMotion | np.ndarray, spec: ChainSpec | None) -> np.ndarray:
    pos = positions.positions if isinstance(positions, ChainMotion) else np.asarray(positions, dtype=np.float64)
    if pos.ndim < 3 or pos.shape[-1] != 3 or pos.shape[-2] < 2:
        raise ValueError(f"positions must have shape (..., F, N+1, 3) with N >= 1, got {pos.shape}")
    if spec is not None and pos.shape[-2] != spec.link_count + 1:
        raise ValueError(
            f"positions has {pos.shape[-2]} particles per frame but spec.link_count + 1 = {spec.link_count + 1}"
        )
    if not np.isfinite(pos).all():
        raise ValueError("positions must be finite (no NaN/inf)")
    return pos


def chain_length_error(positions: ChainMotion | np.ndarray, spec: ChainSpec) -> dict[str, np.ndarray | float | bool]:
    """Per-frame relative length errors: ``per_link`` (..., F) = max_j |l_j - L| / L and ``total``
    (..., F) = |sum_j l_j - chain_length| / chain_length; also their maxima and ``ok`` (both below
    ``LENGTH_ERROR_MAX`` everywhere). The total alone would miss one stretched and one shrunk link."""
    pos = _positions(positions, spec)
    d = np.diff(pos, axis=-2)
    ln = np.sqrt(np.einsum("...i,...i->...", d, d))
    per_link = np.abs(ln / spec.segment_length - 1.0).max(axis=-1)
    total = np.abs(ln.sum(axis=-1) / spec.chain_length - 1.0)
    worst_link, worst_total = float(per_link.max()), float(total.max())
    return {
        "per_link": per_link,
        "total": total,
        "max_per_link": worst_link,
        "max_total": worst_total,
        "threshold": LENGTH_ERROR_MAX,
        "ok": bool(worst_link < LENGTH_ERROR_MAX and worst_total < LENGTH_ERROR_MAX),
    }


def head_body_penetration(
    positions: ChainMotion | np.ndarray, capsules: Capsules, spec: ChainSpec, *, include_targets: bool = True
) -> np.ndarray:
    """(..., F) deepest overlap in metres of the head's sphere (radius ``spec.head_radius``) with any
    capsule at that frame, 0 when clear: max_k max(0, r_k + head_radius - dist(head, segment_k)).
    Threshold 0 (``PENETRATION_TOL`` for rounding). ``include_targets=False`` skips target capsules."""
    pos = _positions(positions, spec)
    if not isinstance(capsules, Capsules):
        raise ValueError(f"capsules must be a Capsules, got {type(capsules).__name__}")
    head = pos[..., -1, :]  # (..., F, 3)
    f = head.shape[-2]
    if capsules.frame_count != f:
        raise ValueError(f"capsules must have {f} frames like positions, got {capsules.frame_count}")
    keep = np.ones(capsules.count, dtype=bool) if include_targets else ~capsules.is_target
    if not keep.any():
        return np.zeros(head.shape[:-1])
    a, b, r = capsules.a[..., keep, :], capsules.b[..., keep, :], capsules.radius[keep]
    try:
        np.broadcast_shapes(head.shape[:-1] + (1,), a.shape[:-1])
    except ValueError:
        raise ValueError(
            f"capsules of shape {capsules.a.shape} do not match head positions of shape {head.shape}"
        ) from None
    # the distance to each segment, in einsum's rounding (solvers.geometry.segment_distance, which the
    # report's link metric uses, sums with np.sum: the last bit differs, and this metric keeps its own)
    ab = b - a
    ap = head[..., None, :] - a
    t = np.clip(np.einsum("...i,...i->...", ap, ab) / np.maximum(np.einsum("...i,...i->...", ab, ab), 1e-300), 0, 1)
    q = ap - t[..., None] * ab
    dist = np.sqrt(np.einsum("...i,...i->...", q, q))
    return np.maximum(r + spec.head_radius - dist, 0.0).max(axis=-1)


def head_speed_profile(motion: ChainMotion | np.ndarray, fps: float | None = None) -> dict[str, np.ndarray]:
    """The head's speed per frame, m/s, from its positions by second-order central differences (what a
    viewer of the keyed frames sees; one-sided at the ends): ``speed`` (..., F), ``peak`` (...),
    ``peak_frame`` (...) int, ``suspicious`` (...) bool where the peak exceeds SUSPICIOUS_HEAD_SPEED.
    ``fps`` defaults to ``motion.fps`` for a ChainMotion."""
    if fps is None:
        if not isinstance(motion, ChainMotion):
            raise ValueError("fps is required when motion is a positions array")
        fps = motion.fps
    fps_f = check_number("fps", fps, FPS)
    speed = path_speed(_positions(motion, None)[..., -1, :], fps_f)
    peak_frame = np.argmax(speed, axis=-1)
    peak = np.take_along_axis(speed, peak_frame[..., None], axis=-1)[..., 0]
    return {"speed": speed, "peak": peak, "peak_frame": peak_frame, "suspicious": peak > SUSPICIOUS_HEAD_SPEED}
