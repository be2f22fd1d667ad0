"""The chain's substep loop compiled with numba: the same IEEE operations, in the same order, as the numpy
loop of :func:`solvers.chain.simulate.simulate_chain`, so it gives the same bits, some 40 times faster.

Why: the numpy loop costs some 50 numpy calls a substep on 11 particles, bound by numpy's per-call
overhead (45 µs a substep, 0.49 s of a 0.6 s aimed strike), not by its arithmetic. numba compiles this
module's loops to machine code without fast-math: no reassociation, no fused multiply-add, ``sqrt`` and
division correctly rounded, so the bits do not depend on the CPU (``tests/solvers/test_chain_compiled.py``
compares it with the numpy loop bit for bit, and the floating-point-kernel test covers the rest).

The numpy loop stays the reference. The kernel stops before any substep that takes one of the loop's rare
paths (a degenerate tridiagonal block, a zero-length link, a particle on a capsule's axis, a vertical
link on the ground), leaving the state as that substep found it; the numpy loop runs that substep and the
kernel goes on after it. While no contact is armed, ``_run_frames`` runs whole frames (the capsules,
the substeps, the frame's output) and hands a frame back only where the numpy loop must finish it.
Without numba (``FLAIL_CHAIN_KERNEL=numpy``, or numba missing) the numpy loop runs every substep.
"""

from __future__ import annotations

import math
import os

try:
    import numba
    from numba.core import caching
except (ImportError, OSError):  # no numba, or its LLVM library does not load: the numpy loop runs alone
    numba = caching = None

from .capsules import MARGIN_SLACK
from .kernels import FLAT, ON_AXIS, TINY

__all__ = ["FRAMES", "HEAD_NEEDS_FIX", "INTERVAL", "KERNEL", "REACHABLE"]

# numba compiles these constants of other modules into the kernels, and its cache checks only this file: the
# cache's key includes them, so a changed value compiles anew
_CONSTANTS = repr((TINY, ON_AXIS, FLAT, MARGIN_SLACK))


