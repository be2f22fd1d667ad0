"""The capsules over the substeps of a frame, which particle-capsule contacts act, and the head's touches
of a target."""

from __future__ import annotations

import numpy as np

from .kernels import TINY, ClosestWork, count_nonzero, dot, segment_closest, sum_parts
from .spec import Capsules


def substep_fractions(substeps: int) -> np.ndarray:
    """(substeps,) how far into a frame each substep ends: 1/S, 2/S, …, 1."""
    return np.arange(1, substeps + 1) / substeps


class CapsuleTrack:
    """Capsules as (F, C, K, 3), interpolated linearly inside each frame."""

    def __init__(self, caps: Capsules, c: int, f_out: int, settle: int) -> None:
        a, b = caps.a, caps.b
        if a.ndim == 3:
            a, b = a[None], b[None]
        if a.shape[0] not in (1, c):
            raise ValueError(f"capsules must be (F, K, 3) or per character ({c}, F, K, 3), got {caps.a.shape}")
        if a.shape[1] != f_out:
            raise ValueError(f"capsules must have as many frames as the anchor ({f_out}), got {a.shape[1]}")
        if settle:
            a = np.concatenate([np.repeat(a[:, :1], settle, axis=1), a], axis=1)
            b = np.concatenate([np.repeat(b[:, :1], settle, axis=1), b], axis=1)
        shape = (c,) + a.shape[1:]
        # copies (never read-only views), so the compiled kernels always see arrays of one type
        self.a = np.array(np.broadcast_to(a, shape).transpose(1, 0, 2, 3), order="C")
        self.b = np.array(np.broadcast_to(b, shape).transpose(1, 0, 2, 3), order="C")
        self.da = np.diff(self.a, axis=0)
        self.db = np.diff(self.b, axis=0)
        self.radius = caps.radius
        self.is_target = np.array(caps.is_target)  # (K,) bool, writable (the compiled kernels take it)
        self.target_idx = np.nonzero(self.is_target)[0]
        self.k = caps.count
        self._u: np.ndarray | None = None  # interval's substep fractions, and within's buffers, made once
        self._work: ClosestWork | None = None

    def at(self, frame: int, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, ab, 1/|ab|^2), each (C, K, ...), at fraction u of the interval frame -> frame + 1."""
        if frame >= self.a.shape[0] - 1:
            a, b = self.a[-1], self.b[-1]
        else:
            a = self.a[frame] + u * self.da[frame]
            b = self.b[frame] + u * self.db[frame]
        ab = b - a
        return a, ab, 1.0 / np.maximum(dot(ab, ab), TINY)

    def interval(self, frame: int, substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, ab, 1/|ab|^2), each (substeps, C, K, ...), at the end of every substep of the interval
        ``frame`` -> ``frame`` + 1 (a frame before the last): the arithmetic of :meth:`at`, done once per
        frame for all substeps (the last is ``at(frame, 1.0)``)."""
        if self._u is None or self._u.shape[0] != substeps:
            self._u = substep_fractions(substeps)[:, None, None, None]
            self._work = ClosestWork((substeps,) + self.a.shape[1:])
        a = self.a[frame] + self._u * self.da[frame]
        ab = self.b[frame] + self._u * self.db[frame] - a
        return a, ab, 1.0 / np.maximum(dot(ab, ab), TINY)

    def travel(self, frame: int, ks: np.ndarray) -> float:
        """The farthest any end of the capsules ``ks`` moves over the interval ``frame`` -> ``frame`` + 1."""
        da, db = self.da[frame][:, ks], self.db[frame][:, ks]
        return float(np.sqrt(np.maximum(dot(da, da), dot(db, db)).max(initial=0.0)))

    def within(
        self, anchors: np.ndarray, interval: tuple[np.ndarray, np.ndarray, np.ndarray], reach: np.ndarray
    ) -> np.ndarray:
        """Indices of the capsules that some character's chain could touch in an interval: ``anchors``
        (S, C, 3) are the anchor at the interval's substeps, ``interval`` the capsules there
        (:meth:`interval`), ``reach`` (K,) how far from the anchor a particle's surface can get, capsule
        radius included. The others are skipped that frame, which changes nothing: they would push no
        particle (their overlaps are all negative)."""
        _, _, dist = segment_closest(anchors[:, :, None, :], *interval, self._work)
        return np.nonzero((dist <= reach).any(axis=(0, 1)))[0]

    def holding(
        self, anchors: np.ndarray, interval: tuple[np.ndarray, np.ndarray, np.ndarray], anchor_radius: float
    ) -> np.ndarray:
        """(C, K): the targets that the anchor (S, C, 3), its radius ``anchor_radius`` included, is inside at
        some substep of ``interval`` (:meth:`interval`). While it is, the chain passes through that target:
        :func:`armed_contacts`' reason, at any frame (a step back's recovery carries the handle's tip back
        into a close opponent)."""
        _, _, dist = segment_closest(anchors[:, :, None, :], *interval, self._work)
        return (dist < self.radius + anchor_radius).any(axis=0) & self.is_target

    def point_velocity(self, frame: int, t: np.ndarray, fps: float) -> np.ndarray:
        """Velocity (C, K, 3) of the axis points at parameter t (C, K) during the interval ``frame``."""
        if frame >= self.a.shape[0] - 1:
            return np.zeros(t.shape + (3,))
        va, vb = self.da[frame] * fps, self.db[frame] * fps
        return va + t[..., None] * (vb - va)


