"""The chain's arithmetic on particle-major arrays (P, C, 3): every operation elementwise or a sequential
sum, so that a character's result does not depend on the batch it is in."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.linalg.lapack import dptsv as _dptsv

from .spec import ChainSpec

try:  # np.clip's ufunc and np.count_nonzero's C function, without their Python wrappers (numpy 2 moved them)
    from numpy._core.multiarray import count_nonzero as count_nonzero
    from numpy._core.umath import clip as _clip
except ImportError:
    from numpy.core.multiarray import count_nonzero as count_nonzero
    from numpy.core.umath import clip as _clip

TINY = 1e-12  # m; a segment shorter than this has no defined direction
ON_AXIS = 1e-9  # m: a point this close to a capsule's axis has no push-out normal (safe_normals)
FLAT = 1e-9  # a link this close to vertical has no heading on the ground (ground_project)
LOOP_CUMSUM_MIN_BATCH = 48  # from this many characters a loop of adds beats np.cumsum(axis=0)


def dot(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None, prod: np.ndarray | None = None) -> np.ndarray:
    """Dot product over the last axis (3-vectors, or 2 for ground friction), always as (p0 + p1) + p2.
    Not einsum (its SIMD/FMA kernels depend on the memory layout) nor add.reduce (its order depends on
    the shape, and it is slow for a short last axis): either would let a character's result depend on
    the batch it is in. ``out`` and ``prod`` (the products) are optional buffers, for the hot loop."""
    p = np.multiply(a, b, out=prod)
    return sum_parts([p[..., i] for i in range(p.shape[-1])], out)


def sum_parts(parts: Sequence[np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
    """``dot``'s sum of the products' components (at least two), in its order: (p0 + p1) + p2."""
    out = np.add(parts[0], parts[1], out=out)
    for part in parts[2:]:
        out += part
    return out


def seq_sum(a: np.ndarray, axis: int) -> np.ndarray:
    """Sum along ``axis`` strictly in index order (np.sum may switch to pairwise order depending on the
    array's shape, which would make a character's result depend on the batch)."""
    return np.take(np.add.accumulate(a, axis=axis), -1, axis=axis)


def hermite_substeps(p: np.ndarray, substeps: int) -> np.ndarray:
    """Anchor at the end of every substep, (n_sub, C, 3), from frames p (C, F, 3).

    A Catmull-Rom cubic Hermite through the frame samples: C1, so the anchor's velocity is continuous
    across frames, where a linear interpolation would jerk the chain at every frame.
    """
    c, f, _ = p.shape
    if f < 2:
        return np.empty((0, c, 3))
    m = np.empty_like(p)
    m[:, 1:-1] = 0.5 * (p[:, 2:] - p[:, :-2])
    m[:, 0] = p[:, 1] - p[:, 0]
    m[:, -1] = p[:, -1] - p[:, -2]
    u = np.arange(1, substeps + 1, dtype=np.float64) / substeps
    u2, u3 = u * u, u * u * u
    basis = [(2 * u3 - 3 * u2 + 1), (u3 - 2 * u2 + u), (-2 * u3 + 3 * u2), (u3 - u2)]
    h00, h10, h01, h11 = (b[None, None, :, None] for b in basis)
    s = h00 * p[:, :-1, None] + h10 * m[:, :-1, None] + h01 * p[:, 1:, None] + h11 * m[:, 1:, None]
    s[:, :, -1] = p[:, 1:]  # exact on the frames
    return np.ascontiguousarray(s.reshape(c, (f - 1) * substeps, 3).transpose(1, 0, 2))


def initial_state(x0: np.ndarray, spec: ChainSpec, floor: np.ndarray) -> np.ndarray:
    """(P, C, 3): hanging straight down from x0 (C, 3); where the ground stops it, lying along +X."""
    n, seg = spec.link_count, spec.segment_length
    x = np.empty((n + 1,) + x0.shape)
    x[0] = x0
    for i in range(1, n + 1):  # initialisation only
        prev = x[i - 1]
        dz = np.clip(prev[:, 2] - np.maximum(prev[:, 2] - seg, floor[i]), -seg, seg)
        x[i, :, 0] = prev[:, 0] + np.sqrt(np.maximum(seg * seg - dz * dz, 0.0))
        x[i, :, 1] = prev[:, 1]
        x[i, :, 2] = prev[:, 2] - dz
    return x


def prefix_sum(d: np.ndarray) -> None:
    """In-place cumulative sum along axis 0, always in the same sequential order (batch-independent)."""
    if d.shape[1] < LOOP_CUMSUM_MIN_BATCH:
        np.cumsum(d, axis=0, out=d)
    else:
        for j in range(1, d.shape[0]):
            d[j] += d[j - 1]


def project_lengths(
    x: np.ndarray,
    seg: float,
    fallback: np.ndarray,
    d: np.ndarray | None = None,
    ln: np.ndarray | None = None,
) -> None:
    """Exact inextensibility: keep each segment's direction, set its length to ``seg``, rebuild from the
    anchor. A zero-length segment takes its direction from ``fallback`` positions, else -Z."""
    if d is None or ln is None:
        d = np.empty(x[1:].shape)
        ln = np.empty(d.shape[:-1])
    np.subtract(x[1:], x[:-1], out=d)
    ln[...] = dot(d, d)
    np.sqrt(ln, out=ln)
    if ln.min() > TINY:
        d /= ln[..., None]
    else:
        fb = fallback[1:] - fallback[:-1]
        fl = np.sqrt(dot(fb, fb))
        down = np.array([0.0, 0.0, -1.0])
        fb = np.where((fl > TINY)[..., None], fb / np.maximum(fl, TINY)[..., None], down)
        d[...] = np.where((ln > TINY)[..., None], d / np.maximum(ln, TINY)[..., None], fb)
    prefix_sum(d)
    d *= seg
    np.add(d, x[:1], out=x[1:])


def reachable_floors(floor: np.ndarray, seg: float) -> np.ndarray:
    """Lowest allowed height per particle: its own floor, raised so that every later particle's floor
    stays within reach (``eff_i = max_{k>=i} floor_k - (k - i) L``). A big head resting on the ground
    thus lifts the last links towards its centre instead of leaving a rise no link could span."""
    eff = floor.astype(np.float64).copy()
    for i in range(eff.size - 2, 0, -1):
        eff[i] = max(eff[i], eff[i + 1] - seg)
    return eff


def ground_project(x: np.ndarray, seg: float, floor: np.ndarray) -> None:
    """Lift particles above their floor heights (N, 1) without changing any link length.

    Follow-the-leader with a floor: ``z_i = max(z_{i-1} + L uz_i, floor_i)`` keeping each link's
    heading. That recursion is a max-plus scan, so it vectorises: with ``S_i = L sum_{j<=i} uz_j``,
    ``z_i = S_i + max(z_0, max_{k<=i} floor_k - S_k)`` (a prefix sum and a prefix max). Each link's
    horizontal part is then rescaled so its length stays exactly L. A rise steeper than one link
    (anchor under the ground) is clipped: lengths win. Only characters with a low particle are touched
    (recomputing the others would change their last bits, and so a batched run).
    """
    low = (x[1:, :, 2] < floor).any(axis=0)
    if not low.any():
        return
    idx = np.nonzero(low)[0]
    xs = x[:, idx]
    u = (xs[1:] - xs[:-1]) / seg
    z0 = xs[0, :, 2]
    s = u[..., 2] * seg
    np.cumsum(s, axis=0, out=s)
    z = np.maximum.accumulate(floor - s, axis=0)
    np.maximum(z, z0, out=z)
    z += s
    dz = np.diff(z, axis=0, prepend=z0[None])
    np.clip(dz, -seg, seg, out=dz)
    hl = np.sqrt(u[..., 0] ** 2 + u[..., 1] ** 2)
    scale = np.sqrt(np.maximum(seg * seg - dz * dz, 0.0)) / np.maximum(hl, TINY)
    dxy = u[..., :2] * scale[..., None]
    flat = hl <= FLAT  # a vertical link has no heading: lay it along +X
    if flat.any():
        dxy[..., 0] = np.where(flat, np.sqrt(np.maximum(seg * seg - dz * dz, 0.0)), dxy[..., 0])
        dxy[..., 1] = np.where(flat, 0.0, dxy[..., 1])
    prefix_sum(dxy)
    xs[1:, :, :2] = xs[:1, :, :2] + dxy
    prefix_sum(dz)
    xs[1:, :, 2] = z0 + dz
    x[:, idx] = xs


def solve_blocks(diag: np.ndarray, off: np.ndarray, rhs: np.ndarray, n: int) -> None:
    """Solve each character's tridiagonal block alone (rare path, after the batched call reported a
    non-positive-definite block); a block that fails gets lambda = 0 (no correction this substep, the
    exact pass still holds the lengths), the others the same bits as in the batched call."""
    for k in range(rhs.shape[0]):
        sol, info = _dptsv(diag[k * n : (k + 1) * n], off[k, :-1], rhs[k])[2:]
        rhs[k] = sol if info == 0 else 0.0


class ClosestWork:
    """Buffers for :func:`segment_closest` of points against segments broadcast to ``shape`` (…, 3), and
    their views, made once so the substep loop allocates nothing. The vectors are stored component-major
    (``dot`` then adds contiguous runs)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        lead = shape[:-1]
        base = np.empty((3, shape[-1]) + lead)  # ap, prod, d, each (component, ...)
        last = (*range(1, len(shape)), 0)
        self.ap, self.prod, self.d = base[0].transpose(last), base[1].transpose(last), base[2].transpose(last)
        self.parts = [base[1, i] for i in range(shape[-1])]
        self.t, self.dist = np.empty(lead), np.empty(lead)
        self.t_col = self.t[..., None]
        self.zero, self.one = np.zeros(lead), np.empty(lead)  # clip's bounds (a scalar costs a conversion)
        self.one.fill(1.0)