def _run_substeps(
    s_begin,
    s_end,
    x,
    xp,
    dx,
    dx_save,
    sub_f,
    w,
    seg,
    damp,
    joint_k,
    gh2,
    floor1,
    floor_max,
    mu,
    zero_dx,
    ks,
    rr,
    cap_a,
    cap_ab,
    cap_inv,
    armed,
    has_armed,
    held,
    is_target,
    record,
    cap_da,
    cap_db,
    fps,
    cap_radius,
    inv_h,
    contact,
    contact_point,
    contact_normal,
    contact_speed,
    contact_capsule,
    row,
    work,
):
    """Substeps ``s_begin`` to ``s_end`` of one frame, in place; returns the substep it stopped before
    (``s_end`` when it did them all; module docstring). Arrays are particle-major as in the numpy loop:
    ``x``, ``xp``, ``dx`` (P, C, 3); ``sub_f`` (S, C, 3) the anchor; all K capsules over the substeps
    (``CapsuleTrack.interval``: ``cap_a``, ``cap_ab`` (S, C, K, 3), ``cap_inv`` (S, C, K)), of which the
    chain can reach ``ks`` (k,) this frame; ``rr`` (N, K) particle plus capsule radii; ``armed`` (N, C, k),
    and ``held`` (C, k) where the anchor is inside a target, whose contacts then do not arm;
    ``cap_da``, ``cap_db`` (C, K, 3) the capsules' ends' moves over the frame; the contact arrays (C, F, …),
    this frame's at ``row``."""
    p_count, c_count = x.shape[0], x.shape[1]
    n = p_count - 1
    k_count = ks.shape[0]
    d = work[0]  # (n, 3) unit link directions
    ln = work[1][:, 0]
    diag = work[2][:, 0]
    off = work[2][:, 1]
    lam = work[2][:, 2]
    acc = work[3][0]
    x_test, margin = work[10], work[11][:, :, 0]
    tested_at = -1  # the substep whose capsule test set the clearances (capsules.FrameCapsules.clear)
    travel = 0.0  # the farthest any reachable capsule's end moves over the frame (CapsuleTrack.travel)
    for c in range(c_count):
        for k in range(k_count):
            for ends in (cap_da, cap_db):
                e0, e1, e2 = ends[c, ks[k], 0], ends[c, ks[k], 1], ends[c, ks[k], 2]
                travel = max(travel, (e0 * e0 + e1 * e1) + e2 * e2)
    travel = math.sqrt(travel) / s_end  # per substep (s_end is the frame's substep count)
    for s in range(s_begin, s_end):
        for c in range(c_count):
            for i in range(p_count):
                for j in range(3):
                    xp[i, c, j] = x[i, c, j]
                    dx_save[i, c, j] = dx[i, c, j]
        for c in range(c_count):
            # predict: damping, the joints' friction, gravity
            if damp != 1.0:
                for i in range(p_count):
                    for j in range(3):
                        dx[i, c, j] = dx[i, c, j] * damp
            if joint_k != 0.0:
                for i in range(n - 1):
                    for j in range(3):
                        b = ((dx[i, c, j] - dx[i + 1, c, j]) + dx[i + 2, c, j]) - dx[i + 1, c, j]
                        work[4][i, j] = b * joint_k
                for i in range(n - 1):
                    for j in range(3):
                        dx[i + 1, c, j] = dx[i + 1, c, j] + work[4][i, j]
            for i in range(p_count):
                for j in range(3):
                    dx[i, c, j] = dx[i, c, j] + gh2[i, j]
                    x[i, c, j] = x[i, c, j] + dx[i, c, j]
            for j in range(3):
                x[0, c, j] = sub_f[s, c, j]
            # one zero-compliance XPBD iteration, solved directly (LAPACK dptsv's own recurrence)
            for i in range(n):
                for j in range(3):
                    d[i, j] = x[i + 1, c, j] - x[i, c, j]
                q = (d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1]) + d[i, 2] * d[i, 2]
                q = math.sqrt(q)
                lam[i] = seg - q
                ln[i] = max(q, TINY)
            for i in range(n):
                for j in range(3):
                    d[i, j] = d[i, j] / ln[i]
            for i in range(n):
                diag[i] = w[i] + w[i + 1]
            for i in range(n - 1):
                off[i] = ((d[i, 0] * d[i + 1, 0] + d[i, 1] * d[i + 1, 1]) + d[i, 2] * d[i + 1, 2]) * (-w[i + 1])
            for i in range(n - 1):  # dpttrf
                if diag[i] <= 0.0:
                    return _bail(s, x, xp, dx, dx_save)
                ei = off[i]
                off[i] = ei / diag[i]
                diag[i + 1] = diag[i + 1] - off[i] * ei
            if diag[n - 1] <= 0.0:
                return _bail(s, x, xp, dx, dx_save)
            for i in range(1, n):  # dptts2
                lam[i] = lam[i] - lam[i - 1] * off[i - 1]
            lam[n - 1] = lam[n - 1] / diag[n - 1]
            for i in range(n - 2, -1, -1):
                lam[i] = lam[i] / diag[i] - lam[i + 1] * off[i]
            for i in range(n):
                for j in range(3):
                    g = d[i, j] * lam[i]
                    g_next = d[i + 1, j] * lam[i + 1] if i + 1 < n else 0.0
                    x[i + 1, c, j] = x[i + 1, c, j] + (g - g_next) * w[i + 1]
            # the ground: push-out with Coulomb friction
            low = False
            for i in range(n):
                if x[i + 1, c, 2] < floor_max:
                    low = True
            if low:
                for i in range(n):
                    pen = max(floor1[i] - x[i + 1, c, 2], 0.0)
                    if mu > 0.0:
                        dx0 = x[i + 1, c, 0] - xp[i + 1, c, 0]
                        dx1 = x[i + 1, c, 1] - xp[i + 1, c, 1]
                        dl = math.sqrt(dx0 * dx0 + dx1 * dx1)
                        frac = min(1.0, mu * pen / max(dl, TINY))
                        x[i + 1, c, 0] = x[i + 1, c, 0] - dx0 * frac
                        x[i + 1, c, 1] = x[i + 1, c, 1] - dx1 * frac
                    x[i + 1, c, 2] = x[i + 1, c, 2] + pen
        # the capsules: push-out, and the head's first touch of a target
        if k_count and (has_armed or tested_at < 0 or not _still_clear(x, x_test, margin, (s - tested_at) * travel)):
            cpen, cd, ct, cdist = work[5], work[6], work[7], work[8]
            touching = False
            for i in range(n):
                for c in range(c_count):
                    for k in range(k_count):
                        kk = ks[k]
                        ap0 = x[i + 1, c, 0] - cap_a[s, c, kk, 0]
                        ap1 = x[i + 1, c, 1] - cap_a[s, c, kk, 1]
                        ap2 = x[i + 1, c, 2] - cap_a[s, c, kk, 2]
                        ab0, ab1, ab2 = cap_ab[s, c, kk, 0], cap_ab[s, c, kk, 1], cap_ab[s, c, kk, 2]
                        t = ((ap0 * ab0 + ap1 * ab1) + ap2 * ab2) * cap_inv[s, c, kk]
                        t = min(max(t, 0.0), 1.0)
                        d0, d1, d2 = ap0 - t * ab0, ap1 - t * ab1, ap2 - t * ab2
                        dist = math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
                        pen = rr[i, kk] - dist
                        if has_armed:
                            if pen <= 0.0 and not held[c, k]:
                                armed[i, c, k] = True
                            if not armed[i, c, k]:
                                pen = -1.0
                        cpen[i, c, k] = pen
                        ct[i, c, k] = t
                        cdist[i, c, k] = dist
                        cd[i, c, k, 0], cd[i, c, k, 1], cd[i, c, k, 2] = d0, d1, d2
                        if pen > 0.0:
                            touching = True
            for i in range(n):  # each particle's clearance, kept for _still_clear
                for c in range(c_count):
                    deepest = rr[i, ks[0]] - cdist[i, c, 0]
                    for k in range(1, k_count):
                        deepest = max(deepest, rr[i, ks[k]] - cdist[i, c, k])
                    margin[i, c] = -deepest - MARGIN_SLACK
                    for j in range(3):
                        x_test[i, c, j] = x[i + 1, c, j]
            tested_at = s
            if touching:
                for i in range(n):
                    for c in range(c_count):
                        for k in range(k_count):
                            if cdist[i, c, k] <= ON_AXIS:
                                return _bail(s, x, xp, dx, dx_save)
                if record:
                    for c in range(c_count):
                        if contact[c, row]:
                            continue
                        best, col = 0.0, -1
                        for k in range(k_count):
                            if is_target[ks[k]] and (col < 0 or cpen[n - 1, c, k] > best):
                                best, col = cpen[n - 1, c, k], k
                        if col < 0 or best <= 0.0:
                            continue
                        scale = max(cdist[n - 1, c, col], TINY)
                        t = ct[n - 1, c, col]
                        kk = ks[col]
                        dot = 0.0
                        for j in range(3):  # CapsuleTrack.point_velocity's arithmetic, then record_contact's
                            nh = cd[n - 1, c, col, j] / scale
                            va = cap_da[c, kk, j] * fps
                            vrel = (x[n, c, j] - xp[n, c, j]) * inv_h - (va + t * (cap_db[c, kk, j] * fps - va))
                            contact_point[c, row, j] = (x[n, c, j] - cd[n - 1, c, col, j]) + cap_radius[kk] * nh
                            contact_normal[c, row, j] = nh
                            dot = dot + vrel * nh if j else vrel * nh
                        contact[c, row] = True
                        contact_speed[c, row] = max(0.0, -dot)
                        contact_capsule[c, row] = kk
                for i in range(n):
                    for c in range(c_count):
                        for j in range(3):
                            for k in range(k_count):
                                pen = cpen[i, c, k]
                                v = (pen if pen > 0.0 else 0.0) * (cd[i, c, k, j] / max(cdist[i, c, k], TINY))
                                acc[j] = acc[j] + v if k else v
                            x[i + 1, c, j] = x[i + 1, c, j] + acc[j]
        for c in range(c_count):
            # exact inextensibility: each link keeps its direction and gets its length, from the anchor out
            for i in range(n):
                for j in range(3):
                    d[i, j] = x[i + 1, c, j] - x[i, c, j]
                q = math.sqrt((d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1]) + d[i, 2] * d[i, 2])
                if not q > TINY:
                    return _bail(s, x, xp, dx, dx_save)
                ln[i] = q
            for i in range(n):
                for j in range(3):
                    v = d[i, j] / ln[i]
                    d[i, j] = d[i - 1, j] + v if i else v
            for i in range(n):
                for j in range(3):
                    x[i + 1, c, j] = d[i, j] * seg + x[0, c, j]
            low = False
            for i in range(n):
                if x[i + 1, c, 2] < floor_max:
                    low = True
            if low and not _ground_project(x, c, n, seg, floor1, work[9]):
                return _bail(s, x, xp, dx, dx_save)
        for c in range(c_count):
            for i in range(p_count):
                for j in range(3):
                    dx[i, c, j] = 0.0 if zero_dx else x[i, c, j] - xp[i, c, j]
    return s_end


