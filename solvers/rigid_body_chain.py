"""When the Blender rigid-body chain (``flail_addon/rigid_chain.py``) has stretched too far to keep quietly.

Bullet's point joints are soft: in a blow the 1.5 kg head pulls its 30 g links apart, more the fewer
substeps the chain is built with (docs/design.md, "The rigid-body chain's quality: why LOW comes apart").
A joint's gap is how far apart the two bodies' ends are at it; Bake Rigid-Body Chain warns, "build it at a
higher quality", when the largest gap of the bake passes a share of one link's length.
"""

from __future__ import annotations

# A quarter of a link (1 cm on the default flail's 4 cm links): a chosen line, not a measured one. It
# lets through what the rigid-body test's gentle swing opens at MEDIUM (4 mm, a tenth of a link) and
# warns at what it opens at LOW (3.5 cm, nearly a whole link), where the gaps show.
STRETCH_WARNING_SHARE = 0.25


def chain_stretched(max_gap: float, link_length: float) -> bool:
    """Whether joints that opened up to ``max_gap`` on links ``link_length`` long (both in metres) are a
    stretch to warn of; never when the link length is unknown (0)."""
    return bool(link_length) and max_gap > STRETCH_WARNING_SHARE * link_length
