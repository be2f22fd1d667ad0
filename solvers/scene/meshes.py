"""Simple mesh geometry (vertices and quad faces) for the built-in fighter, its flail and the target.

Kept here, free of Blender, so the Blender side only hands the arrays to ``Mesh.from_pydata``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rig import normalized


@dataclass(frozen=True)
class MeshData:
    vertices: np.ndarray  # (V, 3)
    faces: list[tuple[int, ...]]

    def merged(self, other: MeshData) -> MeshData:
        offset = len(self.vertices)
        return MeshData(
            np.vstack([self.vertices, other.vertices]),
            self.faces + [tuple(i + offset for i in f) for f in other.faces],
        )


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An orthonormal frame (u, v, w) with w along ``axis``; u, v chosen deterministically."""
    w = normalized(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = normalized(np.cross(helper, w))
    v = np.cross(w, u)
    return u, v, w


def _grid_faces(rings: int, segments: int, offset: int = 0) -> list[tuple[int, ...]]:
    faces = []
    for r in range(rings - 1):
        for s in range(segments):
            a = offset + r * segments + s
            b = offset + r * segments + (s + 1) % segments
            faces.append((a, b, b + segments, a + segments))
    return faces


def capsule(a: np.ndarray, b: np.ndarray, radius: float, segments: int = 12, cap_rings: int = 4) -> MeshData:
    """A closed capsule around segment a→b: a cylinder with hemispherical ends."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    u, v, w = _frame(b - a)
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    circle = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
    rings = []
    # Bottom cap from the pole outwards, then the top cap from the equator to the pole.
    for k in range(1, cap_rings + 1):
        phi = np.pi / 2 * (1 - k / cap_rings)
        rings.append(a - w * radius * np.sin(phi) + circle * radius * np.cos(phi))
    for k in range(cap_rings):
        phi = np.pi / 2 * k / cap_rings
        rings.append(b + w * radius * np.sin(phi) + circle * radius * np.cos(phi))
    verts = np.vstack(rings + [(a - w * radius)[None], (b + w * radius)[None]])
    ring_count = len(rings)
    faces = _grid_faces(ring_count, segments)
    bottom, top = len(verts) - 2, len(verts) - 1
    last = (ring_count - 1) * segments
    for s in range(segments):
        faces.append((bottom, (s + 1) % segments, s))
        faces.append((top, last + s, last + (s + 1) % segments))
    return MeshData(verts, faces)


def sphere(center: np.ndarray, radius: float, segments: int = 16, rings: int = 8) -> MeshData:
    """A UV sphere: a capsule of zero length."""
    c = np.asarray(center, float)
    return capsule(c - [0, 0, 1e-6], c + [0, 0, 1e-6], radius, segments, rings)


def torus(
    center: np.ndarray,
    axis: np.ndarray,
    long_axis: np.ndarray,
    length: float,
    width: float,
    thickness: float,
    segments: int = 16,
    tube: int = 6,
) -> MeshData:
    """An oval chain link: a torus stretched to ``length`` along ``long_axis``, its hole facing ``axis``."""
    c = np.asarray(center, float)
    n = normalized(axis)
    along = normalized(np.asarray(long_axis, float) - np.dot(long_axis, n) * n)
    side = np.cross(n, along)
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    p = np.linspace(0.0, 2.0 * np.pi, tube, endpoint=False)
    half_l = max(length - thickness, thickness) / 2
    half_w = max(width - thickness, thickness) / 2
    centre_line = np.cos(t)[:, None] * half_l * along + np.sin(t)[:, None] * half_w * side
    outward = normalized(np.cos(t)[:, None] * half_w * along + np.sin(t)[:, None] * half_l * side)
    r = thickness / 2
    verts = (
        c
        + centre_line[:, None, :]
        + r * (np.cos(p)[None, :, None] * outward[:, None, :] + np.sin(p)[None, :, None] * n)
    ).reshape(-1, 3)
    faces = []
    for i in range(segments):
        for j in range(tube):
            a = i * tube + j
            b = i * tube + (j + 1) % tube
            c2 = ((i + 1) % segments) * tube + (j + 1) % tube
            d = ((i + 1) % segments) * tube + j
            faces.append((a, b, c2, d))
    return MeshData(verts, faces)


def cylinder(a: np.ndarray, b: np.ndarray, radius: float, segments: int = 12) -> MeshData:
    """A closed cylinder from a to b (the flail's handle)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    u, v, w = _frame(b - a)
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    circle = (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v) * radius
    verts = np.vstack([a + circle, b + circle])
    faces = _grid_faces(2, segments)
    faces.append(tuple(range(segments - 1, -1, -1)))
    faces.append(tuple(range(segments, 2 * segments)))
    return MeshData(verts, faces)


def spiked_ball(center: np.ndarray, radius: float, spikes: int = 12) -> MeshData:
    """The flail's head: a sphere with short conical spikes spread evenly (Fibonacci lattice)."""
    c = np.asarray(center, float)
    mesh = sphere(c, radius)
    k = np.arange(spikes) + 0.5
    polar = np.arccos(1 - 2 * k / spikes)
    azimuth = np.pi * (1 + 5**0.5) * k
    dirs = np.stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=1)
    for d in dirs:
        u, v, _ = _frame(d)
        base_r = radius * 0.25
        ring = [
            c + d * radius * 0.9 + base_r * (np.cos(a) * u + np.sin(a) * v)
            for a in np.linspace(0, 2 * np.pi, 4, endpoint=False)
        ]
        tip = c + d * radius * 1.5
        verts = np.vstack([np.array(ring), tip[None]])
        faces = [(i, (i + 1) % 4, 4) for i in range(4)]
        mesh = mesh.merged(MeshData(verts, faces))
    return mesh


@dataclass(frozen=True)
class FlailLayout:
    """Where the flail's parts sit when it hangs at rest from the socket (world or armature space)."""

    handle_base: np.ndarray  # (3,) the grip, at the socket
    handle_tip: np.ndarray  # (3,) where the chain is fixed
    link_centres: np.ndarray  # (N, 3)
    link_rotations: np.ndarray  # (N, 3, 3) columns: local X, Y (along the link, downwards), Z
    head_centre: np.ndarray  # (3,)


def flail_rest_layout(
    socket_position: np.ndarray,
    socket_rotation: np.ndarray,
    handle_length: float,
    chain_length: float,
    link_count: int,
) -> FlailLayout:
    """The handle along the socket's +Y; the chain hanging straight down from its tip; the head's
    centre ``chain_length`` below the tip (the chain solver's convention). Links alternate their hole
    axis by 90° about the chain so that neighbours interlock."""
    base = np.asarray(socket_position, float)
    rot = np.asarray(socket_rotation, float)
    tip = base + rot[:, 1] * handle_length
    down = np.array([0.0, 0.0, -1.0])
    seg = chain_length / link_count
    centres = tip + down * (np.arange(link_count)[:, None] + 0.5) * seg
    horizontal = normalized(rot[:, 1] - np.dot(rot[:, 1], down) * down, fallback=np.array([0.0, -1.0, 0.0]))
    rotations = []
    for i in range(link_count):
        x = horizontal if i % 2 == 0 else np.cross(down, horizontal)
        rotations.append(np.stack([x, down, np.cross(x, down)], axis=1))
    return FlailLayout(base, tip, centres, np.array(rotations), tip + down * chain_length)


def ground_square(size: float) -> MeshData:
    """A ``size`` m wide square of ground at z = 0, centred on the origin, facing up."""
    h = size / 2
    return MeshData(np.array([(-h, -h, 0.0), (h, -h, 0.0), (h, h, 0.0), (-h, h, 0.0)]), [(0, 1, 2, 3)])


GRIP_RADIUS = 0.015  # m: the handle's
GRIP_BEHIND = 0.03  # m: how far the handle's mesh reaches behind the grip (its origin)


def flail_meshes(handle_length: float, chain_length: float, link_count: int, head_radius: float) -> dict[str, MeshData]:
    """The flail's meshes by role, each in its own object's frame: the handle along +Y from behind the grip,
    one link (a ring along Y, as long as its share of the chain, so neighbours interlock) and the head."""
    segment = chain_length / link_count
    return {
        "handle": cylinder([0, -GRIP_BEHIND, 0], [0, handle_length, 0], GRIP_RADIUS),
        "link": torus([0, 0, 0], [1, 0, 0], [0, 1, 0], segment * 1.45, segment * 0.9, segment * 0.22),
        "head": spiked_ball([0, 0, 0], head_radius),
    }