def _run_frames(
    f_begin,
    f_end,
    settle,
    x,
    xp,
    dx,
    dx_save,
    sub,
    w,
    seg,
    damp,
    joint_k,
    gh2,
    floor1,
    floor_max,
    mu,
    has_caps,
    track_a,
    track_da,
    track_b,
    track_db,
    u,
    cap_a,
    cap_ab,
    cap_inv,
    reach,
    reachable,
    ks_buf,
    rr,
    no_armed,
    no_held,
    is_target,
    has_target,
    fps,
    cap_radius,
    floor_head,
    head_radius,
    anchor_radius,
    inv_h,
    contact,
    contact_point,
    contact_normal,
    contact_speed,
    contact_capsule,
    pos_out,
    vel_out,
    stopped,
    work,
):
    """Frames ``f_begin`` to ``f_end`` (exclusive) of ``simulate_chain``'s loop with no contact armed: each
    frame's capsules (:func:`_interval`, :func:`_reachable`), its substeps, its output. Returns the frame it
    stopped in (``f_end`` when it did them all) and puts the substep it stopped before in ``stopped`` (1,):
    a substep that takes a rare path, or all of them when ``fix_head`` has a head to move, the numpy loop's
    part; 0 for a frame whose anchor, ``anchor_radius`` included, is inside a target at some substep (the
    numpy loop's ``CapsuleTrack.holding``). That frame's capsules are then in ``cap_…`` and ``reachable``.
    ``sub`` (F·S, C, 3) the anchor's substeps; ``track_…`` (F, C, K, 3) ``CapsuleTrack``'s arrays, unused
    without ``has_caps``; ``pos_out``, ``vel_out`` (C, F_out, P, 3); the rest as :func:`_run_substeps`."""
    substeps = cap_a.shape[0]
    for f in range(f_begin, f_end):
        out_f = f + 1 - settle
        sub_f = sub[f * substeps : (f + 1) * substeps]
        k_count = 0
        if has_caps:
            _interval(track_a[f], track_da[f], track_b[f], track_db[f], u, cap_a, cap_ab, cap_inv)
            _reachable(sub_f, cap_a, cap_ab, cap_inv, reach, reachable)
            for k in range(reachable.shape[0]):
                if reachable[k]:
                    ks_buf[k_count] = k
                    k_count += 1
        if has_target:
            for c in range(sub_f.shape[1]):
                for k in range(reachable.shape[0]):
                    if is_target[k]:
                        for s in range(substeps):
                            if _distance(sub_f, s, c, cap_a, cap_ab, cap_inv, s, k) < cap_radius[k] + anchor_radius:
                                stopped[0] = 0
                                return f
        row = f if has_caps else 0  # the capsule-free run's stand-in track has one frame
        da_f, db_f = track_da[row], track_db[row]
        zero_dx = f == 0 and settle > 1
        record = has_target and out_f >= 1
        out_row = max(out_f, 0)
        done = _run_substeps(
            0,
            substeps,
            x,
            xp,
            dx,
            dx_save,
            sub_f,
            w,
            seg,
            damp,
            joint_k,
            gh2,
            floor1,
            floor_max,
            mu,
            zero_dx,
            ks_buf[:k_count],
            rr,
            cap_a,
            cap_ab,
            cap_inv,
            no_armed,
            False,
            no_held,
            is_target,
            record,
            da_f,
            db_f,
            fps,
            cap_radius,
            inv_h,
            contact,
            contact_point,
            contact_normal,
            contact_speed,
            contact_capsule,
            out_row,
            work,
        )
        stopped[0] = done
        if done < substeps:
            return f
        if out_f < 0:
            continue
        if has_caps:
            if _head_needs_fix(x, floor_head, head_radius, cap_a, cap_ab, cap_inv, cap_radius, no_armed, False):
                return f
        else:
            for c in range(x.shape[1]):
                if x[x.shape[0] - 1, c, 2] < floor_head:
                    return f
        for c in range(x.shape[1]):
            for i in range(x.shape[0]):
                for j in range(3):
                    pos_out[c, out_f, i, j] = x[i, c, j]
                    vel_out[c, out_f, i, j] = dx[i, c, j] * inv_h
    return f_end


