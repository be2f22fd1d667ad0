"""simulate_chain: the substep loop of the chain model (the method is in the package's docstring)."""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.linalg.lapack import dptsv as _dptsv

from ..geometry import UP
from ..validation import FPS, GROUND_Z, Range, check_count, check_number
from .capsules import CapsuleTrack, FrameCapsules, armed_contacts, head_radii, record_contact, substep_fractions
from .compiled import FRAMES, HEAD_NEEDS_FIX, INTERVAL, KERNEL, REACHABLE
from .head import fix_head
from .kernels import (
    LOOP_CUMSUM_MIN_BATCH,
    TINY,
    count_nonzero,
    dot,
    ground_project,
    hermite_substeps,
    initial_state,
    project_lengths,
    reachable_floors,
    safe_normals,
    seq_sum,
    solve_blocks,
)
from .spec import Capsules, ChainMotion, ChainSpec

__all__ = ["CAPSULE_REACH_SLACK", "simulate_chain", "warm_up"]

SUBSTEPS = Range(1, 1000, integer=True)  # per frame
SETTLE_FRAMES = Range(0, 100_000, integer=True)
CAPSULE_REACH_SLACK = 0.25  # m past the chain's length a particle may be, mid-substep, when capsules are tested


def _as_anchor(anchor: np.ndarray) -> tuple[np.ndarray, bool]:
    """(C, F, 3) float64 and whether the input was batched."""
    a = np.asarray(anchor, dtype=np.float64)
    if a.ndim not in (2, 3) or a.shape[-1] != 3:
        raise ValueError(f"anchor must have shape (F, 3) or (C, F, 3), got {a.shape}")
    batched = a.ndim == 3
    if not batched:
        a = a[None]
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"anchor must have at least 1 character and 1 frame, got shape {a.shape}")
    if not np.isfinite(a).all() or np.abs(a).max() > 1e5:
        raise ValueError("anchor must be finite with coordinates in [-1e5, 1e5] m")
    return np.ascontiguousarray(a), batched