def segment_closest(
    p: np.ndarray, a: np.ndarray, ab: np.ndarray, inv_ab2: np.ndarray, work: ClosestWork | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points p against segments a + t ab (broadcasting): (t, d = p - closest point, |d|), in ``work``'s
    buffers when given (they are overwritten by the next call)."""
    w = ClosestWork(np.broadcast(p, a, ab).shape) if work is None else work
    np.subtract(p, a, out=w.ap)
    np.multiply(w.ap, ab, out=w.prod)
    t = sum_parts(w.parts, w.t)  # dot(ap, ab)
    t *= inv_ab2
    _clip(t, w.zero, w.one, out=t)  # np.clip's own ufunc, without its wrappers
    np.subtract(w.ap, np.multiply(w.t_col, ab, out=w.prod), out=w.d)
    np.multiply(w.d, w.d, out=w.prod)
    dist = sum_parts(w.parts, w.dist)  # dot(d, d)
    return t, w.d, np.sqrt(dist, out=dist)


def safe_normals(d: np.ndarray, dist: np.ndarray, fallback: Callable[[], np.ndarray], ab: np.ndarray) -> np.ndarray:
    """Unit push-out normals d/|d|. A point exactly on a capsule's axis has none; then use
    ``fallback()`` (the way back to where it came from), else a fixed perpendicular of the axis, else
    +Z: always defined and deterministic."""
    n = d / np.maximum(dist, TINY)[..., None]
    bad = dist <= ON_AXIS
    if bad.any():
        fb = np.broadcast_to(fallback(), d.shape)
        fl = np.sqrt(dot(fb, fb))
        ax = np.broadcast_to(ab, d.shape)
        p1 = np.cross(ax, np.array([1.0, 0.0, 0.0]))
        p2 = np.cross(ax, np.array([0.0, 1.0, 0.0]))
        use2 = dot(p1, p1) < dot(p2, p2)
        perp = np.where(use2[..., None], p2, p1)
        pl = np.sqrt(dot(perp, perp))
        alt = np.where((pl > 1e-9)[..., None], perp / np.maximum(pl, TINY)[..., None], np.array([0.0, 0.0, 1.0]))
        alt = np.where((fl > 1e-9)[..., None], fb / np.maximum(fl, TINY)[..., None], alt)
        n = np.where(bad[..., None], alt, n)
    return n
