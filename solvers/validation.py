"""One home for each allowed range, and the one check of a number against it.

A quantity that more than one module takes (the keys' frame rate, the flail's sizes and masses, the
ground's height) has its range here, so the solver, a batch file and the Blender panel refuse the same
values; a range only one class takes stays with its field (``solvers.params``) and is checked here too.
Bad input raises ``ValueError`` naming the parameter and its allowed range before anything is computed.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CHAIN_LENGTH",
    "FPS",
    "GROUND_Z",
    "HEAD_MASS",
    "HEAD_RADIUS",
    "LINK_COUNT",
    "LINK_MASS",
    "Range",
    "check_count",
    "check_number",
    "same_float32",
]


@dataclass(frozen=True)
class Range:
    """Closed bounds (either may be None: unbounded), a unit for the message, and whether only whole
    numbers are allowed."""

    lo: float | None
    hi: float | None
    unit: str = "-"
    integer: bool = False

    def text(self) -> str:
        """The range as the messages and the batch file's docs say it: ``23.976 to 240.0 1/s``."""
        u = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.lo is not None and self.hi is not None:
            return f"{self.lo} to {self.hi}{u}"
        if self.lo is not None:
            return f">= {self.lo}{u}"
        if self.hi is not None:
            return f"<= {self.hi}{u}"
        return "any finite value"


# From 23.976, just under 24000/1001 (Blender's 23.98 preset: 24 / 1.001), so that the NTSC film rate is accepted.
FPS = Range(23.976, 240.0, "1/s")
LINK_COUNT = Range(2, 64, integer=True)
CHAIN_LENGTH = Range(0.05, 3.0, "m")  # the handle's tip to the head's centre
HEAD_RADIUS = Range(0.01, 0.3, "m")
HEAD_MASS = Range(0.1, 10.0, "kg")
LINK_MASS = Range(0.001, 1.0, "kg")  # one link
GROUND_Z = Range(-1e5, 1e5, "m")  # the ground's height in the solve frame or the world


def same_float32(a: float, b: float) -> bool:
    """True when ``a`` and ``b`` round to the same float32: all a Blender float property keeps, so a bound
    typed into (or dragged to in) the panel is the bound to within that rounding."""
    with np.errstate(over="ignore", invalid="ignore"):
        fa, fb = np.float32(a), np.float32(b)
    return bool(np.isfinite(fa) and np.isfinite(fb) and fa == fb)  # a value float32 cannot hold matches none


def check_number(label: str, value: object, allowed: Range) -> float:
    """``value`` as a float, or ValueError naming ``label`` and the range. A value beyond a bound by no
    more than float32 rounding is the bound (what Blender stores for it)."""
    text = allowed.text()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{label} must be a number; allowed range: {text}; got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{label} must be finite; allowed range: {text}; got {value!r}")
    if allowed.integer and v != round(v):
        raise ValueError(f"{label} must be a whole number; allowed range: {text}; got {value!r}")
    lo, hi = allowed.lo, allowed.hi
    if lo is not None and v < lo and same_float32(v, lo):
        v = float(lo)
    if hi is not None and v > hi and same_float32(v, hi):
        v = float(hi)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{label} = {value!r} is out of range; allowed range: {text}")
    return v


def check_count(label: str, value: object, allowed: Range) -> int:
    """``value`` as an int (anything with ``__index__`` but a bool: never a float), or ValueError naming
    ``label`` and the range."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{label} must be an integer; allowed range: {allowed.text()}; got {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise ValueError(f"{label} must be an integer; allowed range: {allowed.text()}; got {value!r}") from None
    check_number(label, v, allowed)
    return v
