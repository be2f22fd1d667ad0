"""Reference IK solvers for the benchmark (``scripts/bench_ik.py``): FABRIK, CCD and the Jacobian family.

The thesis (sections 1.3, 3.6) drives the striking arm with TwoBoneIK (the arm follows the fist, the
pole is the elbow), the pushing leg with CCD (its ankle bends against the knee, so it needs per-joint
limits) and picks FABRIK/CCD over Jacobian methods for speed, quoting Aristidou & Lasenby (2011).
They are here so that comparison can be re-measured; the strike itself uses only TwoBoneIK
(``solvers.ik``), so this module is not shipped in the extension.

Conventions shared by every solver:

- positions are float64 ``(..., 3)``; chains are ``(..., n + 1, 3)`` joint positions, joint 0 is the
  fixed root and joint ``n`` the end effector; any leading batch dims (frames, characters) broadcast
  against the target's;
- bone lengths are taken from the input chain and preserved (to rounding) by every solver;
- a target at or beyond the chain's reach gets the exact answer, the straight chain pointing at it
  (FABRIK does this by design; for CCD on free ball joints, no limits or hinges, and for the Jacobian
  family it is the limit of their iteration, given directly instead of iterated towards);
- results are deterministic: the same inputs give bit-identical outputs, and each batch item is
  computed independently of the others.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..geometry import angle_about
from ..ik import MIN_BONE, REL_EPS, X_AXIS, any_perpendicular, check_points, cross, dot, norm, unit_or

__all__ = ["IKResult", "ccd", "dls", "fabrik", "jacobian_transpose", "svd_dls"]

_FABRIK_HANDOFF = 16  # below this many chains the scalar kernel wins: numpy step ~85 µs, scalar ~5 µs per chain


@dataclass(frozen=True)
class IKResult:
    """Result of an iterative solver; every field has the broadcast batch shape of the inputs.

    ``joints`` is ``(..., n + 1, 3)``; ``iterations`` counts full solver iterations (0 when the input
    already met the tolerance or the target was unreachable and answered in closed form);
    ``error`` is the end effector's distance to the target; ``converged`` is ``error <= tol``.
    """

    joints: np.ndarray
    iterations: np.ndarray
    error: np.ndarray
    converged: np.ndarray


# --------------------------------------------------------------------------------------------------
# validation and small vector helpers


def _check_tol(tol: float) -> float:
    tol = float(tol)
    if not (math.isfinite(tol) and tol > 0.0):
        raise ValueError(f"tol must be a finite number > 0, got {tol}")
    return tol


def _check_max_iter(max_iter: int) -> int:
    if isinstance(max_iter, bool):
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    try:
        value = operator.index(max_iter)
    except TypeError:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}") from None
    if value < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {value}")
    return value


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unsigned angle in [0, pi]; atan2 form is accurate near 0 and pi, and 0 for a zero vector."""
    return np.arctan2(norm(cross(a, b)), dot(a, b))


def _matvec(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R @ v`` for stacks of 3x3 matrices, written out for batch-size-independent rounding."""
    return R[..., 0] * v[..., 0:1] + R[..., 1] * v[..., 1:2] + R[..., 2] * v[..., 2:3]


def _matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` for stacks of 3x3 matrices, written out like ``_matvec``."""
    return A[..., :, 0:1] * B[..., 0:1, :] + A[..., :, 1:2] * B[..., 1:2, :] + A[..., :, 2:3] * B[..., 2:3, :]


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(angle), np.cos(angle))


# --------------------------------------------------------------------------------------------------
# shared chain preparation and iteration driver


