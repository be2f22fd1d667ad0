"""Strike inputs as plain data: the weapon, the target and the strike parameters.

Every numeric field carries its unit, range and a description in the dataclass field's metadata so
that the Blender panel (and the validation here) read them from one place: :func:`describe_fields`.
Angles are in degrees (what an animator types); the solvers convert to radians.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from .validation import (
    CHAIN_LENGTH,
    FPS,
    HEAD_MASS,
    HEAD_RADIUS,
    LINK_COUNT,
    LINK_MASS,
    Range,
    check_number,
)

STRIKE_TYPES: tuple[str, ...] = ("side_swing", "overhead")
# Per blow type: alpha (formula 3.3, degrees) and k (formula 3.2) when the params leave them None.
# The overhead aims at the head (k 1.5: 0.75 h above the centre); its arc spans A¹B, so a smaller alpha.
TYPE_DEFAULTS: dict[str, dict[str, float]] = {
    "side_swing": {"swing_angle": 35.0, "height_coef": 0.9},
    "overhead": {"swing_angle": 30.0, "height_coef": 1.5},
}
# the striking hand's choices, right first as the panel lists them (per-side arrays: geometry.SIDES, l first)
STRIKE_SIDES: tuple[str, ...] = ("r", "l")


def _spec(
    default: Any,
    unit: str,
    lo: float | None,
    hi: float | None,
    description: str,
    *,
    choices: tuple[str, ...] | None = None,
    optional: bool = False,
    integer: bool = False,
) -> Any:
    """A dataclass field whose metadata holds what a UI and the validator need."""
    return _ranged(default, Range(lo, hi, unit, integer), description, choices=choices, optional=optional)


def _ranged(
    default: Any, allowed: Range, description: str, *, choices: tuple[str, ...] | None = None, optional: bool = False
) -> Any:
    """A field of a quantity whose range is shared with other modules (``solvers.validation``)."""
    meta = {
        "unit": allowed.unit,
        "min": allowed.lo,
        "max": allowed.hi,
        "range": allowed,
        "description": description,
        "choices": choices,
        "optional": optional,
        "integer": allowed.integer,
    }
    if isinstance(default, (tuple, list)):
        value = tuple(default)
        return field(default_factory=lambda: value, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class FieldSpec:
    """One input field as a UI sees it."""

    name: str
    unit: str
    default: Any
    min: float | None
    max: float | None
    description: str
    choices: tuple[str, ...] | None
    optional: bool
    allowed: Range  # min, max and unit as validation checks them (solvers.validation.check_number)


def describe_fields(cls: type) -> list[FieldSpec]:
    """The fields of :class:`Weapon`, :class:`Target` or :class:`StrikeParams` with unit, default, range."""
    out = []
    for f in fields(cls):
        m = f.metadata
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            default = None
        out.append(
            FieldSpec(
                name=f.name,
                unit=m.get("unit", ""),
                default=default,
                min=m.get("min"),
                max=m.get("max"),
                description=m.get("description", ""),
                choices=m.get("choices"),
                optional=bool(m.get("optional", False)),
                allowed=m.get("range", Range(None, None)),
            )
        )
    return out


def _validate_fields(obj: Any) -> None:
    """Check every field against its metadata: type, finiteness, range, choices. A number within float32
    rounding beyond a bound is set to the bound (``validation.check_number``)."""
    owner = type(obj).__name__
    for f in fields(obj):
        m = f.metadata
        if "unit" not in m:
            continue
        value = getattr(obj, f.name)
        if value is None:
            if m.get("optional"):
                continue
            raise ValueError(f"{owner}.{f.name} must be set; allowed range: {m['range'].text()}")
        if m.get("choices") is not None:
            if value not in m["choices"]:
                raise ValueError(f"{owner}.{f.name} = {value!r}; allowed: {', '.join(m['choices'])}")
            continue
        if m.get("unit") == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{owner}.{f.name} must be True or False; got {value!r}")
            continue
        if isinstance(value, tuple):
            checked = tuple(check_number(f"{owner}.{f.name}[{i}]", item, m["range"]) for i, item in enumerate(value))
            if checked != value:
                object.__setattr__(obj, f.name, checked)
            continue
        checked = check_number(f"{owner}.{f.name}", value, m["range"])
        if checked != value:
            object.__setattr__(obj, f.name, checked)


@dataclass(frozen=True)
class Weapon:
    """A flail: a rigid handle, a chain of links, one heavy head."""

    handle_length: float = _spec(0.5, "m", 0.1, 2.0, "length of the handle from the grip to the chain")
    chain_length: float = _ranged(0.4, CHAIN_LENGTH, "length of the chain from the handle's tip to the head")
    link_count: int = _ranged(10, LINK_COUNT, "number of chain links")
    head_radius: float = _ranged(0.04, HEAD_RADIUS, "radius of the (spherical) head")
    head_mass: float = _ranged(1.5, HEAD_MASS, "mass of the head")
    link_mass: float = _ranged(0.03, LINK_MASS, "mass of one chain link")

    def __post_init__(self) -> None:
        _validate_fields(self)

    @property
    def length(self) -> float:
        """Grip to the head's far surface with the chain taut: what the weapon adds to the arm's reach."""
        return self.handle_length + self.chain_length + self.head_radius


@dataclass(frozen=True)
class Target:
    """The opponent as a vertical capsule standing on ``position`` (world, metres).

    ``position`` is the capsule's base on the ground (where an animator puts an empty); its centre is
    ``half_height`` above it, as an Unreal capsule's location is its centre (formula 3.2 measures from there).
    """

    position: tuple[float, float, float] = _spec((0.0, -1.5, 0.0), "m", None, None, "capsule base, world space")
    half_height: float = _spec(0.9, "m", 0.2, 3.0, "half the capsule's height: the h of formula 3.2")
    radius: float = _spec(0.3, "m", 0.05, 2.0, "capsule radius: the body's horizontal extent")
    facing: tuple[float, float, float] | None = _spec(
        None, "-", None, None, "the way the target faces (world unit vector); None if unknown", optional=True
    )

    def __post_init__(self) -> None:
        pos = np.asarray(self.position, dtype=float) if _is_vector(self.position) else None
        if pos is None or pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"Target.position must be 3 finite numbers (world metres); got {self.position!r}")
        object.__setattr__(self, "position", tuple(float(v) for v in pos))
        if self.facing is not None:
            f = np.asarray(self.facing, dtype=float) if _is_vector(self.facing) else None
            if f is None or f.shape != (3,) or not np.all(np.isfinite(f)) or np.linalg.norm(f) < 1e-9:
                raise ValueError(f"Target.facing must be None or a non-zero finite 3-vector; got {self.facing!r}")
            object.__setattr__(self, "facing", tuple(float(v) for v in f / np.linalg.norm(f)))
        _validate_fields(self)


def _is_vector(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


@dataclass(frozen=True)
class StrikeParams:
    """Everything that shapes one strike; defaults give a right-handed side swing at chest height."""

    strike_type: str = _spec(
        "side_swing",
        "choice",
        None,
        None,
        "side_swing: horizontal arc; overhead: over the shoulder",
        choices=STRIKE_TYPES,
    )
    strike_side: str = _spec("r", "choice", None, None, "hand that holds the flail (r or l)", choices=STRIKE_SIDES)
    fps: float = _ranged(30.0, FPS, "frames per second of the baked keys")
    windup_time: float = _spec(0.45, "s", 0.1, 3.0, "wind-up: the hand goes from the stance to A1")
    strike_time: float = _spec(0.3, "s", 0.08, 2.0, "strike: A1 through C to the impact at B")
    follow_time: float = _spec(0.25, "s", 0.05, 2.0, "follow-through: the arm keeps going past B")
    recovery_time: float = _spec(0.6, "s", 0.1, 5.0, "recovery: back to the stance (flowchart step 8)")
    total_time: float | None = _spec(
        None, "s", 0.4, 12.0, "if set, the four phase times are shares of this total", optional=True
    )
    swing_angle: float | None = _spec(
        None,
        "deg",
        -75.0,
        75.0,
        "alpha of formula 3.3: C sits s*tan(alpha)/2 off AB (None: per blow type)",
        optional=True,
    )
    windup_deviation: float = _spec(0.45, "m", 0.0, 1.5, "i of formula 3.1: the hand's wind-up deviation")
    windup_scale: float = _spec(1.0, "-", 0.0, 2.0, "r of formula 3.1: the size coefficient of the deviation")
    quality: float = _spec(1.0, "-", 0.0, 1.0, "q of formula 3.1: quality of execution")
    height_coef: float | None = _spec(
        None,
        "-",
        -2.0,
        2.0,
        "k of formula 3.2: aim h*k/2 above the capsule centre (None: per blow type)",
        optional=True,
    )
    elbow_pole_offset: float = _spec(0.0, "deg", -90.0, 90.0, "turns the elbow about the shoulder-hand line")
    wrist_cone: float = _spec(50.0, "deg", 0.0, 90.0, "how far the hand may bend off the forearm")
    twist_limit: float = _spec(70.0, "deg", 0.0, 120.0, "largest turn of the chest against the feet")
    windup_twist: float = _spec(25.0, "deg", 0.0, 60.0, "counter-twist of the torso away from the blow in the wind-up")
    drive_twist: float = _spec(15.0, "deg", 0.0, 45.0, "extra torso turn past the target direction at impact")
    twist_shares: tuple[float, float, float, float] = _spec(
        (0.6, 0.4, 0.3, 0.2), "-", 0.0, 1.0, "formula 3.5 weights of pelvis, spine_01..03 (normalised)"
    )
    front_min_angle: float = _spec(-20.0, "deg", -179.0, 0.0, "front zone lower bound (section 3.4)")
    front_max_angle: float = _spec(30.0, "deg", 0.0, 179.0, "front zone upper bound; left zone starts above it")
    left_max_angle: float = _spec(90.0, "deg", 0.0, 180.0, "left zone upper bound; behind above it")
    right_min_angle: float = _spec(-80.0, "deg", -180.0, 0.0, "right zone lower bound; behind below it")
    strike_radius: float | None = _spec(
        None, "m", 0.2, 10.0, "striking distance to the target's surface; None derives it", optional=True
    )
    too_close_radius: float | None = _spec(
        None, "m", 0.0, 5.0, "closer than this the fighter steps back; None derives it", optional=True
    )
    lunge_radius: float | None = _spec(
        None, "m", 0.2, 15.0, "farthest distance one lunge covers; None derives it", optional=True
    )
    step_height: float = _spec(0.08, "m", 0.0, 0.5, "h of formula 3.7: how high a foot lifts in a step")
    step_speed: float = _spec(8.0, "rad/s", 1.0, 40.0, "V of formula 3.8: a step takes pi/V seconds")
    crouch: float = _spec(0.04, "-", 0.0, 0.3, "stance: the pelvis drops by this share of the leg length")
    return_to_stance: bool = _spec(True, "bool", None, None, "recover to the stance; False ends the clip there")

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field out of range, or an inconsistent pair of fields."""
        _validate_fields(self)
        if sum(self.twist_shares) <= 0.0:
            raise ValueError("StrikeParams.twist_shares must not all be 0; allowed range: each 0 to 1, sum > 0")
        if not (self.right_min_angle < self.front_min_angle <= 0.0 <= self.front_max_angle < self.left_max_angle):
            raise ValueError(
                "StrikeParams zone angles must be ordered right_min_angle < front_min_angle <= 0 <= "
                f"front_max_angle < left_max_angle; got {self.right_min_angle}, {self.front_min_angle}, "
                f"{self.front_max_angle}, {self.left_max_angle}"
            )
        if self.too_close_radius is not None and self.strike_radius is not None:
            if self.too_close_radius >= self.strike_radius:
                raise ValueError(
                    f"StrikeParams.too_close_radius = {self.too_close_radius} must be below strike_radius "
                    f"= {self.strike_radius}"
                )
        if self.lunge_radius is not None and self.strike_radius is not None:
            if self.lunge_radius < self.strike_radius:
                raise ValueError(
                    f"StrikeParams.lunge_radius = {self.lunge_radius} must be at least strike_radius "
                    f"= {self.strike_radius}"
                )

    @property
    def alpha(self) -> float:
        """Swing angle alpha of formula 3.3 in degrees (the blow type's default when unset)."""
        if self.swing_angle is not None:
            return float(self.swing_angle)
        return TYPE_DEFAULTS[self.strike_type]["swing_angle"]

    @property
    def k(self) -> float:
        """Height coefficient k of formula 3.2 (the blow type's default when unset)."""
        if self.height_coef is not None:
            return float(self.height_coef)
        return TYPE_DEFAULTS[self.strike_type]["height_coef"]

    @property
    def phase_times(self) -> tuple[float, float, float, float]:
        """Wind-up, strike, follow-through and recovery durations in seconds (recovery 0 without return)."""
        times = [self.windup_time, self.strike_time, self.follow_time, self.recovery_time]
        if not self.return_to_stance:
            times[3] = 0.0
        if self.total_time is not None:
            k = self.total_time / sum(times)
            times = [t * k for t in times]
        return (times[0], times[1], times[2], times[3])

    @property
    def normalized_shares(self) -> np.ndarray:
        """Formula 3.5 shares divided by their sum (0.6+0.4+0.3+0.2 = 1.5), so the chest turns by alpha."""
        w = np.asarray(self.twist_shares, dtype=float)
        return w / w.sum()