def _interval(a_f, da_f, b_f, db_f, u, out_a, out_ab, out_inv):
    """``CapsuleTrack.interval`` with its arithmetic, into ``out_…`` (S, C, K, …): the capsules' ends
    ``a_f``, ``b_f`` (C, K, 3) moved by ``u`` (S,) of ``da_f``, ``db_f`` over the frame."""
    for s in range(u.shape[0]):
        for c in range(a_f.shape[0]):
            for k in range(a_f.shape[1]):
                for j in range(3):
                    a = a_f[c, k, j] + u[s] * da_f[c, k, j]
                    out_a[s, c, k, j] = a
                    out_ab[s, c, k, j] = (b_f[c, k, j] + u[s] * db_f[c, k, j]) - a
                ab0, ab1, ab2 = out_ab[s, c, k, 0], out_ab[s, c, k, 1], out_ab[s, c, k, 2]
                out_inv[s, c, k] = 1.0 / max((ab0 * ab0 + ab1 * ab1) + ab2 * ab2, TINY)


def _reachable(sub_f, cap_a, cap_ab, cap_inv, reach, out):
    """``CapsuleTrack.within``'s test with its arithmetic: ``out`` (K,) set where the anchor ``sub_f``
    (S, C, 3) comes within ``reach`` (K,) of capsule k's axis at some substep of the frame."""
    for k in range(out.shape[0]):
        out[k] = False
        for s in range(sub_f.shape[0]):
            for c in range(sub_f.shape[1]):
                if _distance(sub_f, s, c, cap_a, cap_ab, cap_inv, s, k) <= reach[k]:
                    out[k] = True
    return out


