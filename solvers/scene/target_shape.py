"""The target's capsule when the scene does not say it: the built-in target's size, or the object's own.

The bake strikes at a capsule standing on the target's origin. The built-in target and a batch's targets
carry their radius and half height; any other object is taken to be as big as its bounding box.
"""

from __future__ import annotations

from collections.abc import Sequence

from .meshes import MeshData, capsule

HALF_HEIGHT = 0.9  # m: the built-in target's, a standing person's half height
RADIUS = 0.3  # m


def target_size(
    half_height: float | None, radius: float | None, dimensions: Sequence[float] | None = None
) -> tuple[float, float]:
    """(half height, radius): those given, the rest from a mesh's ``dimensions`` (x, y, z; None for an
    object without a size, such as an empty), else the built-in target's."""
    if half_height is not None and radius is not None:
        return half_height, radius
    if dimensions is not None and max(dimensions) > 0:
        half_height = half_height or dimensions[2] / 2
        radius = radius or max(dimensions[0], dimensions[1]) / 2
    else:
        half_height = half_height or HALF_HEIGHT
        radius = radius or RADIUS
    return half_height, radius


def target_mesh(radius: float, half_height: float) -> MeshData:
    """The capsule drawn for a target: standing on its origin, ``2 * half_height`` tall (a ball when that
    is less than its width)."""
    top = max(2 * half_height - radius, radius)
    return capsule([0.0, 0.0, radius], [0.0, 0.0, top], radius, segments=16)
