"""What the live preview draws of a planned strike: paths split at the current frame, the impact, a label.

Plain arrays, so the drawing code in ``flail_addon.live_preview`` only hands them to the GPU, and a
test can check them without a display (the ``gpu`` module cannot draw in background mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..strike import Strike, impact_index


@dataclass(frozen=True)
class PlanView:
    """A strike as lines and points, world space; a path "before" holds the frames up to the current one
    (inclusive) and "after" the rest from it, so the two meet at the current frame."""

    hand_before: np.ndarray  # (K, 3)
    hand_after: np.ndarray  # (M, 3)
    head_before: np.ndarray  # (K, 3); empty without a chain
    head_after: np.ndarray  # (M, 3)
    impact: np.ndarray  # (3,) where the head (else the hand) is at the impact
    label: str  # the decision and the zone, as the panel names them


def plan_view(strike: Strike, frame: int) -> PlanView:
    """The preview of ``strike`` at ``frame`` frames after its first (clamped to the clip)."""
    hand = np.asarray(strike.hand_path, dtype=float)
    head = np.asarray(strike.chain.positions[:, -1], dtype=float) if strike.chain is not None else hand[:0]
    cut = int(np.clip(frame, 0, len(hand) - 1))
    index = impact_index(strike)
    impact = head[index] if len(head) else hand[index]
    label = f"{strike.plan.decision.replace('_', ' ')}, zone {strike.plan.zone}"
    return PlanView(
        hand_before=hand[: cut + 1],
        hand_after=hand[cut:],
        head_before=head[: cut + 1],
        head_after=head[cut:],
        impact=impact,
        label=label,
    )