def simulate_chain(
    anchor: np.ndarray,
    spec: ChainSpec,
    fps: float,
    substeps: int = 8,
    capsules: Capsules | None = None,
    ground_z: float = 0.0,
    initial: np.ndarray | None = None,
    *,
    settle_frames: int = 0,
    frames: int | None = None,
) -> ChainMotion:
    """Simulate the chain hanging from a kinematic handle tip ``anchor``, (F, 3) or batched (C, F, 3).

    fps as a strike's (``validation.FPS``); ``substeps`` per frame 1-1000 (8 at 30 fps is a 240 Hz step);
    ground_z the ground height. ``initial`` ((N+1, 3) or (C, N+1, 3)) gives the starting positions; its anchor entry
    is replaced by the anchor's first position and its link lengths are made exact. Without it the chain
    hangs straight down (lying along +X where it reaches the ground). The chain starts at rest;
    ``settle_frames`` (>= 0) frames with the anchor held at its first position run first, not output;
    with two or more the first keeps no velocity at all, so a chain that starts inside a capsule is
    moved out rather than thrown. A target capsule the anchor starts inside does not act on the links
    inside it until they leave it (:func:`armed_contacts`). ``frames`` (1 to the anchor's; None: all)
    simulates and outputs only the first ``frames`` frames: the anchor's later frames still shape its
    motion up to them (the tangent at the last one), so they are the full run's first frames, bit for bit.
    """
    if not isinstance(spec, ChainSpec):
        raise ValueError(f"spec must be a ChainSpec, got {type(spec).__name__}")
    fps = check_number("fps", fps, FPS)
    substeps = check_count("substeps", substeps, SUBSTEPS)
    settle = check_count("settle_frames", settle_frames, SETTLE_FRAMES)
    ground_z = check_number("ground_z", ground_z, GROUND_Z)
    if capsules is not None and not isinstance(capsules, Capsules):
        raise ValueError(f"capsules must be a Capsules or None, got {type(capsules).__name__}")
    anc, batched = _as_anchor(anchor)
    c, f_anchor = anc.shape[:2]
    f_out = f_anchor if frames is None else check_count("frames", frames, Range(1, f_anchor, integer=True))
    n, seg = spec.link_count, spec.segment_length
    pcount = n + 1
    track = None
    if capsules is not None and capsules.count:
        track = CapsuleTrack(capsules, c, f_anchor, settle)
    if initial is not None:
        init = np.asarray(initial, dtype=np.float64)
        if init.shape == (pcount, 3):
            init = np.broadcast_to(init, (c, pcount, 3))
        if init.shape != (c, pcount, 3):
            raise ValueError(f"initial must have shape ({pcount}, 3) or ({c}, {pcount}, 3), got {init.shape}")
        if not np.isfinite(init).all():
            raise ValueError("initial must be finite (no NaN/inf)")
    if settle:
        anc = np.concatenate([np.repeat(anc[:, :1], settle, axis=1), anc], axis=1)
    f_total = settle + f_out  # the frames simulated, settling included (the anchor may have more)

    kernel = KERNEL  # the compiled substeps (compiled.py), or None: the numpy loop alone
    h = 1.0 / (fps * substeps)
    inv_h = 1.0 / h
    w = 1.0 / spec.particle_masses()  # anchor: 0
    radii = spec.particle_radii()
    anchor_radius = float(radii[0])
    floor = reachable_floors(ground_z + radii, seg)
    floor1 = floor[1:]
    floor_max = float(floor1.max())
    floor_head = float(floor[-1])
    mu = spec.friction
    damp = math.exp(-spec.damping * h)
    sub = hermite_substeps(anc, substeps)
    # friction in the links' joints damps bending (a straight chain turning as one is not slowed); the
    # explicit Laplacian is stable up to a gain of 1/4 (at the aim's 0.5 ms step, 200/s gives 0.10)
    joint_k = min(spec.joint_damping * h, 0.25)

    # initial state, made exact
    if initial is None:
        x = initial_state(anc[:, 0], spec, floor)
    else:
        x = np.array(init.transpose(1, 0, 2), order="C")  # a copy: init may be a broadcast view
    x[0] = anc[:, 0]
    hang = x[:1] - (np.arange(pcount) * seg)[:, None, None] * UP
    project_lengths(x, seg, hang)
    cap_now = track.at(0, 0.0) if track is not None else None
    ground_project(x, seg, floor1[:, None])
    armed = None  # (N, C, K) while some particle-capsule contact does not act yet (see armed_contacts)
    if track is not None:
        armed = armed_contacts(x, track, cap_now, radii)
        armed = None if armed.all() else armed
    fix_head(x, seg, spec.head_radius, floor, track, cap_now, head_radii(track, armed))

    pos_out = np.empty((c, f_out, pcount, 3))
    vel_out = np.zeros((c, f_out, pcount, 3))
    contact = np.zeros((c, f_out), dtype=bool)
    contact_out = (contact, np.zeros((c, f_out, 3)), np.zeros((c, f_out, 3)), np.zeros((c, f_out)))
    contact_out += (np.full((c, f_out), -1, dtype=np.int64),)
    if settle == 0:
        pos_out[:, 0] = x.transpose(1, 0, 2)

    # buffers and views, made once: x is only ever updated in place
    dx = np.zeros_like(x)  # displacement over the last substep = h * velocity
    bend = np.empty((n - 1, c, 3))
    xp = np.empty_like(x)
    gh2 = np.zeros_like(x)
    gh2[1:] = np.asarray(spec.gravity) * (h * h)
    x_anchor, x_anchor_row, x_dyn, x_tail, x_z = x[0], x[:1], x[1:], x[:-1], x[1:, :, 2]
    x_z_flat = x.reshape(-1, 3)[c:, 2]  # x_z as one strided run (numpy's fast path for small arrays)
    dx_prev, dx_mid, dx_next = dx[:-2], dx[1:-1], dx[2:]
    loop_sum = c >= LOOP_CUMSUM_MIN_BATCH
    floor_col = floor1[:, None]
    d = np.empty((n, c, 3))
    d_a, d_b = d[:-1], d[1:]
    sq = np.empty((n, c, 3))
    sq_a = sq[:-1]
    ln = np.empty((n, c))
    ln_flat, ln3 = ln.reshape(-1), ln[..., None]
    off_sum = np.empty((n - 1, c))  # the off-diagonal before its weights, particle-major
    g = np.zeros((n + 1, c, 3))  # lambda_j n_j, with a zero row past the head
    g_j, g_next = g[:n], g[1:]
    corr = np.empty((n, c, 3))
    pen = np.empty((n, c))
    # J W J^T of every character, one block-diagonal tridiagonal system (zero coupling between blocks)
    diag = np.tile(w[:-1] + w[1:], c)
    off = np.zeros((c, n))
    off_t = off.T[:-1]
    off_flat = off.reshape(-1)[:-1]
    rhs = np.empty((c, n))
    rhs_t = rhs.T
    rhs_flat = rhs.reshape(-1)
    lam3 = rhs_t[..., None]
    # the constants as arrays of their operands' shapes: numpy converts a scalar operand on every call
    damp_full = np.full_like(dx, damp)
    joint_full = np.full_like(bend, joint_k)
    seg_ln, tiny_ln, seg_d = np.full_like(ln, seg), np.full_like(ln_flat, TINY), np.full_like(d, seg)
    neg_wmid = np.ascontiguousarray(np.broadcast_to(-w[1:-1, None], off_sum.shape))
    w_col = np.ascontiguousarray(np.broadcast_to(w[1:, None, None], d.shape))
    if track is not None:
        rr = track.radius[None, None, :] + radii[1:, None, None]  # (N, 1, K)
        # how far a particle's surface can be from the anchor when the capsules are tested: the chain's
        # length, plus a substep's motion before its lengths are made exact again (CAPSULE_REACH_SLACK)
        reach = spec.chain_length + float(radii.max()) + track.radius + CAPSULE_REACH_SLACK
        frame_caps = FrameCapsules(rr[:, 0], x_dyn)

    # local names for the hot loop (saves the attribute look-ups on every call)
    copyto, multiply, add, subtract, sqrt, maximum = np.copyto, np.multiply, np.add, np.subtract, np.sqrt, np.maximum
    cumsum = np.add.accumulate  # np.cumsum's own call, without its wrappers
    # the tests of a few numbers as a comparison and a count: cheaper than a reduction (x.min() and the like)
    less, greater = np.less, np.greater
    floor_max_flat, low = np.full(x_z_flat.shape, floor_max), np.empty(x_z_flat.shape, dtype=bool)
    long_enough = np.empty(ln_flat.shape, dtype=bool)
    sq0, sq1, sq2 = (sq.reshape(-1, 3)[:, i] for i in range(3))  # flat strided runs, as x_z_flat
    sqa0, sqa1, sqa2 = (sq_a.reshape(-1, 3)[:, i] for i in range(3))
    off_sum_flat = off_sum.reshape(-1)
    if kernel is not None:  # the compiled loop's arguments and buffers (compiled.py), made once
        dx_save = np.empty_like(x)
        frame_args = (w, float(seg), float(damp), float(joint_k), np.ascontiguousarray(gh2[:, 0]))
        frame_args += (floor1.astype(np.float64), floor_max, float(mu))
        k_all = track.k if track is not None else 1
        work = tuple(np.zeros((n, m)) for m in (3, 3, 3)) + (np.zeros((1, 3)), np.zeros((max(n - 1, 1), 3)))
        work += (np.zeros((n, c, k_all)), np.zeros((n, c, k_all, 3)), np.zeros((n, c, k_all)))
        work += (np.zeros((n, c, k_all)), np.zeros((n, 7)), np.zeros((n, c, 3)), np.zeros((n, c, 1)))
        no_armed, no_held = np.zeros((n, c, 1), dtype=bool), np.zeros((c, 1), dtype=bool)
        if track is None:  # stand-ins of the capsule arrays' types: a capsule-free run compiles nothing new
            no_caps = (np.zeros((substeps, c, 1, 3)), np.zeros((substeps, c, 1, 3)), np.zeros((substeps, c, 1)))
            no_rr, no_target = np.zeros((n, 1)), np.zeros(1, dtype=bool)
            cap_args = (np.zeros(0, dtype=np.int64), no_rr, *no_caps, no_armed, False, no_held)
            cap_args += (no_target, False, np.zeros((c, 1, 3)), np.zeros((c, 1, 3)), fps, np.zeros(1))
        else:
            rr_all = np.ascontiguousarray(frame_caps.rr_all)
            reachable = np.empty(track.k, dtype=bool)
            radius_all = np.array(track.radius, dtype=np.float64)  # writable, as the capsule-free run's zeros
            u = substep_fractions(substeps)
            interval = (np.empty((substeps, c, track.k, 3)), np.empty((substeps, c, track.k, 3)))
            interval += (np.empty((substeps, c, track.k)),)
        # the whole frames, compiled, while no contact is armed (they run where the substeps' kernel does)
        stopped = np.zeros(1, dtype=np.int64)
        if track is None:
            no_track = np.zeros((1, c, 1, 3))
            frames_caps = (False, no_track, no_track, no_track, no_track, np.zeros(substeps), *no_caps[:3])
            frames_caps += (np.zeros(1), np.zeros(1, dtype=bool), np.zeros(1, dtype=np.int64), no_rr)
            frames_caps += (no_armed, no_held, no_target, False, float(fps), np.zeros(1))
        else:
            frames_caps = (True, track.a, track.da, track.b, track.db, u, *interval, reach, reachable)
            frames_caps += (np.zeros(track.k, dtype=np.int64), rr_all, no_armed, no_held, track.is_target)
            frames_caps += (bool(track.target_idx.size), float(fps), radius_all)
        frames_tail = (float(floor_head), float(spec.head_radius), anchor_radius, inv_h, *contact_out, pos_out, vel_out)
        frames_tail += (stopped, work)

    f = -1
    while f < f_total - 2:
        f += 1
        s = 0
        if kernel is not None and armed is None:
            f = FRAMES(f, f_total - 1, settle, x, xp, dx, dx_save, sub, *frame_args, *frames_caps, *frames_tail)
            if f == f_total - 1:
                break
            s = int(stopped[0])  # the numpy loop's part of frame f, from substep s (all done: fix_head)
        out_f = f + 1 - settle
        sub_f = sub[f * substeps : (f + 1) * substeps]
        armed_k = held_k = None
        loaded = kernel is None  # the numpy loop's capsule buffers hold this frame (loaded only if it runs)
        if track is not None:  # the capsules the chain can reach this frame (the others push nothing)
            if kernel is None:
                interval = track.interval(f, substeps)
                ks = track.within(sub_f, interval, reach)
                frame_caps.load(interval, ks, track.travel(f, ks))
            else:  # the same arithmetic, compiled, into the run's buffers
                INTERVAL(track.a[f], track.da[f], track.b[f], track.db[f], u, *interval)
                ks = np.flatnonzero(REACHABLE(sub_f, *interval, reach, reachable))
            if track.target_idx.size:  # an anchor inside a target: the chain passes through it meanwhile
                held = track.holding(sub_f, interval, anchor_radius)
                if held.any():
                    armed = np.ones((n, c, track.k), dtype=bool) if armed is None else armed
                    armed[:, held] = False
                    held_k = np.ascontiguousarray(held[:, ks])
            if armed is not None:  # far from a capsule a particle is free of it, as it would be tested
                armed[:, :, np.setdiff1d(np.arange(track.k), ks)] = True
                if armed.all():
                    armed = None
                else:
                    armed_k = np.ascontiguousarray(armed[:, :, ks])  # C order: the kernel updates it in place
                    if held_k is None:  # armed contacts, no anchor inside: none held
                        held_k = np.zeros((c, ks.size), dtype=bool)
            if kernel is not None:
                record = bool(track.target_idx.size) and out_f >= 1
                cap_args = (ks, rr_all, *interval, no_armed if armed_k is None else armed_k, armed_k is not None)
                cap_args += (no_held if armed_k is None else held_k,)
                cap_args += (track.is_target, record, track.da[f], track.db[f], float(fps), radius_all)
        while s < substeps:
            if kernel is not None:  # the compiled substeps, up to one that takes a rare path (compiled.py)
                zero_dx = f == 0 and settle > 1
                s = kernel(
                    s,
                    substeps,
                    x,
                    xp,
                    dx,
                    dx_save,
                    sub_f,
                    *frame_args,
                    zero_dx,
                    *cap_args,
                    inv_h,
                    *contact_out,
                    max(out_f, 0),
                    work,
                )
                if s == substeps:
                    break
                if not loaded and track is not None:
                    frame_caps.load(interval, ks, track.travel(f, ks))
                    loaded = True
            copyto(xp, x)
            if damp != 1.0:
                multiply(dx, damp_full, out=dx)  # exact exponential damping of h v
            if joint_k:  # bending damper: each joint's velocity pulled toward its neighbours' mean
                subtract(dx_prev, dx_mid, out=bend)
                bend += dx_next
                bend -= dx_mid
                bend *= joint_full
                dx_mid += bend
            dx += gh2
            x += dx  # predict
            copyto(x_anchor, sub_f[s])
            # one zero-compliance XPBD iteration, solved directly: (J W J^T) lambda = -C
            subtract(x_dyn, x_tail, out=d)
            multiply(d, d, out=sq)  # |d|^2 as (p0 + p1) + p2, like dot
            add(sq0, sq1, out=ln_flat)
            ln_flat += sq2
            sqrt(ln_flat, out=ln_flat)
            subtract(seg_ln, ln, out=rhs_t)
            maximum(ln_flat, tiny_ln, out=ln_flat)
            d /= ln3
            multiply(d_a, d_b, out=sq_a)
            add(sqa0, sqa1, out=off_sum_flat)
            off_sum_flat += sqa2
            multiply(off_sum, neg_wmid, out=off_t)
            if _dptsv(diag, off_flat, rhs_flat, overwrite_b=1)[3] != 0:
                solve_blocks(diag, off, rhs, n)  # a degenerate block: solve them one by one
            multiply(d, lam3, out=g_j)
            subtract(g_j, g_next, out=corr)  # x_i += w_i (lambda_{i-1} n_{i-1} - lambda_i n_i)
            corr *= w_col
            x_dyn += corr
            # ground: push-out with Coulomb friction
            if count_nonzero(less(x_z_flat, floor_max_flat, out=low)):
                np.subtract(floor_col, x_z, out=pen)
                np.maximum(pen, 0.0, out=pen)
                if mu > 0.0:
                    dxy = x[1:, :, :2] - xp[1:, :, :2]
                    dl = np.sqrt(dot(dxy, dxy))
                    frac = np.minimum(1.0, mu * pen / np.maximum(dl, TINY))
                    x[1:, :, :2] -= dxy * frac[..., None]
                x_z += pen
            # capsules: push-out, and the head's contacts with targets
            if track is not None and ks.size and (armed_k is not None or not frame_caps.clear(s)):
                cpen = frame_caps.overlaps(s)
                if armed_k is not None:  # a particle is free of a target it started in till it leaves, and of
                    cpen = frame_caps.pairs_found()[3]  # one the anchor is inside (held) all the while
                    armed_k |= (cpen <= 0.0) & ~held_k[None]
                    cpen = np.where(armed_k, cpen, -1.0).reshape(-1)
                if frame_caps.touching(cpen):
                    tt, dd, dist, _ = frame_caps.pairs_found()
                    cpen = cpen.reshape(dist.shape)
                    ab = frame_caps.ab[s]
                    nrm = safe_normals(dd, dist, lambda dd=dd, x=x: (xp - x)[1:, :, None, :] + dd, ab)
                    if track.target_idx.size and out_f >= 1:
                        record_contact(cpen, nrm, dd, tt, x, xp, inv_h, track, f, fps, out_f, contact_out, ks)
                    x_dyn += seq_sum(np.where(cpen > 0.0, cpen, 0.0)[..., None] * nrm, axis=2)
            # exact inextensibility (inlined project_lengths: this loop is the hot path)
            subtract(x_dyn, x_tail, out=d)
            multiply(d, d, out=sq)
            add(sq0, sq1, out=ln_flat)
            ln_flat += sq2
            sqrt(ln_flat, out=ln_flat)
            if count_nonzero(greater(ln_flat, tiny_ln, out=long_enough)) == ln_flat.size:  # as ln.min() > TINY
                d /= ln3
                if loop_sum:
                    for j in range(1, n):
                        d[j] += d[j - 1]
                else:
                    cumsum(d, axis=0, out=d)
                d *= seg_d
                add(d, x_anchor_row, out=x_dyn)
            else:
                project_lengths(x, seg, xp, d, ln)
            if count_nonzero(less(x_z_flat, floor_max_flat, out=low)):
                ground_project(x, seg, floor_col)
            if f == 0 and settle > 1:
                dx.fill(0.0)  # the first settle frame is quasi-static: it resolves the start's overlaps
            else:
                subtract(x, xp, out=dx)
            s += 1
        if armed_k is not None:
            armed[:, :, ks] = armed_k
            armed = None if armed.all() else armed
        if out_f >= 0:
            if track is not None or x[-1, :, 2].min() < floor_head:
                # the compiled test of fix_head's own: it moves no head that is free and above the ground
                if (
                    track is None
                    or kernel is None
                    or HEAD_NEEDS_FIX(
                        x,
                        floor_head,
                        spec.head_radius,
                        *interval,
                        radius_all,
                        no_armed if armed is None else armed,
                        armed is not None,
                    )
                ):
                    cap_now = tuple(arr[-1] for arr in interval) if track is not None else None  # track.at(f, 1.0)
                    fix_head(x, seg, spec.head_radius, floor, track, cap_now, head_radii(track, armed))
            pos_out[:, out_f] = x.transpose(1, 0, 2)
            np.multiply(dx.transpose(1, 0, 2), inv_h, out=vel_out[:, out_f])

    head_v = vel_out[:, :, n]
    head_speed = np.sqrt(dot(head_v, head_v))

    def unbatch(arr: np.ndarray) -> np.ndarray:
        return arr if batched else arr[0]

    return ChainMotion(
        positions=unbatch(pos_out),
        velocities=unbatch(vel_out),
        head_index=n,
        fps=fps,
        spec=spec,
        head_speed=unbatch(head_speed),
        contact=unbatch(contact_out[0]),
        contact_point=unbatch(contact_out[1]),
        contact_normal=unbatch(contact_out[2]),
        contact_speed=unbatch(contact_out[3]),
        contact_capsule=unbatch(contact_out[4]),
        substeps=substeps,
        batched=batched,
    )


