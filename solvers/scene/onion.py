"""Onion-skin stills and preview-image helpers in plain numpy: which frames to ghost, how strongly,
compositing the ghosts over a background plate, and image statistics for checking renders.

Images are float arrays (H, W, C) in [0, 1], display-referred (as read back from 8-bit PNGs); layers
carry straight (unpremultiplied) alpha, as Blender writes RGBA PNGs.
"""

from __future__ import annotations

import math

import numpy as np

MIN_ALPHA = 0.25  # the faintest ghost still reads against the ground in an 8-bit image


def onion_frames(first: int, last: int, key: int, count: int) -> list[int]:
    """``count`` frames spread evenly over [first, last], always holding ``key`` (the impact), sorted
    and distinct; fewer when the range is shorter than ``count``."""
    if last < first:
        raise ValueError(f"last ({last}) must not be before first ({first})")
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    key = min(max(key, first), last)
    if count == 1:
        return [key]
    spread = {int(round(f)) for f in np.linspace(first, last, count)}
    nearest = min(spread, key=lambda f: (abs(f - key), f))
    spread.discard(nearest)
    spread.add(key)
    return sorted(spread)


def ghost_alphas(frames: list[int], key: int, min_alpha: float = MIN_ALPHA) -> np.ndarray:
    """Opacity per frame: 1 at ``key``, fading linearly with the distance in time to ``min_alpha`` for
    the farthest frame, so the blow itself reads first and its path as a trail."""
    if not 0.0 <= min_alpha <= 1.0:
        raise ValueError(f"min_alpha must be within 0 to 1, got {min_alpha}")
    distance = np.abs(np.asarray(frames, dtype=float) - key)
    far = distance.max() if len(distance) else 0.0
    if far == 0.0:
        return np.ones(len(distance))
    return 1.0 - (1.0 - min_alpha) * distance / far


def composite(background: np.ndarray, layers: list[np.ndarray], alphas: np.ndarray) -> np.ndarray:
    """Lay the RGBA ``layers`` over the RGB ``background`` (the "over" operator, each layer's alpha
    scaled by its ghost opacity), faintest first so the strongest pose ends on top."""
    out = np.array(background[..., :3], dtype=float)
    if len(layers) != len(alphas):
        raise ValueError(f"{len(layers)} layers but {len(alphas)} alphas")
    for index in np.argsort(np.asarray(alphas, dtype=float), kind="stable"):
        layer = np.asarray(layers[index], dtype=float)
        if layer.shape[:2] != out.shape[:2] or layer.shape[2] != 4:
            raise ValueError(f"layer {index} has shape {layer.shape}; expected {out.shape[:2] + (4,)}")
        a = layer[..., 3:4] * float(alphas[index])
        out = out * (1.0 - a) + layer[..., :3] * a
    return np.clip(out, 0.0, 1.0)


def image_from_pixels(pixels: np.ndarray, width: int, height: int, channels: int = 4) -> np.ndarray:
    """Blender's flat pixel buffer (rows bottom-up) as a top-down (H, W, C) image."""
    return np.asarray(pixels, dtype=float).reshape(height, width, channels)[::-1]


def pixels_from_image(image: np.ndarray) -> np.ndarray:
    """A top-down (H, W, C) image as Blender's flat pixel buffer (rows bottom-up), float32."""
    return np.ascontiguousarray(np.asarray(image, dtype=np.float32)[::-1]).ravel()


def ground_square(points: np.ndarray, margin: float = 1.5, minimum: float = 4.0) -> tuple[np.ndarray, float]:
    """Centre (x, y) and side of a ground square under ``points`` with ``margin`` m to spare each side."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts) or not np.all(np.isfinite(pts)):
        raise ValueError("points must be a non-empty set of finite positions")
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    return (lo + hi) / 2, float(max((hi - lo).max() + 2 * margin, minimum))


def view_direction(
    fighter: np.ndarray, target: np.ndarray, azimuth_deg: float = -70.0, elevation_deg: float = 40.0
) -> np.ndarray:
    """The preview camera's viewing direction (unit, world). Turned ``azimuth_deg`` about +Z from looking
    back along the target-to-fighter line, and looking down ``elevation_deg``: the camera stands in front
    of the fighter and off to the side of that line, above it, so fighter, target and the sweep between
    them spread across the image instead of hiding behind each other, and a horizontal swing shows its arc."""
    line = np.asarray(target, dtype=float)[:2] - np.asarray(fighter, dtype=float)[:2]
    length = float(np.hypot(*line))
    back = -line / length if length > 1e-9 else np.array([0.0, 1.0])
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    c, s = math.cos(a), math.sin(a)
    horizontal = np.array([c * back[0] - s * back[1], s * back[0] + c * back[1]])
    return np.array([horizontal[0] * math.cos(e), horizontal[1] * math.cos(e), -math.sin(e)])