def _prepare_chain(
    joints: object, target: object, lengths: object = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Validate and flatten to ``P (B, n+1, 3)``, ``T (B, 3)``, ``L (B, n)`` plus the batch shape."""
    J = check_points("joints", joints)
    if J.ndim < 2 or J.shape[-2] < 2:
        raise ValueError(f"joints must have shape (..., n + 1, 3) with n >= 1 bones, got {J.shape}")
    T = check_points("target", target)
    batch = np.broadcast_shapes(J.shape[:-2], T.shape[:-1])
    n = J.shape[-2] - 1
    P = np.array(np.broadcast_to(J, batch + (n + 1, 3)).reshape(-1, n + 1, 3), dtype=np.float64)
    T = np.array(np.broadcast_to(T, batch + (3,)).reshape(-1, 3), dtype=np.float64)
    bones = norm(np.diff(P, axis=1))
    if np.any(bones <= MIN_BONE):
        raise ValueError(f"joints: consecutive joints must be distinct (bone lengths > {MIN_BONE})")
    if lengths is None:
        return P, T, bones, batch
    L = np.asarray(lengths, dtype=np.float64)
    if L.ndim < 1 or L.shape[-1] != n or not np.all(np.isfinite(L)) or np.any(L <= MIN_BONE):
        raise ValueError(f"lengths must be finite, > {MIN_BONE}, with shape (..., {n}), got shape {L.shape}")
    try:
        L = np.array(np.broadcast_to(L, batch + (n,)).reshape(-1, n))
    except ValueError:
        raise ValueError(f"lengths shape {L.shape} does not broadcast to the batch shape {batch}") from None
    # The joints are only an initial guess then: re-seat them along their bone directions.
    directions = np.diff(P, axis=1) / bones[..., None]
    P[:, 1:] = P[:, :1] + np.cumsum(L[..., None] * directions, axis=1)
    return P, T, L, batch


def _straighten(P: np.ndarray, T: np.ndarray, L: np.ndarray, mask: np.ndarray) -> None:
    """In place: items in ``mask`` become the straight chain from the root toward the target."""
    if not mask.any():
        return
    root = P[mask, 0]
    reach = np.cumsum(L[mask], axis=-1)
    direction = (T[mask] - root) / norm(T[mask] - root)[:, None]  # |T - root| >= reach > 0 here
    P[mask, 1:] = root[:, None] + reach[..., None] * direction[:, None]


def _total_length(L: np.ndarray) -> np.ndarray:
    """Sequential sum (cumsum), not np.sum's pairwise one: the scalar FABRIK path must agree bit-wise."""
    return np.cumsum(L, axis=-1)[..., -1]


def _iterate(
    state: list[np.ndarray | None],
    error0: np.ndarray,
    tol: float,
    max_iter: int,
    step: Callable[..., None],
    error: Callable[..., np.ndarray],
    batch_last: bool = False,
    handoff: tuple[int, Callable[..., tuple[np.ndarray, np.ndarray]]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``step`` on the not-yet-converged items until all converge or ``max_iter`` is spent.

    ``state[0]`` is the joints array (written back per item); every other state array (or None) has
    the batch on axis 0 (or the last axis if ``batch_last``). Converged items are dropped from the working set so
    they stop changing and stop costing time. ``handoff = (k, finish)``: once at most ``k`` items
    remain, ``finish(done_so_far, *work)`` completes them in place and returns their (iterations,
    error); used where a scalar kernel beats numpy's per-call overhead on a tiny batch.
    Returns per-item iterations and final error.
    """

    def take(a: np.ndarray | None, sel: np.ndarray) -> np.ndarray | None:
        if a is None:
            return None
        # np.take, not a[..., sel]: fancy indexing on the last axis returns a non-contiguous array,
        # which makes every later per-joint slice strided and ~4x slower
        if batch_last:
            return np.take(a, np.flatnonzero(sel) if sel.dtype == bool else sel, axis=-1)
        return a[sel]

    iterations = np.zeros(error0.shape[0], dtype=np.int64)
    err = error0.copy()
    idx = np.flatnonzero(~(error0 <= tol))
    work = [take(a, idx) for a in state]
    done_at = 0
    while idx.size and done_at < max_iter:
        if handoff is not None and idx.size <= handoff[0]:
            its, e = handoff[1](done_at, *work)
            if batch_last:
                state[0][..., idx] = work[0]
            else:
                state[0][idx] = work[0]
            iterations[idx] = its
            err[idx] = e
            break
        step(*work)
        done_at += 1
        e = error(*work)
        done = (e <= tol) if done_at < max_iter else np.ones(idx.size, dtype=bool)
        if done.any():
            out = idx[done]
            if batch_last:
                state[0][..., out] = work[0][..., done]
            else:
                state[0][out] = work[0][done]
            iterations[out] = done_at
            err[out] = e[done]
            keep = ~done
            idx = idx[keep]
            work = [take(a, keep) for a in work]
    return iterations, err


def _result(P: np.ndarray, T: np.ndarray, iterations: np.ndarray, tol: float, batch: tuple) -> IKResult:
    err = norm(P[:, -1] - T)
    n1 = P.shape[1]
    return IKResult(
        joints=P.reshape(batch + (n1, 3)),
        iterations=iterations.reshape(batch),
        error=err.reshape(batch),
        converged=(err <= tol).reshape(batch),
    )


# --------------------------------------------------------------------------------------------------
# FABRIK (Aristidou & Lasenby 2011)


def _fabrik_place(P: np.ndarray, moving: int, anchor: int, length: np.ndarray, safe: bool) -> None:
    """Put joint ``moving`` at ``length`` from ``anchor`` on the line through both (layout (n+1, 3, m)).

    Kept to seven numpy calls: on this chain size per-call overhead, not arithmetic, is the cost.
    ``safe`` handles coincident joints (no line to move on) with a fixed direction, like the scalar
    kernel; the fast path lets them turn into NaN, which ``_fabrik_step`` detects and redoes.
    """
    d = P[moving] - P[anchor]
    r = np.sqrt(np.add.reduce(d * d, axis=0))  # sums rows in order, like the scalar kernel
    if safe:
        flat = r <= MIN_BONE
        d[:, flat] = X_AXIS[:, None]
        r[flat] = 1.0
    np.multiply(d, length / r, out=d)
    np.add(P[anchor], d, out=P[moving])


def _fabrik_passes(P: np.ndarray, T: np.ndarray, root: np.ndarray, L: np.ndarray, safe: bool) -> None:
    n = L.shape[0]
    P[n] = T
    for i in range(n - 1, -1, -1):
        _fabrik_place(P, i, i + 1, L[i], safe)
    P[0] = root
    for i in range(n):
        _fabrik_place(P, i + 1, i, L[i], safe)


def _fabrik_step(P: np.ndarray, T: np.ndarray, root: np.ndarray, L: np.ndarray) -> None:
    """One FABRIK iteration in place: backward pass from the target, forward pass from the root."""
    before = P.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        _fabrik_passes(P, T, root, L, safe=False)
    bad = ~np.isfinite(P[-1]).all(axis=0)  # a NaN/inf anywhere propagates to the end effector
    if bad.any():
        redo = before[..., bad]
        _fabrik_passes(redo, T[:, bad], root[:, bad], L[:, bad], safe=True)
        P[..., bad] = redo


def _fabrik_error(P: np.ndarray, T: np.ndarray, root: np.ndarray, L: np.ndarray) -> np.ndarray:
    d = P[-1] - T
    return np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _fabrik_sweep(
    xs: list[float],
    ys: list[float],
    zs: list[float],
    lengths: list[float],
    pinned: tuple[int, float, float, float],
    order: list[tuple[int, int]],
) -> None:
    """One scalar FABRIK pass: joint ``pinned`` = (index, x, y, z) put there, then each (joint, bone) of
    ``order`` pulled to its bone's length from the joint before it; the backward and forward passes differ
    only in these, so both are this one loop (the same float operations as ``_fabrik_place``)."""
    sqrt = math.sqrt
    min_bone = MIN_BONE  # locals: global lookups are ~10% of this loop
    k, ax, ay, az = pinned
    xs[k], ys[k], zs[k] = ax, ay, az
    for j, b in order:
        dx, dy, dz = xs[j] - ax, ys[j] - ay, zs[j] - az
        r = sqrt(dx * dx + dy * dy + dz * dz)
        if r <= min_bone:
            dx, dy, dz, r = 1.0, 0.0, 0.0, 1.0
        s = lengths[b] / r
        ax, ay, az = ax + dx * s, ay + dy * s, az + dz * s
        xs[j], ys[j], zs[j] = ax, ay, az


def _fabrik_single(
    xs: list[float], ys: list[float], zs: list[float], t: list[float], lengths: list[float], tol: float, max_iter: int
) -> int:
    """Scalar FABRIK for one chain, in place on its coordinate lists; returns the iterations done.

    Deviation from the vectorised path, on purpose: for a single chain numpy's per-call overhead is
    ~10x the arithmetic, so plain floats are faster. It does the same float operations in the same
    order as ``_fabrik_step`` so both paths give bit-identical results (asserted in the tests).
    """
    n = len(lengths)
    tx, ty, tz = t
    end, root = (n, tx, ty, tz), (0, xs[0], ys[0], zs[0])
    backward = [(i, i) for i in range(n - 1, -1, -1)]  # joint i hangs from joint i + 1 by bone i
    forward = [(i + 1, i) for i in range(n)]  # joint i + 1 hangs from joint i by bone i
    sqrt = math.sqrt
    it = 0
    while it < max_iter:
        ex, ey, ez = xs[n] - tx, ys[n] - ty, zs[n] - tz
        if sqrt(ex * ex + ey * ey + ez * ez) <= tol:
            break
        _fabrik_sweep(xs, ys, zs, lengths, end, backward)
        _fabrik_sweep(xs, ys, zs, lengths, root, forward)
        it += 1
    return it


def _fabrik_one(J: np.ndarray, T: np.ndarray, tol: float, max_iter: int) -> IKResult:
    """One chain ``(n+1, 3)`` and one target ``(3,)`` (already validated finite), all in floats.

    Same arithmetic as the batched path (lengths, reach test, straight chain, kernel), minus numpy's
    per-call overhead, which is most of a single solve's time.
    """
    xs, ys, zs = J.T.tolist()
    n = len(xs) - 1
    lengths = []
    for i in range(n):
        dx, dy, dz = xs[i + 1] - xs[i], ys[i + 1] - ys[i], zs[i + 1] - zs[i]
        lengths.append(math.sqrt(dx * dx + dy * dy + dz * dz))
    if min(lengths) <= MIN_BONE:
        raise ValueError(f"joints: consecutive joints must be distinct (bone lengths > {MIN_BONE})")
    t = T.tolist()
    dx, dy, dz = t[0] - xs[0], t[1] - ys[0], t[2] - zs[0]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    reach = list(itertools.accumulate(lengths))
    iterations = 0
    if dist >= reach[-1]:  # straight chain toward the target, as _straighten
        ux, uy, uz = dx / dist, dy / dist, dz / dist
        for i, c in enumerate(reach, start=1):
            xs[i], ys[i], zs[i] = xs[0] + c * ux, ys[0] + c * uy, zs[0] + c * uz
    else:
        iterations = _fabrik_single(xs, ys, zs, t, lengths, tol, max_iter)
    P = np.array([xs, ys, zs]).T.copy()
    e = P[-1] - T
    err = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    return IKResult(P, np.array(iterations, dtype=np.int64), np.array(err), np.array(err <= tol))


def fabrik(
    joints: np.ndarray,
    target: np.ndarray,
    tol: float = 1e-3,
    max_iter: int = 100,
    lengths: np.ndarray | None = None,
) -> IKResult:
    """FABRIK (Aristidou & Lasenby 2011): the thesis's choice for arcs without kinks (section 1.3).

    ``joints`` ``(..., n + 1, 3)`` is the initial chain (root fixed), ``target`` ``(..., 3)``. An
    iteration is one backward pass (end pinned to the target) plus one forward pass (root pinned).
    ``lengths`` ``(..., n)`` overrides the bone lengths; the joints are then first re-seated along
    their directions so the output honours them. Unreachable targets give the straight chain toward
    the target. Items stop changing as soon as they reach ``tol``.
    """
    tol = _check_tol(tol)
    max_iter = _check_max_iter(max_iter)
    if lengths is None:
        J = np.asarray(joints, dtype=np.float64)
        T = np.asarray(target, dtype=np.float64)
        if J.ndim == 2 and J.shape[0] >= 2 and J.shape[1] == 3 and T.shape == (3,):
            if np.isfinite(J).all() and np.isfinite(T).all():
                return _fabrik_one(J, T, tol, max_iter)
    P, T, L, batch = _prepare_chain(joints, target, lengths)
    B = P.shape[0]
    unreachable = norm(T - P[:, 0]) >= _total_length(L)
    _straighten(P, T, L, unreachable)
    iterations = np.zeros(B, dtype=np.int64)
    if not unreachable.all():
        solve = np.flatnonzero(~unreachable)
        # Layout (n+1, 3, m): per-joint slices are contiguous, which is what the passes touch.
        Pt = np.ascontiguousarray(P[solve].transpose(1, 2, 0))
        Tt = np.ascontiguousarray(T[solve].T)
        state = [Pt, Tt, Pt[0].copy(), np.ascontiguousarray(L[solve].T)]

        def finish(done_at: int, Pw: np.ndarray, Tw: np.ndarray, _: np.ndarray, Lw: np.ndarray) -> tuple:
            its = np.empty(Pw.shape[-1], dtype=np.int64)
            for k in range(Pw.shape[-1]):
                xs, ys, zs = Pw[:, :, k].T.tolist()
                its[k] = done_at + _fabrik_single(
                    xs, ys, zs, Tw[:, k].tolist(), Lw[:, k].tolist(), tol, max_iter - done_at
                )
                Pw[:, :, k] = np.array([xs, ys, zs]).T
            return its, _fabrik_error(Pw, Tw, _, Lw)

        err0 = _fabrik_error(*state)
        its, _ = _iterate(state, err0, tol, max_iter, _fabrik_step, _fabrik_error, True, (_FABRIK_HANDOFF, finish))
        P[solve] = Pt.transpose(2, 0, 1)
        iterations[solve] = its
    return _result(P, T, iterations, tol, batch)


# --------------------------------------------------------------------------------------------------
# CCD with bend limits and hinges


def _rotate_tail(P: np.ndarray, i: int, rot: Rotation, axes: np.ndarray | None) -> None:
    """Rotate joints ``i+1..n`` rigidly about joint ``i`` (and the hinge axes of joints > i)."""
    R = rot.as_matrix()
    pivot = P[:, i : i + 1]
    P[:, i + 1 :] = pivot + _matvec(R[:, None], P[:, i + 1 :] - pivot)
    if axes is not None and i + 1 < axes.shape[1]:
        axes[:, i + 1 :] = _matvec(R[:, None], axes[:, i + 1 :])


def _closest_in_range(want: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The angle in [lo, hi] nearest to ``want`` on the circle (all in radians, want in (-pi, pi])."""
    inside = (want >= lo) & (want <= hi)
    to_lo = np.abs(_wrap(want - lo))
    to_hi = np.abs(_wrap(want - hi))
    return np.where(inside, want, np.where(to_lo < to_hi, lo, hi))


def _ccd_limit_correction(
    P: np.ndarray, i: int, parent: np.ndarray, lo: np.ndarray, hi: np.ndarray, axes: np.ndarray | None
) -> Rotation:
    """Rotation about joint ``i`` that brings its bend angle back into ``[lo, hi]`` (identity if inside)."""
    bone = P[:, i + 1] - P[:, i]
    if axes is not None:
        a = axes[:, i]
        theta = angle_about(parent, bone, a)
        return Rotation.from_rotvec(a * (_closest_in_range(theta, lo, hi) - theta)[:, None])
    return _ball_correction(parent, bone, lo, hi)


def _ball_correction(parent: np.ndarray, bone: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Rotation:
    """Smallest turn of ``bone`` (about the pivot) putting its angle to ``parent`` into ``[lo, hi]``."""
    beta = _angle_between(parent, bone)

    def fallback() -> np.ndarray:
        return any_perpendicular(unit_or(parent, X_AXIS, 1.0))

    # Positive turns about bone x parent move the bone toward the parent; if they are (anti)parallel
    # any perpendicular axis does.
    toward = unit_or(cross(bone, parent), fallback, norm(bone) * norm(parent))
    amount = np.where(beta > hi, beta - hi, np.where(beta < lo, beta - lo, 0.0))
    return Rotation.from_rotvec(toward * amount[:, None])


def _ccd_step(
    P: np.ndarray,
    T: np.ndarray,
    ref: np.ndarray,
    axes: np.ndarray | None,
    lo: np.ndarray | None,
    hi: np.ndarray | None,
) -> None:
    """One CCD sweep in place, from the joint nearest the end effector down to the root."""
    n = P.shape[1] - 1
    for i in range(n - 1, -1, -1):
        pivot = P[:, i]
        e = P[:, n] - pivot
        t = T - pivot
        parent = ref if i == 0 else P[:, i] - P[:, i - 1]
        if axes is not None:
            a = axes[:, i]
            phi = angle_about(e, t, a)
            if lo is not None:
                theta = angle_about(parent, P[:, i + 1] - pivot, a)
                phi = _closest_in_range(_wrap(theta + phi), lo[:, i], hi[:, i]) - theta
            rot = Rotation.from_rotvec(a * phi[:, None])
        else:
            e_x_t = cross(e, t)
            sin_part = norm(e_x_t)
            cos_part = dot(e, t)
            phi = np.arctan2(sin_part, cos_part)
            # e and t antiparallel: any axis perpendicular to e turns it by pi onto t.
            axis = unit_or(e_x_t, lambda e=e: any_perpendicular(unit_or(e, X_AXIS, 1.0)), norm(e) * norm(t))
            rot = Rotation.from_rotvec(axis * phi[:, None])
            if lo is not None:
                bone = rot.apply(P[:, i + 1] - pivot)
                rot = _ball_correction(parent, bone, lo[:, i], hi[:, i]) * rot
        _rotate_tail(P, i, rot, axes)


def _ccd_error(P: np.ndarray, T: np.ndarray, *_: object) -> np.ndarray:
    return norm(P[:, -1] - T)


def _start_error(P: np.ndarray, T: np.ndarray, answered: np.ndarray) -> np.ndarray:
    """Initial error for ``_iterate``; items already answered in closed form count as done (0)."""
    return np.where(answered, 0.0, _ccd_error(P, T))


def _angles(name: str, value: object, n: int, batch: tuple, lo: float, hi: float) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < lo) or np.any(arr > hi):
        raise ValueError(f"{name} must be finite angles in [{lo:.6g}, {hi:.6g}] radians")
    try:
        return np.array(np.broadcast_to(arr, batch + (n,)).reshape(-1, n))
    except ValueError:
        raise ValueError(f"{name} must be a scalar or broadcast to (..., {n}), got shape {arr.shape}") from None


def ccd(
    joints: np.ndarray,
    target: np.ndarray,
    tol: float = 1e-3,
    max_iter: int = 100,
    angle_limits: np.ndarray | float | None = None,
    hinge_axes: np.ndarray | None = None,
    min_angles: np.ndarray | float | None = None,
) -> IKResult:
    """Cyclic coordinate descent: the thesis's pick for the pushing leg (3.6), because it takes limits.

    An iteration is one sweep over joints ``n-1 .. 0`` (tip to root), each rotating the rest of the
    chain about itself to swing the end effector toward the target. Joint ``i`` sits at ``joints[i]``
    and moves bone ``i`` (``joints[i] -> joints[i+1]``); its *parent direction* is bone ``i-1``, and
    for the root the input direction of bone 0 (so the root's limit bounds its swing from the input).

    - ``angle_limits`` (scalar or ``(..., n)``, radians): the maximum bend at each joint.
      Ball joint (no hinge): the unsigned angle between the parent direction and the bone, in [0, pi].
      Hinge joint: the signed angle from the parent direction to the bone about the hinge axis, both
      projected onto its plane, in [-pi, pi]; the range is [``min_angles``, ``angle_limits``].
    - ``min_angles``: the lower bound, ball default 0 (range [0, pi]), hinge default
      ``-angle_limits`` (range [-pi, pi]); a knee bending one way is ``min_angles=0``.
    - ``hinge_axes`` ``(..., n, 3)``: world-space axes in the input pose, one per joint; each joint
      then only rotates about its axis, and the axes turn with the bones above them.

    The input pose is first projected into the limits (root outwards), then each step clamps its own
    joint only: a rigid turn of the tail leaves every other joint's angle unchanged, so the limits
    hold at every joint of the output. Unreachable targets without limits or hinges give the straight
    chain; with them CCD iterates as far as they allow.
    """
    tol = _check_tol(tol)
    max_iter = _check_max_iter(max_iter)
    P, T, L, batch = _prepare_chain(joints, target)
    B, n = L.shape
    ref = (P[:, 1] - P[:, 0]) / L[:, :1]
    axes = None
    if hinge_axes is not None:
        h = check_points("hinge_axes", hinge_axes)
        try:
            h = np.broadcast_to(h, batch + (n, 3)).reshape(-1, n, 3)
        except ValueError:
            raise ValueError(f"hinge_axes must broadcast to (..., {n}, 3), got shape {h.shape}") from None
        hn = norm(h)
        if np.any(hn <= REL_EPS):
            raise ValueError("hinge_axes must be non-zero vectors")
        axes = h / hn[..., None]
    lo = hi = None
    if angle_limits is not None or min_angles is not None:
        hinge = axes is not None
        hi = _angles("angle_limits", np.pi if angle_limits is None else angle_limits, n, batch, 0.0, np.pi)
        if min_angles is None:
            lo = -hi if hinge else np.zeros_like(hi)
        else:
            lo = _angles("min_angles", min_angles, n, batch, -np.pi if hinge else 0.0, np.pi)
        if np.any(lo > hi):
            raise ValueError("min_angles must be <= angle_limits at every joint")
        for i in range(n):  # project the input pose into the limits, root outwards
            parent = ref if i == 0 else P[:, i] - P[:, i - 1]
            _rotate_tail(P, i, _ccd_limit_correction(P, i, parent, lo[:, i], hi[:, i], axes), axes)
    unreachable = np.zeros(B, dtype=bool)
    if lo is None and axes is None:  # free ball joints: the straight chain is the exact answer
        unreachable = norm(T - P[:, 0]) >= _total_length(L)
        _straighten(P, T, L, unreachable)
    state = [P, T, ref, axes, lo, hi]
    iterations, _ = _iterate(state, _start_error(P, T, unreachable), tol, max_iter, _ccd_step, _ccd_error)
    return _result(P, T, iterations, tol, batch)


# --------------------------------------------------------------------------------------------------
# Jacobian family on a chain of ball joints


def _jacobian(P: np.ndarray) -> np.ndarray:
    """Position Jacobian ``(m, 3, 3n)``: column (joint i, axis k) is ``e_k x (end - p_i)``."""
    m, n1, _ = P.shape
    rel = P[:, -1:] - P[:, :-1]  # (m, n, 3)
    cols = cross(np.broadcast_to(np.eye(3), rel.shape[:2] + (3, 3)), rel[:, :, None, :])  # (m, n, k, 3)
    return cols.transpose(0, 3, 1, 2).reshape(m, 3, 3 * (n1 - 1))


def _apply_rotvecs(P: np.ndarray, L: np.ndarray, dtheta: np.ndarray) -> None:
    """Turn joint i by the world rotation vector ``dtheta[:, 3i:3i+3]`` about its own position.

    Applied tip first, so each rotation's pivot is the current joint and the first-order motion is the
    Jacobian's; bone i ends up turned by ``R_0 R_1 ... R_i``. Rebuilt from unit directions and the
    lengths so the bones keep their lengths exactly, iteration after iteration.
    """
    m, n = L.shape
    R = Rotation.from_rotvec(dtheta.reshape(-1, 3)).as_matrix().reshape(m, n, 3, 3)
    d = np.diff(P, axis=1)
    acc = R[:, 0]
    out = np.empty_like(d)
    out[:, 0] = _matvec(acc, d[:, 0])
    for i in range(1, n):
        acc = _matmul(acc, R[:, i])
        out[:, i] = _matvec(acc, d[:, i])
    out /= norm(out)[..., None]
    P[:, 1:] = P[:, :1] + np.cumsum(L[..., None] * out, axis=1)


def _jacobian_solver(
    joints: object, target: object, tol: float, max_iter: int, update: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> IKResult:
    tol = _check_tol(tol)
    max_iter = _check_max_iter(max_iter)
    P, T, L, batch = _prepare_chain(joints, target)
    unreachable = norm(T - P[:, 0]) >= _total_length(L)
    _straighten(P, T, L, unreachable)

    def step(P: np.ndarray, T: np.ndarray, L: np.ndarray) -> None:
        _apply_rotvecs(P, L, update(_jacobian(P), T - P[:, -1]))

    iterations, _ = _iterate([P, T, L], _start_error(P, T, unreachable), tol, max_iter, step, _ccd_error)
    return _result(P, T, iterations, tol, batch)


def _transpose_times(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``Jᵀ e`` for ``J (m, 3, k)``, written out (see ``dot``) so rounding is batch independent."""
    return J[:, 0] * e[:, 0:1] + J[:, 1] * e[:, 1:2] + J[:, 2] * e[:, 2:3]


def jacobian_transpose(joints: np.ndarray, target: np.ndarray, tol: float = 1e-3, max_iter: int = 1000) -> IKResult:
    """Jacobian transpose, ``dθ = α Jᵀe`` with Buss's step ``α = <e, JJᵀe> / |JJᵀe|²`` (for the table).

    Ball joints, each three world-axis rotation DOFs; position-only end-effector task.
    """

    def update(J: np.ndarray, e: np.ndarray) -> np.ndarray:
        g = _transpose_times(J, e)
        jg = (J * g[:, None, :]).sum(axis=-1)
        den = dot(jg, jg)
        alpha = np.where(den > 0.0, dot(e, jg) / np.where(den > 0.0, den, 1.0), 0.0)
        return alpha[:, None] * g

    return _jacobian_solver(joints, target, tol, max_iter, update)


def dls(
    joints: np.ndarray, target: np.ndarray, tol: float = 1e-3, max_iter: int = 1000, damping: float = 1.0
) -> IKResult:
    """Damped least squares, ``dθ = Jᵀ (JJᵀ + λ²I)⁻¹ e`` with ``λ = damping`` (metres), for the table."""
    lam2 = _positive("damping", damping) ** 2

    def update(J: np.ndarray, e: np.ndarray) -> np.ndarray:
        A = (J[:, :, None, :] * J[:, None, :, :]).sum(axis=-1) + lam2 * np.eye(3)
        f = np.linalg.solve(A, e[..., None])[..., 0]
        return _transpose_times(J, f)

    return _jacobian_solver(joints, target, tol, max_iter, update)


def _clamp_max_abs(w: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Scale ``w`` along its last axis so its largest |component| is at most ``limit`` (Buss & Kim)."""
    biggest = np.max(np.abs(w), axis=-1)
    scale = np.where(biggest > limit, limit / np.where(biggest > 0.0, biggest, 1.0), 1.0)
    return w * scale[..., None]


def svd_dls(
    joints: np.ndarray, target: np.ndarray, tol: float = 1e-3, max_iter: int = 1000, max_angle: float = np.pi / 4
) -> IKResult:
    """Selectively damped least squares (Buss & Kim 2005), ``max_angle`` = their γ_max, for the table.

    Per singular triple (σ_i, u_i, v_i) of J: α_i = u_iᵀe, N_i = |u_i| = 1 (one end effector),
    M_i = σ_i⁻¹ Σ_j |v_ji| |J_j| , γ_i = min(1, N_i/M_i) γ_max, φ_i = clamp(σ_i⁻¹ α_i v_i, γ_i);
    dθ = clamp(Σ φ_i, γ_max). Singular values below 1e-12 σ_max carry no step.
    """
    gamma_max = _positive("max_angle", max_angle)

    def update(J: np.ndarray, e: np.ndarray) -> np.ndarray:
        U, S, Vt = np.linalg.svd(J, full_matrices=False)  # (m,3,3), (m,3), (m,3,3n)
        alpha = _transpose_times(U, e)
        col_norms = np.sqrt(J[:, 0] * J[:, 0] + J[:, 1] * J[:, 1] + J[:, 2] * J[:, 2])  # ρ_j
        live = S > 1e-12 * S[:, :1]
        inv_s = np.where(live, 1.0 / np.where(live, S, 1.0), 0.0)
        M = inv_s * (np.abs(Vt) * col_norms[:, None, :]).sum(axis=-1)
        gamma = np.where(M > 1.0, 1.0 / np.where(M > 1.0, M, 1.0), 1.0) * gamma_max
        phi = (inv_s * alpha)[..., None] * Vt  # (m, 3, 3n)
        phi = _clamp_max_abs(phi, gamma)
        return _clamp_max_abs(phi.sum(axis=1), np.asarray(gamma_max))

    return _jacobian_solver(joints, target, tol, max_iter, update)