def _head_needs_fix(x, floor_head, head_radius, cap_a, cap_ab, cap_inv, radius, armed, has_armed):
    """Whether ``head.fix_head`` would move some character's head at the end of a frame (it does nothing
    otherwise): below ``floor_head``, or inside a capsule whose contact with the head acts (``cap_…`` the
    capsules over the frame's substeps, (S, C, K, …), the last at its end; ``armed`` (N, C, K) when
    ``has_armed``)."""
    n, last = x.shape[0] - 1, cap_a.shape[0] - 1
    for c in range(x.shape[1]):
        if x[n, c, 2] < floor_head:
            return True
        for k in range(radius.shape[0]):
            if has_armed and not armed[n - 1, c, k]:
                continue
            dist = _distance(x, n, c, cap_a, cap_ab, cap_inv, last, k)
            if (radius[k] + head_radius) - dist > 0.0:
                return True
    return False


def _distance(points, s, c, cap_a, cap_ab, cap_inv, cs, k):
    """kernels.segment_closest's distance of ``points[s, c]`` to capsule k's axis at substep ``cs``."""
    ap0 = points[s, c, 0] - cap_a[cs, c, k, 0]
    ap1 = points[s, c, 1] - cap_a[cs, c, k, 1]
    ap2 = points[s, c, 2] - cap_a[cs, c, k, 2]
    ab0, ab1, ab2 = cap_ab[cs, c, k, 0], cap_ab[cs, c, k, 1], cap_ab[cs, c, k, 2]
    t = ((ap0 * ab0 + ap1 * ab1) + ap2 * ab2) * cap_inv[cs, c, k]
    t = min(max(t, 0.0), 1.0)
    d0, d1, d2 = ap0 - t * ab0, ap1 - t * ab1, ap2 - t * ab2
    return math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)


def _still_clear(x, x_test, margin, travelled):
    """``capsules.FrameCapsules.clear`` with its arithmetic: whether every particle has moved, since the
    last capsule test, by less than its clearance then less what the capsules have moved since
    (``travelled``), so that a test now would find no overlap."""
    for i in range(margin.shape[0]):
        for c in range(margin.shape[1]):
            allowed = max(margin[i, c] - travelled, 0.0)
            d0 = x[i + 1, c, 0] - x_test[i, c, 0]
            d1 = x[i + 1, c, 1] - x_test[i, c, 1]
            d2 = x[i + 1, c, 2] - x_test[i, c, 2]
            if not ((d0 * d0 + d1 * d1) + d2 * d2) < allowed * allowed:
                return False
    return True


