"""What the chain model takes and gives: the chain's spec, the capsules it collides with, its motion."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Capsules", "ChainMotion", "ChainSpec", "check_int", "check_range"]


def check_range(name: str, value: object, lo: float, hi: float, *, lo_open: bool = False) -> float:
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


def check_int(name: str, value: object, lo: int, hi: int) -> int:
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
    which relative motion of neighbouring links dies out; the flail's chain uses 200, ``solvers.flail``).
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
        check_int("link_count", self.link_count, 2, 64)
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
            object.__setattr__(self, name, check_range(name, getattr(self, name), lo, hi))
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