MARGIN_SLACK = 1e-9  # m by which a particle's clearance must exceed what it and the capsules moved, for
#   FrameCapsules.clear to skip a test: far more than the distances' rounding (1e-15 m), so a skipped test is
#   one that would have found no overlap


class FrameCapsules:
    """The reachable capsules over each frame's substeps against the chain's N particles, for the substep
    loop.

    Each substep tests N·C·k particle-capsule pairs. Tiled here per particle and stored component-major
    (each coordinate of all the pairs one contiguous run), that test is a few ufunc calls on flat arrays
    instead of broadcasts over (N, C, k, 3) with an inner loop of 3: the same arithmetic on the same
    pairs (``segment_closest``), so the same bits, in about 60% of the time. The buffers are made once per
    run and again only when the number of reachable capsules changes.

    Most substeps need no test at all (:meth:`clear`): the chain is seldom within centimetres of the body,
    and a particle's distance to a capsule changes by no more than the particle and the capsule's ends
    have moved since it was measured.
    """

    def __init__(self, rr: np.ndarray, x_dyn: np.ndarray) -> None:
        """``rr`` (N, K): each particle's and capsule's radii, added; ``x_dyn`` (N, C, 3): the particles."""
        self.rr_all = rr
        self.x_dyn = x_dyn.transpose(2, 0, 1)[..., None]  # (3, N, C, 1): a view, read at each substep
        self.shape = (0, 0, 0)
        # flat views (numpy's fast path for small arrays): the particles, where the last test found them,
        # their moves since, and their clearances then
        if not x_dyn.flags.c_contiguous:
            raise ValueError("x_dyn must be C-contiguous (its flat view is read at every substep)")
        self.x_flat, self.x_test = x_dyn.reshape(-1), np.empty(x_dyn.size)
        self.delta = np.empty(x_dyn.size)
        self.delta_parts = [self.delta.reshape(-1, 3)[:, i] for i in range(3)]
        self.margin, self.moved = np.empty(x_dyn.size // 3), np.empty(x_dyn.size // 3)
        self.ok = np.empty(x_dyn.size // 3, dtype=bool)
        self.tested_at = -1  # the substep of this frame whose test set the margins (-1: none yet)
        self.travelled = np.zeros((1, self.margin.size))  # [j]: how far the capsules' ends move in j substeps
        self.allowed = np.zeros_like(self.travelled)  # [j]: how far (squared) a particle may move in j substeps

    def load(self, interval: tuple[np.ndarray, np.ndarray, np.ndarray], ks: np.ndarray, travel: float) -> None:
        """The capsules ``ks`` over the substeps of a frame's ``interval`` (``CapsuleTrack.interval``);
        ``travel`` is the farthest any of their ends moves over the frame."""
        every = ks.size == interval[2].shape[-1]
        self.a_k, self.ab, self.inv_k = interval if every else (arr[:, :, ks] for arr in interval)  # (S, C, k, …)
        substeps, c, k = self.inv_k.shape
        n = self.rr_all.shape[0]
        if self.shape != (n, c, k):
            self.shape = (n, c, k)
            m = n * c * k
            # one substep's capsules, tiled per particle (filled by overlaps, for the substeps it tests)
            self.a_cm, self.ab_cm, self.inv = np.empty((3, n, c, k)), np.empty((3, n, c, k)), np.empty((n, c, k))
            self.a, self.ab_pairs, self.inv_flat = (
                self.a_cm.reshape(3, m).T,
                self.ab_cm.reshape(3, m).T,
                self.inv.reshape(m),
            )
            self.rr = np.empty(m)
            self.points = np.empty((3, n, c, k))
            self.pairs = self.points.reshape(3, m).T
            self.work = ClosestWork((m, 3))
            self.pen = np.empty(m)
            self.zero, self.hit = np.zeros(m), np.empty(m, dtype=bool)
        np.copyto(self.rr.reshape(n, c, k), self.rr_all[:, None, ks])
        self.tested_at = -1
        if self.travelled.shape[0] != substeps:
            self.travelled, self.allowed = (
                np.empty((substeps, self.margin.size)),
                np.empty((substeps, self.margin.size)),
            )
        self.travelled[:] = (np.arange(substeps) * (travel / substeps))[:, None]

    def clear(self, s: int) -> bool:
        """Whether no particle can overlap a capsule at substep ``s``, so that :meth:`overlaps` would find
        nothing: each particle has moved, since this frame's last test, by less than its clearance then
        less what the capsules' ends have moved since (a point's distance to a segment is 1-Lipschitz in
        the point and in the segment's ends)."""
        if self.tested_at < 0:
            return False
        np.subtract(self.x_flat, self.x_test, out=self.delta)
        np.multiply(self.delta, self.delta, out=self.delta)
        moved = sum_parts(self.delta_parts, self.moved)  # squared, as ``allowed``
        return count_nonzero(np.less(moved, self.allowed[s - self.tested_at], out=self.ok)) == moved.size

    def overlaps(self, s: int) -> np.ndarray:
        """(N·C·k,) how deep each particle is in each capsule at the end of substep ``s``; the pairs'
        closest points stay in :meth:`pairs_found` until the next call. Each particle's clearance (its
        least distance to a capsule's surface) is kept for :meth:`clear`."""
        np.copyto(self.points, self.x_dyn)
        np.copyto(self.a_cm, self.a_k[s].transpose(2, 0, 1)[:, None])
        np.copyto(self.ab_cm, self.ab[s].transpose(2, 0, 1)[:, None])
        np.copyto(self.inv, self.inv_k[s])
        _, _, dist = segment_closest(self.pairs, self.a, self.ab_pairs, self.inv_flat, self.work)
        pen = np.subtract(self.rr, dist, out=self.pen)
        margin = self.margin.reshape(self.shape[:2])
        np.maximum.reduce(pen.reshape(self.shape), axis=2, out=margin)
        np.negative(margin, out=margin)
        margin -= MARGIN_SLACK
        allowed = np.subtract(self.margin, self.travelled, out=self.allowed)  # clearance left after j substeps
        np.maximum(allowed, 0.0, out=allowed)
        np.multiply(allowed, allowed, out=allowed)
        np.copyto(self.x_test, self.x_flat)
        self.tested_at = s
        return pen

    def touching(self, pen: np.ndarray) -> bool:
        """Whether any of the depths ``pen`` (N·C·k,) is positive (as ``pen.max() > 0`` for finite depths)."""
        return bool(count_nonzero(np.greater(pen, self.zero, out=self.hit)))

    def pairs_found(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The last :meth:`overlaps` as (N, C, k) arrays: (t, d = particle - closest point (…, 3), |d|, depth)."""
        w, shape = self.work, self.shape
        d = w.d.T.reshape((3,) + shape).transpose(1, 2, 3, 0)
        return w.t.reshape(shape), d, w.dist.reshape(shape), self.pen.reshape(shape)


def armed_contacts(
    x: np.ndarray, track: CapsuleTrack, cap_now: tuple[np.ndarray, np.ndarray, np.ndarray], radii: np.ndarray
) -> np.ndarray:
    """(P, C, K) booleans for the particles ``x`` (anchor first): which particle-capsule contacts act.
    Every body capsule acts; so does a target, except on the particles inside it when the anchor starts
    inside it too (those join once they leave it).

    Why: a target standing closer than the weapon's rest pose (a step back's reason) holds the handle's
    tip inside it; pushing a chain anchored inside a capsule out of it cannot succeed, and trying flung
    the head at 30-160 m/s. The opponent's capsule is a stand-in: the chain passes through it until free.
    """
    a, ab, inv = cap_now
    _, _, dist = segment_closest(x[:, :, None, :], a, ab, inv)
    inside = dist < track.radius[None, None, :] + radii[:, None, None]
    stuck = inside[0] & track.is_target[None, :]  # (C, K): the anchor starts inside this target
    return ~(inside[1:] & stuck[None])


def head_radii(track: CapsuleTrack | None, armed: np.ndarray | None) -> np.ndarray | None:
    """(C, K) capsule radii for the head's fix: −inf where the head's contact is not armed."""
    if track is None or armed is None:
        return None
    return np.where(armed[-1], track.radius[None, :], -np.inf)


def record_contact(cpen, nrm, dd, tt, x, xp, inv_h, track, f, fps, out_f, out, ks) -> None:
    """Record the head's first touch of a target capsule in the substeps leading to frame ``out_f``; the
    overlaps ``cpen`` and the rest have a column per capsule of ``ks`` (indices into the track)."""
    contact, c_point, c_normal, c_speed, c_index = out
    cols = np.nonzero(np.isin(ks, track.target_idx))[0]  # the target capsules among the columns
    if not cols.size:
        return
    hp = cpen[-1][:, cols]  # (C, targets): the head's row
    new = (hp.max(axis=1) > 0.0) & ~contact[:, out_f]
    if not new.any():
        return
    ci = np.nonzero(new)[0]
    col = cols[np.argmax(hp[ci], axis=1)]
    kk = ks[col]
    nh = nrm[-1, ci, col]
    head = x[-1, ci]
    t_all = np.zeros((x.shape[1], track.k))
    t_all[:, ks] = tt[-1]
    vrel = (head - xp[-1, ci]) * inv_h - track.point_velocity(f, t_all, fps)[ci, kk]
    contact[ci, out_f] = True
    c_point[ci, out_f] = head - dd[-1, ci, col] + track.radius[kk][:, None] * nh
    c_normal[ci, out_f] = nh
    c_speed[ci, out_f] = np.maximum(0.0, -dot(vrel, nh))
    c_index[ci, out_f] = kk