def _bail(s, x, xp, dx, dx_save):
    """Put the state back as substep ``s`` found it and stop there (the numpy loop takes it over)."""
    for i in range(x.shape[0]):
        for c in range(x.shape[1]):
            for j in range(3):
                x[i, c, j] = xp[i, c, j]
                dx[i, c, j] = dx_save[i, c, j]
    return s


def _ground_project(x, c, n, seg, floor1, work):
    """kernels.ground_project for character ``c``, with its operations in its order; False (nothing
    changed) for a vertical link, whose heading the numpy loop decides."""
    below = False
    for i in range(n):
        if x[i + 1, c, 2] < floor1[i]:
            below = True
    if not below:
        return True
    u = work[:, 0:3]
    s_cum = work[:, 3]
    z = work[:, 4]
    dz = work[:, 5]
    hl = work[:, 6]
    for i in range(n):
        for j in range(3):
            u[i, j] = (x[i + 1, c, j] - x[i, c, j]) / seg
        hl[i] = math.sqrt(u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1])
        if hl[i] <= FLAT:
            return False
    z0 = x[0, c, 2]
    for i in range(n):
        v = u[i, 2] * seg
        s_cum[i] = s_cum[i - 1] + v if i else v
    for i in range(n):
        v = floor1[i] - s_cum[i]
        z[i] = max(z[i - 1], v) if i else v
    for i in range(n):
        z[i] = max(z[i], z0) + s_cum[i]
    for i in range(n - 1, -1, -1):
        v = z[i] - (z[i - 1] if i else z0)
        dz[i] = min(max(v, -seg), seg)
    sx = 0.0
    sy = 0.0
    sz = 0.0
    x0, y0 = x[0, c, 0], x[0, c, 1]
    for i in range(n):
        scale = math.sqrt(max(seg * seg - dz[i] * dz[i], 0.0)) / max(hl[i], TINY)
        vx, vy = u[i, 0] * scale, u[i, 1] * scale
        sx = sx + vx if i else vx
        sy = sy + vy if i else vy
        sz = sz + dz[i] if i else dz[i]
        x[i + 1, c, 0] = x0 + sx
        x[i + 1, c, 1] = y0 + sy
        x[i + 1, c, 2] = z0 + sz
    return True


def _named_cache(py_func):
    """numba's on-disk cache of ``py_func``, kept apart for each name this module is imported under. Why:
    numba keys its cache by the source file, and a kernel cached under one name (``flail_strike.solvers``
    in the scripts) fails to load under another (``solvers`` in the tests): it re-imports the module by
    the name it was cached under. The cache lives beside the source, else in the user's cache folder."""

    def named(locator):
        class Named(locator):
            def get_disambiguator(self):
                return f"{super().get_disambiguator()}-{py_func.__module__}-{_CONSTANTS}"

        return Named

    class Impl(caching.CompileResultCacheImpl):
        _locator_classes = [named(caching.InTreeCacheLocator), named(caching.UserWideCacheLocator)]

    class Cache(caching.FunctionCache):
        _impl_class = Impl

    return Cache(py_func)


def _kernels():
    """The compiled kernels (the substeps, the reachable capsules, the head's fix test, the capsules over a
    frame, the whole frames), or None where the numpy loop must run alone."""
    if numba is None or os.environ.get("FLAIL_CHAIN_KERNEL", "compiled") == "numpy":
        return None
    jit = numba.njit(nogil=True, error_model="numpy")
    # the helpers the kernels call are module globals, so numba compiles them in: rebound to their dispatchers
    global _bail, _ground_project, _distance, _still_clear, _run_substeps, _reachable, _head_needs_fix, _interval
    _bail, _ground_project, _distance, _still_clear = map(jit, (_bail, _ground_project, _distance, _still_clear))
    kernels = []
    for function in (_run_substeps, _reachable, _head_needs_fix, _interval, _run_frames):
        kernel = jit(function)
        kernel._cache = _named_cache(function)  # as njit(cache=True), under this module's name
        kernels.append(kernel)
    _run_substeps, _reachable, _head_needs_fix, _interval, _ = kernels  # _run_frames calls the compiled ones
    return tuple(kernels)


# None: the numpy loop runs alone
KERNEL, REACHABLE, HEAD_NEEDS_FIX, INTERVAL, FRAMES = _kernels() or (None,) * 5
