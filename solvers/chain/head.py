"""At each output frame the head is moved to a free spot within reach (outside every capsule, above the
ground) and the chain re-posed to reach it with exact link lengths."""

from __future__ import annotations

import numpy as np

from .capsules import CapsuleTrack
from .kernels import TINY, dot, prefix_sum, safe_normals, segment_closest, seq_sum

_TARGET_CAPSULES = 3  # capsules per pass in the head's free-spot search (a corner of three)
_TARGET_ITERS = 64  # projections when searching a free spot for the head (early exit when found)
_GN_ITERS = 8  # Gauss-Newton iterations to reach it, then FABRIK iterations if needed
_FABRIK_ITERS = 64
_REACH_TOL = 1e-8  # m, well inside _HEAD_FIX_MARGIN
_HEAD_FIX_MARGIN = 1e-7  # m; the head fix aims this far outside a surface so the output is clean
_TARGET_ROUNDING = 1e-12  # m: a violation this small is rounding on the margin's surface, not a constraint (a
#   head already there never met ``p <= 0`` exactly and took all _TARGET_ITERS steps of 1e-17 m, 15 ms)


def head_target(
    head: np.ndarray,
    x0: np.ndarray,
    reach: float,
    head_radius: float,
    floor_head: float,
    radius: np.ndarray,
    cap: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """A head position near ``head`` (m, 3) outside every capsule (radii ``radius``, (m, K)) by a tiny
    margin, above the ground and within ``reach`` of the anchor x0 (m, 3).

    Each pass linearises the constraints that matter (ground, the three deepest capsules, the reach
    sphere) as ``n_i . step >= p_i`` and takes the minimum-norm step meeting the violated ones as
    equalities (``step = sum a_i n_i``, a 5x5 Gram solve), adding any the step would break: one pass
    of an active-set method, so wedges (head between the ground and a leg, between arm and torso, or a
    taut chain against a capsule) converge in a few passes where alternating projections crawl. The
    sets are not convex, so this is a best effort: with no free spot in reach (e.g. the anchor deep
    inside a capsule) it returns the last point.
    """
    h = head.copy()
    m = h.shape[0]
    rows = np.arange(m)
    nc = _TARGET_CAPSULES + 2
    nrm = np.zeros((m, nc, 3))
    nrm[:, 0, 2] = 1.0
    p = np.full((m, nc), -np.inf)
    reg = 1e-9 * np.eye(nc)
    for _ in range(_TARGET_ITERS):
        p[:, 0] = floor_head + _HEAD_FIX_MARGIN - h[:, 2]
        if cap is not None:
            a, ab, inv = cap
            _, d, dist = segment_closest(h[:, None], a, ab, inv)
            pen = radius + head_radius + _HEAD_FIX_MARGIN - dist
            order = np.argsort(-pen, axis=1, kind="stable")[:, :_TARGET_CAPSULES]
            for slot in range(order.shape[1]):
                k = order[:, slot]
                p[:, 1 + slot] = pen[rows, k]
                nrm[:, 1 + slot] = safe_normals(d[rows, k], dist[rows, k], lambda h=h: x0 - h, ab[rows, k])
        rv = h - x0
        rl = np.sqrt(dot(rv, rv))
        nrm[:, -1] = -rv / np.maximum(rl, TINY)[:, None]
        p[:, -1] = rl - reach
        if p.max() <= _TARGET_ROUNDING:
            break
        act = p > 0.0
        gram = dot(nrm[:, :, None, :], nrm[:, None, :, :])
        for _round in range(2):
            both = act[:, :, None] & act[:, None, :]
            g = np.where(both, gram, np.eye(nc)) + reg
            coef = np.linalg.solve(g, np.where(act, p, 0.0)[..., None])[..., 0]
            step = seq_sum(np.where(act, coef, 0.0)[..., None] * nrm, axis=1)
            broken = ~act & (p - dot(nrm, step[:, None, :]) > 1e-12)
            if not broken.any():
                break
            act |= broken
        sl = np.sqrt(dot(step, step))
        step *= np.minimum(1.0, 0.5 * reach / np.maximum(sl, TINY))[:, None]
        h = h + step
        rv = h - x0
        rl = np.sqrt(dot(rv, rv))
        h = np.where((rl > reach)[:, None], x0 + rv * (reach / np.maximum(rl, TINY))[:, None], h)
    return h


def _place(xs: np.ndarray, i: int, j: int, seg: float, floor: np.ndarray | None) -> None:
    """Put particle i at distance ``seg`` from particle j along its bearing from j; with ``floor``
    (heights per particle) tilt the link up, at the same length, if it would end below particle i's
    floor. Bearings of coincident particles default to -Z, horizontal ones to +X."""
    dv = xs[i] - xs[j]
    dl = np.sqrt(dot(dv, dv))
    dv = np.where((dl > TINY)[:, None], dv / np.maximum(dl, TINY)[:, None], np.array([0.0, 0.0, -1.0]))
    new = xs[j] + seg * dv
    if floor is not None and i > 0:
        low = new[:, 2] < floor[i]
        if low.any():
            dz = np.clip(floor[i] - xs[j][:, 2], -seg, seg)
            hl = np.sqrt(dv[:, 0] ** 2 + dv[:, 1] ** 2)
            hx = np.where(hl > 1e-9, dv[:, 0] / np.maximum(hl, TINY), 1.0)
            hy = np.where(hl > 1e-9, dv[:, 1] / np.maximum(hl, TINY), 0.0)
            hn = np.sqrt(np.maximum(seg * seg - dz * dz, 0.0))
            lifted = np.stack([xs[j][:, 0] + hx * hn, xs[j][:, 1] + hy * hn, xs[j][:, 2] + dz], axis=1)
            new = np.where(low[:, None], lifted, new)
    xs[i] = new


def reach_ik(xs: np.ndarray, seg: float, target: np.ndarray, floor: np.ndarray) -> None:
    """Move the chain xs (P, m, 3) so the head is at ``target`` (reachable), keeping the anchor and
    every link length exact and the joints above ``floor`` (P,) heights.

    Gauss-Newton on the unit link directions first (the head is x0 + L sum_j u_j): the minimum-norm
    tangential change ``L sum_j (I - u_j u_j^T) lam = target - head``, then renormalise; quadratic near
    the solution and cheap. Where that does not converge (a straight chain pulled along itself) or puts
    joints under the ground: FABRIK (Aristidou & Lasenby, "FABRIK: a fast, iterative solver for the
    inverse kinematics problem", Graphical Models 2011) with each placement lifted to the floor; its
    forward pass ends every iteration with exact lengths from the anchor.
    """
    n = xs.shape[0] - 1
    x0 = xs[0].copy()
    tv = target - x0
    tl = np.sqrt(dot(tv, tv))

    def missed() -> np.ndarray:
        return np.abs(target - xs[-1]).max(axis=1) > _REACH_TOL

    # every step below touches only the characters that still need it, so that a batched run stays
    # bit-identical to single runs
    full = tl >= seg * n * (1.0 - 1e-6)
    if full.any():  # at full reach the answer is the straight chain (FABRIK converges slowly there)
        f = np.nonzero(full)[0]
        ys = x0[f] + (np.arange(n + 1) * seg)[:, None, None] * (tv[f] / tl[f, None])[None]
        for i in range(1, n + 1):  # a joint of a straight chain can only be low if the anchor is
            _place(ys, i, i - 1, seg, floor)
        xs[:, f] = ys
    eye = np.eye(3)
    todo = ~full & missed()
    for _ in range(_GN_ITERS):
        if not todo.any():
            break
        g = np.nonzero(todo)[0]
        ys = xs[:, g]
        u = (ys[1:] - ys[:-1]) / seg
        mat = (1.0 + 1e-6) * n * eye - seq_sum(u[..., :, None] * u[..., None, :], axis=0)
        lam = np.linalg.solve(mat, (target[g] - ys[-1])[..., None] / seg)[..., 0]
        u += lam[None] - dot(u, lam[None])[..., None] * u
        u /= np.sqrt(dot(u, u))[..., None]
        prefix_sum(u)
        ys[1:] = ys[:1] + seg * u
        xs[:, g] = ys
        todo[g] = np.abs(target[g] - ys[-1]).max(axis=1) > _REACH_TOL
    todo = missed() | (xs[1:, :, 2] < floor[1:, None]).any(axis=0)
    for _ in range(_FABRIK_ITERS):
        if not todo.any():
            return
        g = np.nonzero(todo)[0]
        ys = xs[:, g]
        ys[-1] = target[g]
        for i in range(n - 1, -1, -1):
            _place(ys, i, i + 1, seg, floor)
        ys[0] = x0[g]
        for i in range(1, n + 1):
            _place(ys, i, i - 1, seg, floor)
        xs[:, g] = ys
        todo[g] = np.abs(target[g] - ys[-1]).max(axis=1) > _REACH_TOL


def fix_head(
    x: np.ndarray,
    seg: float,
    head_radius: float,
    floor: np.ndarray,
    caps: CapsuleTrack | None,
    cap_now: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    radius: np.ndarray | None = None,
) -> None:
    """Take the head out of every capsule and above the ground keeping each link length exact and the
    joints above their ``floor`` (P,): find a free reachable spot (``head_target``), then reach it
    (``reach_ik``). Lengths always win: if no free spot is in reach, the head is left where the search
    ended. ``radius`` (C, K) replaces the capsules' radii per character (a disarmed target: −inf)."""
    head = x[-1]
    floor_head = float(floor[-1])
    need = head[:, 2] < floor_head
    if caps is not None:
        radius = np.broadcast_to(caps.radius, (x.shape[1], caps.k)) if radius is None else radius
        a, ab, inv = cap_now
        _, _, dist = segment_closest(head[:, None], a, ab, inv)
        need |= (radius + head_radius - dist).max(axis=1) > 0.0
    if not need.any():
        return
    idx = np.nonzero(need)[0]
    cap = None if caps is None else (a[idx], ab[idx], inv[idx])
    radius = np.zeros((len(idx), 0)) if caps is None else radius[idx]
    reach = seg * (x.shape[0] - 1) * (1.0 - 1e-9)
    target = head_target(head[idx], x[0, idx], reach, head_radius, floor_head, radius, cap)
    xs = x[:, idx]
    reach_ik(xs, seg, target, floor)
    x[:, idx] = xs
