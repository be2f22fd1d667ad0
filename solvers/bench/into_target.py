"""How hard the heads strike into their targets: the summary ``scripts/bench_aim.py`` and the quality grid print.

``Strike.speed_into_target`` is the head's speed along the target's inward normal at its first touch (None
where it never touches). It is not a metric of the report: the overheads still brush the target
(docs/design.md, "The head brushes the target"), so it is summed up here, by blow type too.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from statistics import median

from ..quality.report import IMPACT_SPEED_MIN

__all__ = ["into_target_summary", "into_target_text"]


def into_target_summary(speeds: Sequence[float | None], kinds: Sequence[str] | None = None) -> dict:
    """Counts and the median of ``speeds`` (one per struck blow; None: no touch), overall and per blow type
    in ``kinds`` (one per blow) where given."""
    touching = [v for v in speeds if v is not None]
    out = {
        "blows": len(speeds),
        "touching_the_target": len(touching),
        "speed_into_target_median": median(touching) if touching else None,
        "speed_into_target_at_least_min": sum(v >= IMPACT_SPEED_MIN for v in touching),
    }
    if kinds is not None:
        out["by_kind"] = {
            kind: into_target_summary([v for v, k in zip(speeds, kinds, strict=True) if k == kind])
            for kind in dict.fromkeys(kinds)
        }
    return out


def into_target_text(summary: dict) -> str:
    """One sentence for ``summary`` (:func:`into_target_summary`), with its blow types after a semicolon."""

    def part(s: dict) -> str:
        if s["speed_into_target_median"] is None:
            return f"none of {s['blows']} touches it"
        return (
            f"{s['touching_the_target']} of {s['blows']} touch it, at a median of {s['speed_into_target_median']:.1f} "
            f"m/s along its normal, {s['speed_into_target_at_least_min']} at {IMPACT_SPEED_MIN:g} m/s or more"
        )

    kinds: Iterable[tuple[str, dict]] = summary.get("by_kind", {}).items()
    return "; ".join([part(summary), *(f"{kind.replace('_', ' ')}s: {part(s)}" for kind, s in kinds)])