def warm_up() -> bool:
    """Compile the chain's kernels (or load them from numba's cache) with a short run that takes every one
    of them, so that the first strike does not wait for it (some 10 s on a first run after an install).
    False where there is no kernel (the numpy loop needs none). A kernel that fails to compile is dropped,
    with a warning, and the numpy loop runs every substep from then on: the same results, slower."""
    global KERNEL
    if KERNEL is None:
        return False
    anchor = np.array([[0.0, 0.0, 1.0], [0.05, 0.0, 1.0], [0.1, 0.0, 1.0]])
    caps = Capsules(
        a=np.zeros((3, 1, 3)), b=np.tile([0.0, 0.0, 1.5], (3, 1, 1)), radius=np.array([0.1]), is_target=np.array([True])
    )
    # the anchor starts in the target, so every frame has an armed contact (the substeps' kernels); the run
    # without capsules compiles the whole frames' kernel, for both (its stand-ins have the capsules' types)
    try:
        simulate_chain(anchor, ChainSpec(link_count=2), 30.0, substeps=2, capsules=caps)
        simulate_chain(anchor, ChainSpec(link_count=2), 30.0, substeps=2)
    except Exception as error:  # numba's errors have no common base; any of them leaves the numpy loop
        warnings.warn(f"the chain's compiled kernel failed ({error}); the numpy loop runs instead", stacklevel=2)
        KERNEL = None
        return False
    return True
