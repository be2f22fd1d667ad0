"""What the chain model takes and gives: the chain's spec, the capsules it collides with, its motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import CHAIN_LENGTH, HEAD_MASS, HEAD_RADIUS, LINK_COUNT, LINK_MASS, Range, check_count, check_number

__all__ = ["DAMPING", "FRICTION", "GRAVITY", "JOINT_DAMPING", "LINK_RADIUS", "Capsules", "ChainMotion", "ChainSpec"]


# the chain's own quantities (its sizes and masses are the weapon's: solvers.validation)
DAMPING = Range(0.0, 50.0, "1/s")
LINK_RADIUS = Range(0.0, 0.05, "m")
FRICTION = Range(0.0, 2.0)
JOINT_DAMPING = Range(0.0, 400.0, "1/s")
GRAVITY = Range(-100.0, 100.0, "m/s^2")  # each component
_FIELDS = {
    "chain_length": CHAIN_LENGTH,
    "link_mass": LINK_MASS,
    "head_mass": HEAD_MASS,
    "head_radius": HEAD_RADIUS,
    "damping": DAMPING,
    "link_radius": LINK_RADIUS,
    "friction": FRICTION,
    "joint_damping": JOINT_DAMPING,
}


@dataclass(frozen=True)
class ChainSpec:
    """The flail's chain and head, SI units, in the solve frame (+Z up).

    Ranges (ValueError outside): link_count, chain_length (handle tip to head centre), link_mass (per
    link), head_mass and head_radius as the weapon's (``solvers.validation``); damping 0-50 1/s (dv/dt =
    -damping v, a stand-in for air drag and joint friction), gravity 3 components within +-100 m/s^2,
    link_radius 0-0.05 m (collision radius of the link joints), friction 0-2 (Coulomb coefficient against
    the ground), joint_damping 0-400 1/s (friction in the links' joints: the rate at which relative motion
    of neighbouring links dies out; the flail's chain uses 200, ``solvers.flail``).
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
        object.__setattr__(self, "link_count", check_count("link_count", self.link_count, LINK_COUNT))
        for name, allowed in _FIELDS.items():
            object.__setattr__(self, name, check_number(name, getattr(self, name), allowed))
        g = self.gravity
        if not isinstance(g, tuple | list | np.ndarray) or len(g) != 3:
            raise ValueError(f"gravity must be 3 numbers; allowed range: each {GRAVITY.text()}; got {g!r}")
        object.__setattr__(self, "gravity", tuple(check_number(f"gravity[{i}]", c, GRAVITY) for i, c in enumerate(g)))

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
