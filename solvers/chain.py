"""Flail chain model: handle tip -> N links -> heavy head, as substepped XPBD particles.

Model
-----
``N = link_count`` segments of equal rest length ``L = chain_length / N`` join ``N + 1`` particles.
Particle 0 is the anchor (the handle's tip: kinematic, infinite mass), particles ``1..N-1`` are the
link joints and particle ``N`` is the head's centre, so the head's centre hangs ``chain_length`` from
the handle tip (``chain_length`` therefore includes the head's radius). Each link's mass is lumped half
onto each of its two end particles; the head particle also carries ``head_mass``.

Method, per substep ("small steps": many substeps, one constraint iteration each)
-----------------------------------------------------------------------------
1. Predict ``x += h v`` after exact exponential damping and gravity. With ``joint_damping`` the joints'
   friction first pulls each inner particle's velocity toward its two neighbours' mean (a discrete
   Laplacian of the velocities, explicit, so its gain ``joint_damping · h`` is capped at 1/4 to stay
   stable): it damps bending and leaves a straight chain turning as one untouched. Why: without it the
   light links whip, and where the head lands becomes a chaotic function of the hand's path (moving the
   hand's aim 1 cm moved the head up to 4.8 cm on a blow of the built-in fighter; with 200/s, 1.3 cm).
2. One zero-compliance XPBD iteration of the distance constraints (Macklin, Storey, Lu, Terdiman,
   Chentanez, Jeschke & Müller, "Small Steps in Physics Simulation", SCA 2019). Deviation: the
   iteration is solved *directly* rather than by Gauss-Seidel: for a chain ``J W J^T`` is tridiagonal,
   so all constraints of all characters are one block-diagonal LAPACK ``dptsv`` call (as in Deul,
   Kugelstadt, Weiler & Bender, "Direct Position-Based Solver for Stiff Rods", CGF 2018; the same
   step as the "fast projection" of Goldenthal, Harmon, Fattal, Bercovier & Grinspun, "Efficient
   Simulation of Inextensible Cloth", SIGGRAPH 2007). Why: one red-black Gauss-Seidel sweep leaves a
   residual that is a fixed fraction of each substep's violation, and the exact pass below then
   resolves it without mass weighting: a spurious force that does not vanish as ``h -> 0`` (measured
   on a 12-link chain dropped from horizontal: even at 1000 substeps per frame its head was 0.36 m off
   the converged path within 0.7 s). With the direct step that residual is second order and the
   result converges to the XPBD limit (0.15 um off at the same point).
3. Ground plane and capsule push-out (PBD inequality constraints); Coulomb friction on the ground after
   Macklin, Müller, Chentanez & Kim, "Unified Particle Physics for Real-Time Applications", SIGGRAPH
   2014 (the tangential correction is at most mu times the normal one). Capsules are frictionless.
4. Exact inextensibility in the spirit of follow-the-leader (Müller, Kim & Chentanez, "Fast
   Simulation of Inextensible Hair and Fur", VRIPHYS 2012): each segment keeps its direction and gets
   length ``L``, rebuilt outward from the anchor. Deviation: directions come from the positions before
   the pass, not from the already-moved parent, so the pass is one cumulative sum instead of ``N``
   sequential steps; lengths are exact either way. It is what makes the length guarantee hold at any
   anchor speed (the direct step alone can overshoot when a violent anchor move makes a large error).
5. ``v = (x - x_prev) / h`` (PBD velocity update).

After the capsule push-out the exact pass can pull the head back into a capsule, and compression can
leave joints under the ground; so the exact pass is ground-aware (``_ground_project``: follow-the-leader
with a floor, vectorised as a prefix max), and at every output frame the head is moved to a free spot
within reach (``_head_target``) and the chain re-posed to reach it with exact lengths (``_reach_ik``:
Gauss-Newton IK, FABRIK as fallback).

Guarantees at output frames, with the anchor above the ground: every link length exact to rounding; every
particle at least its radius above the ground (joints next to a big head a little higher: they must
reach its centre); the head outside every capsule whenever a free spot is within the chain's reach.
Lengths always win: with no free spot in reach (the anchor deep inside a capsule, or under the ground)
the head or joints are left where the search ended, and ``solvers.quality.chain`` reports the depth.
Link joints are pushed out of capsules each substep but may graze them (only the head is guaranteed).
Between output frames these hold to within one substep's motion.

Internally arrays are particle-major (P, C, 3) so slices along the chain are contiguous for any batch
size; every operation is elementwise or a sequential sum, never a batch-size-dependent reduction, so a
batched run is bit-identical to per-character runs (this matters: the chain is chaotic and amplifies
any rounding difference).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dptsv as _dptsv

__all__ = [
    "Capsules",
    "ChainMotion",
    "ChainSpec",
    "link_frames",
    "simulate_chain",
]

_TINY = 1e-12  # m; a segment shorter than this has no defined direction
_TARGET_CAPSULES = 3  # capsules per pass in the head's free-spot search (a corner of three)
_TARGET_ITERS = 64  # projections when searching a free spot for the head (early exit when found)
_GN_ITERS = 8  # Gauss-Newton iterations to reach it, then FABRIK iterations if needed
_FABRIK_ITERS = 64
_REACH_TOL = 1e-8  # m, well inside _HEAD_FIX_MARGIN
_HEAD_FIX_MARGIN = 1e-7  # m; the head fix aims this far outside a surface so the output is clean
CAPSULE_REACH_SLACK = 0.25  # m past the chain's length a particle may be, mid-substep, when capsules are tested
_LOOP_CUMSUM_MIN_BATCH = 48  # from this many characters a loop of adds beats np.cumsum(axis=0)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis (3-vectors, or 2 for ground friction), always as (p0 + p1) + p2.
    Not einsum (its SIMD/FMA kernels depend on the memory layout) nor add.reduce (its order depends on
    the shape, and it is slow for a short last axis): either would let a character's result depend on
    the batch it is in."""
    p = a * b
    out = p[..., 0].copy()
    for i in range(1, p.shape[-1]):
        out += p[..., i]
    return out


