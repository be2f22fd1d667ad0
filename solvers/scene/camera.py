"""An automatic camera that frames a set of points (fighter, flail sweep, target) for previews."""

from __future__ import annotations

import numpy as np

from ..geometry import UP
from ..rig import normalized


def frame_points(
    points: np.ndarray,
    view_direction: np.ndarray,
    fov_x: float,
    aspect: float,
    margin: float = 1.1,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and rotation (3×3, columns = camera X, Y, Z; the camera looks along −Z, as
    Blender's does) so that every point is in view. ``fov_x`` is the horizontal field of view
    (radians), ``aspect`` = width / height."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise ValueError("points must be a non-empty set of finite positions")
    if not (0.05 < fov_x < np.pi - 0.05):
        raise ValueError(f"fov_x must be within 0.05 to {np.pi - 0.05:.2f} radians; got {fov_x}")
    forward = normalized(np.asarray(view_direction, float))
    right = normalized(np.cross(forward, UP), fallback=np.array([1.0, 0.0, 0.0]))
    up = np.cross(right, forward)
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    rel = pts - centre
    x = rel @ right
    y = rel @ up
    depth = rel @ forward
    tan_x = np.tan(fov_x / 2)
    tan_y = tan_x / aspect
    # Each point needs the camera at least this far behind the centre (along −forward).
    need = np.maximum(np.abs(x) * margin / tan_x, np.abs(y) * margin / tan_y) - depth
    distance = max(float(need.max()), 0.5)
    position = centre - forward * distance
    rotation = np.stack([right, up, -forward], axis=1)
    return position, rotation
