"""TwoBoneIK for the strike rig's arms and legs (thesis section 3.6), and the vector helpers it shares with
the benchmark's reference solvers (``solvers.bench.ik_reference``: FABRIK, CCD, the Jacobian family; dot,
norm and cross live in :mod:`solvers.geometry`, which every solver shares).

Conventions, shared with those solvers:

- positions are float64 ``(..., 3)``; any leading batch dims (frames, characters) broadcast;
- bone lengths are taken from the input and preserved (to rounding);
- results are deterministic: the same inputs give bit-identical outputs, and each batch item is
  computed independently of the others.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .geometry import cross, dot, norm

__all__ = [
    "MIN_BONE",
    "REL_EPS",
    "X_AXIS",
    "any_perpendicular",
    "check_points",
    "cross",
    "dot",
    "norm",
    "two_bone_ik",
    "unit_or",
]

MIN_BONE = 1e-12  # shortest bone accepted, metres; below it a direction is not defined
REL_EPS = 1e-12  # relative size under which a vector is treated as zero (degenerate geometry)
X_AXIS = np.array([1.0, 0.0, 0.0])


# --------------------------------------------------------------------------------------------------
# validation and small vector helpers


def check_points(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def unit_or(v: np.ndarray, fallback: np.ndarray | Callable[[], np.ndarray], scale: np.ndarray | float) -> np.ndarray:
    """``v / |v|`` where ``|v| > REL_EPS * scale``, else ``fallback`` (unit; a callable is only
    evaluated when some item needs it), without NaN."""
    n = norm(v)
    ok = n > REL_EPS * scale
    if ok.all():
        return v / n[..., None]
    fb = fallback() if callable(fallback) else fallback
    safe = np.where(ok, n, 1.0)[..., None]
    return np.where(ok[..., None], v / safe, fb)


def any_perpendicular(u: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to unit ``u``: ``u x e_k`` for its smallest axis k."""
    k = np.argmin(np.abs(u), axis=-1)
    axis = np.eye(3)[k]
    return unit_or(cross(u, axis), np.broadcast_to(X_AXIS, u.shape), 1.0)


# --------------------------------------------------------------------------------------------------
# TwoBoneIK (thesis section 3.6)


def two_bone_ik(
    root: np.ndarray, mid: np.ndarray, end: np.ndarray, target: np.ndarray, pole: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic two-bone IK (thesis 3.6: the strike arm follows the fist, the pole sets the elbow).

    ``root, mid, end`` (shoulder, elbow, wrist) give only the bone lengths ``|mid - root|`` and
    ``|end - mid|`` plus fallbacks for degenerate cases; ``target`` is the goal and ``pole`` the point
    the elbow points at. All are ``(..., 3)`` and broadcast. Returns the new ``(mid, end)``; the root
    stays. The mid joint lies in the plane (root, target, pole) on the pole's side of the root→target
    line, so the elbow never bends backwards. Degenerate cases, all finite and deterministic:

    - target at the root: aim along the old root→end, else root→pole, else root→mid;
    - beyond reach: straight limb pointing at the target;
    - closer than ``|l1 - l2|``: the minimum reach along the same direction (limb folded);
    - pole on the root→target line: bend toward the old mid joint's offset, else any perpendicular.
    """
    root, mid, end, target, pole = np.broadcast_arrays(
        check_points("root", root), check_points("mid", mid), check_points("end", end),
        check_points("target", target), check_points("pole", pole),
    )  # fmt: skip
    l1 = norm(mid - root)
    l2 = norm(end - mid)
    if np.any(l1 <= MIN_BONE) or np.any(l2 <= MIN_BONE):
        raise ValueError(f"mid/end: both bone lengths must be > {MIN_BONE} (got a zero-length bone)")
    scale = l1 + l2

    to_target = target - root
    dist = norm(to_target)
    # Direction fallbacks chain from most to least meaningful; root→mid always exists (l1 > 0).
    u = unit_or(mid - root, X_AXIS, scale)
    u = unit_or(pole - root, u, scale)
    u = unit_or(end - root, u, scale)
    u = unit_or(to_target, u, scale)

    lo = np.abs(l1 - l2)
    reach = np.clip(dist, lo, scale)
    # Law of cosines for the elbow's projection on the root→target line, and Heron's form for its height:
    # a factor is exactly 0 at full stretch or full fold, where sqrt(l1² - a²) would amplify rounding.
    safe = np.where(reach > 0.0, reach, 1.0)
    along = np.where(reach > 0.0, ((l1 - l2) * (l1 + l2) + reach * reach) / (2.0 * safe), 0.0)
    heron = (scale - reach) * (reach - (l1 - l2)) * (reach + (l1 - l2)) * (reach + scale)
    along = np.clip(along, -l1, l1)
    height = np.where(reach > 0.0, np.sqrt(np.maximum(heron, 0.0)) / (2.0 * safe), l1)

    def perpendicular_part(v: np.ndarray) -> np.ndarray:
        return v - dot(v, u)[..., None] * u

    w = unit_or(perpendicular_part(mid - root), lambda: any_perpendicular(u), scale)
    w = unit_or(perpendicular_part(pole - root), w, np.maximum(norm(pole - root), scale))

    new_end = root + reach[..., None] * u
    reachable = (dist >= lo) & (dist <= scale) & (dist > 0.0)
    new_end = np.where(reachable[..., None], target, new_end)
    new_mid = root + along[..., None] * u + height[..., None] * w
    return new_mid, new_end