def _seq_sum(a: np.ndarray, axis: int) -> np.ndarray:
    """Sum along ``axis`` strictly in index order (np.sum may switch to pairwise order depending on the
    array's shape, which would make a character's result depend on the batch)."""
    return np.take(np.add.accumulate(a, axis=axis), -1, axis=axis)


def _check_range(name: str, value: object, lo: float, hi: float, *, lo_open: bool = False) -> float:
    """Return ``value`` as a float or raise ValueError naming the parameter and its allowed range."""
    msg = f"{name} must be a finite number in {'(' if lo_open else '['}{lo}, {hi}], got {value!r}"
    if isinstance(value, str | bytes | bool | np.bool_):
        raise ValueError(msg)
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(msg) from None
    if not (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi):
        raise ValueError(msg)
    return v


def _check_int(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= int(value) <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


@dataclass(frozen=True)
class ChainSpec:
    """The flail's chain and head, SI units, in the solve frame (+Z up).

    Ranges (ValueError outside): link_count 2-64, chain_length 0.05-3 m (handle tip to head centre),
    link_mass 1e-4-1 kg (per link), head_mass 0.1-10 kg, head_radius 0.01-0.3 m, damping 0-50 1/s
    (dv/dt = -damping v, a stand-in for air drag and joint friction), gravity 3 components within
    +-100 m/s^2, link_radius 0-0.05 m (collision radius of the link joints), friction 0-2 (Coulomb
    coefficient against the ground), joint_damping 0-400 1/s (friction in the links' joints: the rate at
    which relative motion of neighbouring links dies out; the flail's chain uses 200, ``solvers.aim``).
    """

    link_count: int = 10
    chain_length: float = 0.40
    link_mass: float = 0.03
    head_mass: float = 1.5
    head_radius: float = 0.04
    damping: float = 0.5
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    link_radius: float = 0.008
    friction: float = 0.5
    joint_damping: float = 0.0

    def __post_init__(self) -> None:
        _check_int("link_count", self.link_count, 2, 64)
        for name, lo, hi in (
            ("chain_length", 0.05, 3.0),
            ("link_mass", 1e-4, 1.0),
            ("head_mass", 0.1, 10.0),
            ("head_radius", 0.01, 0.3),
            ("damping", 0.0, 50.0),
            ("link_radius", 0.0, 0.05),
            ("friction", 0.0, 2.0),
            ("joint_damping", 0.0, 400.0),
        ):
            object.__setattr__(self, name, _check_range(name, getattr(self, name), lo, hi))
        msg = f"gravity must be 3 finite numbers each in [-100, 100] m/s^2, got {self.gravity!r}"
        try:
            g = tuple(float(c) for c in self.gravity)
        except (TypeError, ValueError):
            raise ValueError(msg) from None
        if len(g) != 3 or not all(math.isfinite(c) and abs(c) <= 100.0 for c in g):
            raise ValueError(msg)
        object.__setattr__(self, "link_count", int(self.link_count))
        object.__setattr__(self, "gravity", g)

    @property
    def segment_length(self) -> float:
        """Rest length of one link, m."""
        return self.chain_length / self.link_count

    def particle_masses(self) -> np.ndarray:
        """(N+1,) lumped particle masses, kg; the anchor's is inf (kinematic)."""
        m = np.full(self.link_count + 1, self.link_mass)
        m[0] = np.inf
        m[-1] = 0.5 * self.link_mass + self.head_mass
        return m

    def particle_radii(self) -> np.ndarray:
        """(N+1,) collision radii, m: anchor 0 (never collided), joints link_radius, head head_radius."""
        r = np.full(self.link_count + 1, self.link_radius)
        r[0] = 0.0
        r[-1] = self.head_radius
        return r


@dataclass(frozen=True)
class Capsules:
    """The wielder's body capsules (and optionally targets) per output frame, solve frame, metres.

    ``a``, ``b``: segment end points, (F, K, 3) shared by all characters or (C, F, K, 3) per character;
    ``radius``: (K,); ``is_target``: optional (K,) bool. Target capsules push the chain out like the
    others *and* the head's touching them is reported in ``ChainMotion.contact*``. Between output
    frames capsules move linearly.
    """

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    is_target: np.ndarray | None = None

    def __post_init__(self) -> None:
        a = np.array(self.a, dtype=np.float64)
        b = np.array(self.b, dtype=np.float64)
        r = np.array(self.radius, dtype=np.float64)
        if a.ndim not in (3, 4) or a.shape[-1] != 3 or a.shape[-3] < 1:
            raise ValueError(f"capsules.a must have shape (F, K, 3) or (C, F, K, 3), got {a.shape}")
        if b.shape != a.shape:
            raise ValueError(f"capsules.b must have the shape of capsules.a {a.shape}, got {b.shape}")
        k = a.shape[-2]
        if r.shape != (k,):
            raise ValueError(f"capsules.radius must have shape ({k},), got {r.shape}")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("capsules.a and capsules.b must be finite (no NaN/inf)")
        if not (np.isfinite(r).all() and (r >= 0.0).all() and (r <= 5.0).all()):
            raise ValueError("capsules.radius must be finite and in [0, 5] m")
        t = np.zeros(k, dtype=bool) if self.is_target is None else np.array(self.is_target)
        if t.shape != (k,) or t.dtype != bool:
            raise ValueError(f"capsules.is_target must be a bool array of shape ({k},), got {t.dtype} {t.shape}")
        for name, val in (("a", a), ("b", b), ("radius", r), ("is_target", t)):
            val.flags.writeable = False
            object.__setattr__(self, name, val)

    @property
    def frame_count(self) -> int:
        return self.a.shape[-3]

    @property
    def count(self) -> int:
        return self.a.shape[-2]


@dataclass(frozen=True)
class ChainMotion:
    """The simulated chain per output frame; a leading (C,) axis only when the anchor was batched.

    ``positions``, ``velocities``: (..., F, N+1, 3), particle 0 = anchor, ``head_index`` = N = head.
    ``head_speed``: (..., F) m/s. The contact fields report the head touching a target capsule during
    the substeps leading to each frame (never at frame 0): ``contact`` bool; ``contact_point`` the point
    on the target's surface at the first touch (zeros without contact); ``contact_normal`` the target's
    outward unit normal there; ``contact_speed`` the head's approach speed along it relative to the
    moving capsule (m/s, >= 0); ``contact_capsule`` the capsule index (-1 without contact).
    """

    positions: np.ndarray
    velocities: np.ndarray
    head_index: int
    fps: float
    spec: ChainSpec
    head_speed: np.ndarray
    contact: np.ndarray
    contact_point: np.ndarray
    contact_normal: np.ndarray
    contact_speed: np.ndarray
    contact_capsule: np.ndarray
    substeps: int
    batched: bool


# ----------------------------------------------------------------------------------------------------
# inputs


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


def _hermite_substeps(p: np.ndarray, substeps: int) -> np.ndarray:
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


def _initial_state(x0: np.ndarray, spec: ChainSpec, floor: np.ndarray) -> np.ndarray:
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


# ----------------------------------------------------------------------------------------------------
# kernels (particle-major: x is (P, C, 3))


def _prefix_sum(d: np.ndarray) -> None:
    """In-place cumulative sum along axis 0, always in the same sequential order (batch-independent)."""
    if d.shape[1] < _LOOP_CUMSUM_MIN_BATCH:
        np.cumsum(d, axis=0, out=d)
    else:
        for j in range(1, d.shape[0]):
            d[j] += d[j - 1]


def _project_lengths(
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
    ln[...] = _dot(d, d)
    np.sqrt(ln, out=ln)
    if ln.min() > _TINY:
        d /= ln[..., None]
    else:
        fb = fallback[1:] - fallback[:-1]
        fl = np.sqrt(_dot(fb, fb))
        down = np.array([0.0, 0.0, -1.0])
        fb = np.where((fl > _TINY)[..., None], fb / np.maximum(fl, _TINY)[..., None], down)
        d[...] = np.where((ln > _TINY)[..., None], d / np.maximum(ln, _TINY)[..., None], fb)
    _prefix_sum(d)
    d *= seg
    np.add(d, x[:1], out=x[1:])


def _reachable_floors(floor: np.ndarray, seg: float) -> np.ndarray:
    """Lowest allowed height per particle: its own floor, raised so that every later particle's floor
    stays within reach (``eff_i = max_{k>=i} floor_k - (k - i) L``). A big head resting on the ground
    thus lifts the last links towards its centre instead of leaving a rise no link could span."""
    eff = floor.astype(np.float64).copy()
    for i in range(eff.size - 2, 0, -1):
        eff[i] = max(eff[i], eff[i + 1] - seg)
    return eff


def _ground_project(x: np.ndarray, seg: float, floor: np.ndarray) -> None:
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
    scale = np.sqrt(np.maximum(seg * seg - dz * dz, 0.0)) / np.maximum(hl, _TINY)
    dxy = u[..., :2] * scale[..., None]
    flat = hl <= 1e-9  # a vertical link has no heading: lay it along +X
    if flat.any():
        dxy[..., 0] = np.where(flat, np.sqrt(np.maximum(seg * seg - dz * dz, 0.0)), dxy[..., 0])
        dxy[..., 1] = np.where(flat, 0.0, dxy[..., 1])
    _prefix_sum(dxy)
    xs[1:, :, :2] = xs[:1, :, :2] + dxy
    _prefix_sum(dz)
    xs[1:, :, 2] = z0 + dz
    x[:, idx] = xs


def _solve_blocks(diag: np.ndarray, off: np.ndarray, rhs: np.ndarray, n: int) -> None:
    """Solve each character's tridiagonal block alone (rare path, after the batched call reported a
    non-positive-definite block); a block that fails gets lambda = 0 (no correction this substep, the
    exact pass still holds the lengths), the others the same bits as in the batched call."""
    for k in range(rhs.shape[0]):
        sol, info = _dptsv(diag[k * n : (k + 1) * n], off[k, :-1], rhs[k])[2:]
        rhs[k] = sol if info == 0 else 0.0


def _segment_closest(
    p: np.ndarray, a: np.ndarray, ab: np.ndarray, inv_ab2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points p against segments a + t ab (broadcasting): (t, d = p - closest point, |d|)."""
    ap = p - a
    t = _dot(ap, ab) * inv_ab2
    np.clip(t, 0.0, 1.0, out=t)
    d = ap - t[..., None] * ab
    return t, d, np.sqrt(_dot(d, d))


def _safe_normals(d: np.ndarray, dist: np.ndarray, fallback: Callable[[], np.ndarray], ab: np.ndarray) -> np.ndarray:
    """Unit push-out normals d/|d|. A point exactly on a capsule's axis has none; then use
    ``fallback()`` (the way back to where it came from), else a fixed perpendicular of the axis, else
    +Z: always defined and deterministic."""
    n = d / np.maximum(dist, _TINY)[..., None]
    bad = dist <= 1e-9
    if bad.any():
        fb = np.broadcast_to(fallback(), d.shape)
        fl = np.sqrt(_dot(fb, fb))
        ax = np.broadcast_to(ab, d.shape)
        p1 = np.cross(ax, np.array([1.0, 0.0, 0.0]))
        p2 = np.cross(ax, np.array([0.0, 1.0, 0.0]))
        use2 = _dot(p1, p1) < _dot(p2, p2)
        perp = np.where(use2[..., None], p2, p1)
        pl = np.sqrt(_dot(perp, perp))
        alt = np.where((pl > 1e-9)[..., None], perp / np.maximum(pl, _TINY)[..., None], np.array([0.0, 0.0, 1.0]))
        alt = np.where((fl > 1e-9)[..., None], fb / np.maximum(fl, _TINY)[..., None], alt)
        n = np.where(bad[..., None], alt, n)
    return n


class _CapsuleTrack:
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
        self.a = np.ascontiguousarray(np.broadcast_to(a, shape).transpose(1, 0, 2, 3))
        self.b = np.ascontiguousarray(np.broadcast_to(b, shape).transpose(1, 0, 2, 3))
        self.da = np.diff(self.a, axis=0)
        self.db = np.diff(self.b, axis=0)
        self.radius = caps.radius
        self.target_idx = np.nonzero(caps.is_target)[0]
        self.k = caps.count

    def at(self, frame: int, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, ab, 1/|ab|^2), each (C, K, ...), at fraction u of the interval frame -> frame + 1."""
        if frame >= self.a.shape[0] - 1:
            a, b = self.a[-1], self.b[-1]
        else:
            a = self.a[frame] + u * self.da[frame]
            b = self.b[frame] + u * self.db[frame]
        ab = b - a
        return a, ab, 1.0 / np.maximum(_dot(ab, ab), _TINY)

    def within(self, frame: int, anchors: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Indices of the capsules that some character's chain could touch in the interval ``frame``:
        ``anchors`` (S, C, 3) are the anchor at the interval's substeps, ``reach`` (K,) how far from the
        anchor a particle's surface can get, capsule radius included. The others are skipped that frame,
        which changes nothing: they would push no particle (their overlaps are all negative)."""
        s = anchors.shape[0]
        u = (np.arange(1, s + 1) / s)[:, None, None, None]
        last = frame >= self.a.shape[0] - 1
        a = self.a[-1][None] if last else self.a[frame][None] + u * self.da[frame][None]
        b = self.b[-1][None] if last else self.b[frame][None] + u * self.db[frame][None]
        ab = b - a
        _, _, dist = _segment_closest(anchors[:, :, None, :], a, ab, 1.0 / np.maximum(_dot(ab, ab), _TINY))
        return np.nonzero((dist <= reach).any(axis=(0, 1)))[0]

    def some(self, frame: int, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The capsules ``ks`` over the interval ``frame``: (a, Δa, b, Δb), each (C, len(ks), 3), so that a
        substep interpolates them as :meth:`at` does (the same arithmetic, on fewer capsules; past the last
        frame Δ is 0, which holds them still there as :meth:`at` does)."""
        if frame >= self.a.shape[0] - 1:
            a, b = self.a[-1][:, ks], self.b[-1][:, ks]
            return a, np.zeros_like(a), b, np.zeros_like(b)
        return self.a[frame][:, ks], self.da[frame][:, ks], self.b[frame][:, ks], self.db[frame][:, ks]

    def point_velocity(self, frame: int, t: np.ndarray, fps: float) -> np.ndarray:
        """Velocity (C, K, 3) of the axis points at parameter t (C, K) during the interval ``frame``."""
        if frame >= self.a.shape[0] - 1:
            return np.zeros(t.shape + (3,))
        va, vb = self.da[frame] * fps, self.db[frame] * fps
        return va + t[..., None] * (vb - va)


def _head_target(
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
            _, d, dist = _segment_closest(h[:, None], a, ab, inv)
            pen = radius + head_radius + _HEAD_FIX_MARGIN - dist
            order = np.argsort(-pen, axis=1, kind="stable")[:, :_TARGET_CAPSULES]
            for slot in range(order.shape[1]):
                k = order[:, slot]
                p[:, 1 + slot] = pen[rows, k]
                nrm[:, 1 + slot] = _safe_normals(d[rows, k], dist[rows, k], lambda h=h: x0 - h, ab[rows, k])
        rv = h - x0
        rl = np.sqrt(_dot(rv, rv))
        nrm[:, -1] = -rv / np.maximum(rl, _TINY)[:, None]
        p[:, -1] = rl - reach
        if p.max() <= 0.0:
            break
        act = p > 0.0
        gram = _dot(nrm[:, :, None, :], nrm[:, None, :, :])
        for _round in range(2):
            both = act[:, :, None] & act[:, None, :]
            g = np.where(both, gram, np.eye(nc)) + reg
            coef = np.linalg.solve(g, np.where(act, p, 0.0)[..., None])[..., 0]
            step = _seq_sum(np.where(act, coef, 0.0)[..., None] * nrm, axis=1)
            broken = ~act & (p - _dot(nrm, step[:, None, :]) > 1e-12)
            if not broken.any():
                break
            act |= broken
        sl = np.sqrt(_dot(step, step))
        step *= np.minimum(1.0, 0.5 * reach / np.maximum(sl, _TINY))[:, None]
        h = h + step
        rv = h - x0
        rl = np.sqrt(_dot(rv, rv))
        h = np.where((rl > reach)[:, None], x0 + rv * (reach / np.maximum(rl, _TINY))[:, None], h)
    return h


def _place(xs: np.ndarray, i: int, j: int, seg: float, floor: np.ndarray | None) -> None:
    """Put particle i at distance ``seg`` from particle j along its bearing from j; with ``floor``
    (heights per particle) tilt the link up, at the same length, if it would end below particle i's
    floor. Bearings of coincident particles default to -Z, horizontal ones to +X."""
    dv = xs[i] - xs[j]
    dl = np.sqrt(_dot(dv, dv))
    dv = np.where((dl > _TINY)[:, None], dv / np.maximum(dl, _TINY)[:, None], np.array([0.0, 0.0, -1.0]))
    new = xs[j] + seg * dv
    if floor is not None and i > 0:
        low = new[:, 2] < floor[i]
        if low.any():
            dz = np.clip(floor[i] - xs[j][:, 2], -seg, seg)
            hl = np.sqrt(dv[:, 0] ** 2 + dv[:, 1] ** 2)
            hx = np.where(hl > 1e-9, dv[:, 0] / np.maximum(hl, _TINY), 1.0)
            hy = np.where(hl > 1e-9, dv[:, 1] / np.maximum(hl, _TINY), 0.0)
            hn = np.sqrt(np.maximum(seg * seg - dz * dz, 0.0))
            lifted = np.stack([xs[j][:, 0] + hx * hn, xs[j][:, 1] + hy * hn, xs[j][:, 2] + dz], axis=1)
            new = np.where(low[:, None], lifted, new)
    xs[i] = new


def _reach_ik(xs: np.ndarray, seg: float, target: np.ndarray, floor: np.ndarray) -> None:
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
    tl = np.sqrt(_dot(tv, tv))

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
        mat = (1.0 + 1e-6) * n * eye - _seq_sum(u[..., :, None] * u[..., None, :], axis=0)
        lam = np.linalg.solve(mat, (target[g] - ys[-1])[..., None] / seg)[..., 0]
        u += lam[None] - _dot(u, lam[None])[..., None] * u
        u /= np.sqrt(_dot(u, u))[..., None]
        _prefix_sum(u)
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


def _fix_head(
    x: np.ndarray,
    seg: float,
    head_radius: float,
    floor: np.ndarray,
    caps: _CapsuleTrack | None,
    cap_now: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    radius: np.ndarray | None = None,
) -> None:
    """Take the head out of every capsule and above the ground keeping each link length exact and the
    joints above their ``floor`` (P,): find a free reachable spot (``_head_target``), then reach it
    (``_reach_ik``). Lengths always win: if no free spot is in reach, the head is left where the search
    ended. ``radius`` (C, K) replaces the capsules' radii per character (a disarmed target: −inf)."""
    head = x[-1]
    floor_head = float(floor[-1])
    need = head[:, 2] < floor_head
    if caps is not None:
        radius = np.broadcast_to(caps.radius, (x.shape[1], caps.k)) if radius is None else radius
        a, ab, inv = cap_now
        _, _, dist = _segment_closest(head[:, None], a, ab, inv)
        need |= (radius + head_radius - dist).max(axis=1) > 0.0
    if not need.any():
        return
    idx = np.nonzero(need)[0]
    cap = None if caps is None else (a[idx], ab[idx], inv[idx])
    radius = np.zeros((len(idx), 0)) if caps is None else radius[idx]
    reach = seg * (x.shape[0] - 1) * (1.0 - 1e-9)
    target = _head_target(head[idx], x[0, idx], reach, head_radius, floor_head, radius, cap)
    xs = x[:, idx]
    _reach_ik(xs, seg, target, floor)
    x[:, idx] = xs


def _armed_contacts(
    x: np.ndarray, track: _CapsuleTrack, cap_now: tuple[np.ndarray, np.ndarray, np.ndarray], radii: np.ndarray
) -> np.ndarray:
    """(P, C, K) booleans for the particles ``x`` (anchor first): which particle-capsule contacts act.
    Every body capsule acts; so does a target, except on the particles inside it when the anchor starts
    inside it too (those join once they leave it).

    Why: a target standing closer than the weapon's rest pose (a step back's reason) holds the handle's
    tip inside it; pushing a chain anchored inside a capsule out of it cannot succeed, and trying flung
    the head at 30-160 m/s. The opponent's capsule is a stand-in: the chain passes through it until free.
    """
    a, ab, inv = cap_now
    _, _, dist = _segment_closest(x[:, :, None, :], a, ab, inv)
    inside = dist < track.radius[None, None, :] + radii[:, None, None]
    is_target = np.zeros(track.k, dtype=bool)
    is_target[track.target_idx] = True
    stuck = inside[0] & is_target[None, :]  # (C, K): the anchor starts inside this target
    return ~(inside[1:] & stuck[None])


def _head_radii(track: _CapsuleTrack | None, armed: np.ndarray | None) -> np.ndarray | None:
    """(C, K) capsule radii for the head's fix: −inf where the head's contact is not armed."""
    if track is None or armed is None:
        return None
    return np.where(armed[-1], track.radius[None, :], -np.inf)


def _record_contact(cpen, nrm, dd, tt, x, xp, inv_h, track, f, fps, out_f, out, ks) -> None:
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
    c_speed[ci, out_f] = np.maximum(0.0, -_dot(vrel, nh))
    c_index[ci, out_f] = kk


# ----------------------------------------------------------------------------------------------------
# simulation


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
) -> ChainMotion:
    """Simulate the chain hanging from a kinematic handle tip ``anchor``, (F, 3) or batched (C, F, 3).

    fps in (0, 1000]; ``substeps`` per frame in [1, 1000] (8 at 30 fps is a 240 Hz step); ground_z the
    ground height. ``initial`` ((N+1, 3) or (C, N+1, 3)) gives the starting positions; its anchor entry
    is replaced by the anchor's first position and its link lengths are made exact. Without it the chain
    hangs straight down (lying along +X where it reaches the ground). The chain starts at rest;
    ``settle_frames`` (>= 0) frames with the anchor held at its first position run first, not output;
    with two or more the first keeps no velocity at all, so a chain that starts inside a capsule is
    moved out rather than thrown. A target capsule the anchor starts inside does not act on the links
    inside it until they leave it (:func:`_armed_contacts`).
    """
    if not isinstance(spec, ChainSpec):
        raise ValueError(f"spec must be a ChainSpec, got {type(spec).__name__}")
    fps = _check_range("fps", fps, 0.0, 1000.0, lo_open=True)
    substeps = _check_int("substeps", substeps, 1, 1000)
    settle = _check_int("settle_frames", settle_frames, 0, 100_000)
    ground_z = _check_range("ground_z", ground_z, -1e5, 1e5)
    if capsules is not None and not isinstance(capsules, Capsules):
        raise ValueError(f"capsules must be a Capsules or None, got {type(capsules).__name__}")
    anc, batched = _as_anchor(anchor)
    c, f_out = anc.shape[:2]
    n, seg = spec.link_count, spec.segment_length
    pcount = n + 1
    track = None
    if capsules is not None and capsules.count:
        track = _CapsuleTrack(capsules, c, f_out, settle)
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
    f_total = anc.shape[1]

    h = 1.0 / (fps * substeps)
    inv_h = 1.0 / h
    w = 1.0 / spec.particle_masses()  # anchor: 0
    radii = spec.particle_radii()
    floor = _reachable_floors(ground_z + radii, seg)
    floor1 = floor[1:]
    floor_max = float(floor1.max())
    floor_head = float(floor[-1])
    mu = spec.friction
    damp = math.exp(-spec.damping * h)
    sub = _hermite_substeps(anc, substeps)
    # friction in the links' joints damps bending (a straight chain turning as one is not slowed); the
    # explicit Laplacian is stable up to a gain of 1/4 (at the aim's ~1 ms step, 200/s gives 0.21)
    joint_k = min(spec.joint_damping * h, 0.25)

    # initial state, made exact
    if initial is None:
        x = _initial_state(anc[:, 0], spec, floor)
    else:
        x = np.array(init.transpose(1, 0, 2), order="C")  # a copy: init may be a broadcast view
    x[0] = anc[:, 0]
    hang = x[:1] - (np.arange(pcount) * seg)[:, None, None] * np.array([0.0, 0.0, 1.0])
    _project_lengths(x, seg, hang)
    cap_now = track.at(0, 0.0) if track is not None else None
    _ground_project(x, seg, floor1[:, None])
    armed = None  # (N, C, K) while some particle-capsule contact does not act yet (see _armed_contacts)
    if track is not None:
        armed = _armed_contacts(x, track, cap_now, radii)
        armed = None if armed.all() else armed
    _fix_head(x, seg, spec.head_radius, floor, track, cap_now, _head_radii(track, armed))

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
    loop_sum = c >= _LOOP_CUMSUM_MIN_BATCH
    floor_col = floor1[:, None]
    d = np.empty((n, c, 3))
    d_a, d_b = d[:-1], d[1:]
    sq = np.empty((n, c, 3))
    sq_a = sq[:-1]
    ln = np.empty((n, c))
    ln3 = ln[..., None]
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
    neg_wmid = -w[1:-1, None]
    w_col = w[1:, None, None]
    if track is not None:
        rr = track.radius[None, None, :] + radii[1:, None, None]  # (N, 1, K)
        # how far a particle's surface can be from the anchor when the capsules are tested: the chain's
        # length, plus a substep's motion before its lengths are made exact again (CAPSULE_REACH_SLACK)
        reach = spec.chain_length + float(radii.max()) + track.radius + CAPSULE_REACH_SLACK

    # local names for the hot loop (saves the attribute look-ups on every call)
    copyto, multiply, add, subtract, sqrt, maximum, cumsum = (
        np.copyto,
        np.multiply,
        np.add,
        np.subtract,
        np.sqrt,
        np.maximum,
        np.cumsum,
    )
    sq0, sq1, sq2 = sq[..., 0], sq[..., 1], sq[..., 2]
    sqa0, sqa1, sqa2 = sq_a[..., 0], sq_a[..., 1], sq_a[..., 2]
    for f in range(f_total - 1):
        out_f = f + 1 - settle
        armed_k = None
        if track is not None:  # the capsules the chain can reach this frame (the others push nothing)
            ks = track.within(f, sub[f * substeps : (f + 1) * substeps], reach)
            rr_k = rr[..., ks]
            ka, kda, kb, kdb = track.some(f, ks)
            if armed is not None:  # far from a capsule a particle is free of it, as it would be tested
                armed[:, :, np.setdiff1d(np.arange(track.k), ks)] = True
                if armed.all():
                    armed = None
                else:
                    armed_k = armed[:, :, ks]
        for s in range(substeps):
            copyto(xp, x)
            if damp != 1.0:
                dx *= damp  # exact exponential damping of h v
            if joint_k:  # bending damper: each joint's velocity pulled toward its neighbours' mean
                subtract(dx[:-2], dx[1:-1], out=bend)
                bend += dx[2:]
                bend -= dx[1:-1]
                bend *= joint_k
                dx[1:-1] += bend
            dx += gh2
            x += dx  # predict
            x_anchor[...] = sub[f * substeps + s]
            # one zero-compliance XPBD iteration, solved directly: (J W J^T) lambda = -C
            subtract(x_dyn, x_tail, out=d)
            multiply(d, d, out=sq)  # |d|^2 as (p0 + p1) + p2, like _dot
            add(sq0, sq1, out=ln)
            ln += sq2
            sqrt(ln, out=ln)
            subtract(seg, ln, out=rhs_t)
            maximum(ln, _TINY, out=ln)
            d /= ln3
            multiply(d_a, d_b, out=sq_a)
            add(sqa0, sqa1, out=off_t)
            off_t += sqa2
            off_t *= neg_wmid
            if _dptsv(diag, off_flat, rhs_flat, overwrite_b=1)[3] != 0:
                _solve_blocks(diag, off, rhs, n)  # a degenerate block: solve them one by one
            multiply(d, lam3, out=g_j)
            subtract(g_j, g_next, out=corr)  # x_i += w_i (lambda_{i-1} n_{i-1} - lambda_i n_i)
            corr *= w_col
            x_dyn += corr
            # ground: push-out with Coulomb friction
            if x_z.min() < floor_max:
                np.subtract(floor_col, x_z, out=pen)
                np.maximum(pen, 0.0, out=pen)
                if mu > 0.0:
                    dxy = x[1:, :, :2] - xp[1:, :, :2]
                    dl = np.sqrt(_dot(dxy, dxy))
                    frac = np.minimum(1.0, mu * pen / np.maximum(dl, _TINY))
                    x[1:, :, :2] -= dxy * frac[..., None]
                x_z += pen
            # capsules: push-out, and the head's contacts with targets
            if track is not None and ks.size:
                u = (s + 1) / substeps
                a = ka + u * kda
                ab = kb + u * kdb - a
                inv = 1.0 / np.maximum(_dot(ab, ab), _TINY)
                tt, dd, dist = _segment_closest(x_dyn[:, :, None, :], a, ab, inv)
                cpen = rr_k - dist
                if armed_k is not None:  # a particle that started inside a target is free of it till it leaves
                    armed_k |= cpen <= 0.0
                    cpen = np.where(armed_k, cpen, -1.0)
                if cpen.max() > 0.0:
                    nrm = _safe_normals(dd, dist, lambda dd=dd, x=x: (xp - x)[1:, :, None, :] + dd, ab)
                    if track.target_idx.size and out_f >= 1:
                        _record_contact(cpen, nrm, dd, tt, x, xp, inv_h, track, f, fps, out_f, contact_out, ks)
                    x_dyn += _seq_sum(np.where(cpen > 0.0, cpen, 0.0)[..., None] * nrm, axis=2)
            # exact inextensibility (inlined _project_lengths: this loop is the hot path)
            subtract(x_dyn, x_tail, out=d)
            multiply(d, d, out=sq)
            add(sq0, sq1, out=ln)
            ln += sq2
            sqrt(ln, out=ln)
            if ln.min() > _TINY:
                d /= ln3
                if loop_sum:
                    for j in range(1, n):
                        d[j] += d[j - 1]
                else:
                    cumsum(d, axis=0, out=d)
                d *= seg
                add(d, x_anchor_row, out=x_dyn)
            else:
                _project_lengths(x, seg, xp, d, ln)
            if x_z.min() < floor_max:
                _ground_project(x, seg, floor_col)
            if f == 0 and settle > 1:
                dx.fill(0.0)  # the first settle frame is quasi-static: it resolves the start's overlaps
            else:
                subtract(x, xp, out=dx)
        if armed_k is not None:
            armed[:, :, ks] = armed_k
            armed = None if armed.all() else armed
        if out_f >= 0:
            if track is not None or x[-1, :, 2].min() < floor_head:
                cap_now = track.at(f, 1.0) if track is not None else None
                _fix_head(x, seg, spec.head_radius, floor, track, cap_now, _head_radii(track, armed))
            pos_out[:, out_f] = x.transpose(1, 0, 2)
            np.multiply(dx.transpose(1, 0, 2), inv_h, out=vel_out[:, out_f])

    head_v = vel_out[:, :, n]
    head_speed = np.sqrt(_dot(head_v, head_v))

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


# ----------------------------------------------------------------------------------------------------
# for the Blender side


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
    ln = np.sqrt(_dot(y, y))
    y = y / np.maximum(ln, _TINY)[..., None]
    bad = ln <= _TINY
    if bad.any():  # a zero-length link keeps the previous frame's direction (-Z at frame 0)
        for i in range(f):
            prev = y[:, i - 1] if i else np.array([0.0, 0.0, -1.0])
            y[:, i] = np.where(bad[:, i, :, None], prev, y[:, i])
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])

    def perpendicular(ref: np.ndarray, yy: np.ndarray) -> np.ndarray:
        return ref - _dot(ref, yy)[..., None] * yy

    def unit(v: np.ndarray) -> np.ndarray:
        return v / np.sqrt(_dot(v, v))[..., None]

    rot = np.empty(y.shape + (3,))
    xa, xb = perpendicular(np.broadcast_to(ex, y[:, 0].shape), y[:, 0]), perpendicular(ey, y[:, 0])
    xr = unit(np.where((_dot(xa, xa) > 1e-6)[..., None], xa, xb))
    rot[:, 0, ..., 0], rot[:, 0, ..., 1], rot[:, 0, ..., 2] = xr, y[:, 0], np.cross(xr, y[:, 0])
    for i in range(1, f):  # transport over time, vectorised over characters and links
        yp, yn = y[:, i - 1], y[:, i]
        ax = np.cross(yp, yn)
        cth = _dot(yp, yn)
        scale = _dot(ax, xr) / np.maximum(1.0 + cth, 1e-9)
        xt = xr * cth[..., None] + np.cross(ax, xr) + ax * scale[..., None]
        xt = perpendicular(np.where((1.0 + cth <= 1e-9)[..., None], xr, xt), yn)  # 180 deg: keep the axis
        fallback = np.where((np.abs(yn[..., :1]) < 0.9), perpendicular(ex, yn), perpendicular(ey, yn))
        xr = unit(np.where((_dot(xt, xt) > 1e-18)[..., None], xt, fallback))
        rot[:, i, ..., 0], rot[:, i, ..., 1], rot[:, i, ..., 2] = xr, yn, np.cross(xr, yn)
    return mid.reshape(lead + (f, p - 1, 3)), rot.reshape(lead + (f, p - 1, 3, 3))
