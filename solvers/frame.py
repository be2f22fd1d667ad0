"""The solve frame: metres, world +Z up, origin at the armature origin, the rig's rest forward along −Y.

Every planning step works here, so a rotated, scaled (0.01 from an Unreal FBX) or Y-up armature solves
exactly like the built-in fighter. The rest forward comes from the rest pose itself (heel→toe of the
feet, cross-checked against the hips' left→right), never from bone names.

Local rotation keys are bone-local and therefore the same in every frame; only location keys change,
by the scale: a solve-frame basis location (metres) divided by the scale is the armature-unit key.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import FORWARD, SIDES, UP, rot_z
from .rig import Pose, Rig, normalized

MIN_SCALE, MAX_SCALE = 1e-4, 1e4  # metres per armature unit
MAX_FORWARD_DISAGREEMENT = 60.0  # degrees between the feet's forward and the hips' forward
MAX_UPRIGHT_TILT = 45.0  # degrees the feet→head line may lean off world up


def decompose_world_matrix(world_matrix: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Split an object matrix into (rotation, uniform scale, translation); reject anything else.

    Non-uniform scale, shear, mirroring or a projective row would make bone lengths direction-dependent,
    which no rotation key can express, so they are errors rather than approximations.
    """
    m = np.asarray(world_matrix, dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"world_matrix must have shape (4, 4); got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("world_matrix must be finite (no NaN or inf)")
    if np.max(np.abs(m[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-9:
        raise ValueError("world_matrix must be affine: its last row must be (0, 0, 0, 1)")
    linear = m[:3, :3]
    sv = np.linalg.svd(linear, compute_uv=False)
    scale = float(sv.mean())
    if not MIN_SCALE <= scale <= MAX_SCALE:
        raise ValueError(f"world_matrix scale = {scale:g}; allowed range: {MIN_SCALE:g} to {MAX_SCALE:g}")
    if sv.max() - sv.min() > 1e-6 * scale:
        raise ValueError(
            f"world_matrix must have a uniform scale; got scale factors {np.round(sv, 6).tolist()} "
            "(apply the scale in Blender: Object > Apply > Scale)"
        )
    rotation = linear / scale
    if np.linalg.det(rotation) < 0:
        raise ValueError("world_matrix must not mirror (negative determinant); allowed: rotation and uniform scale")
    u, _, vt = np.linalg.svd(rotation)
    return u @ vt, scale, m[:3, 3].copy()


def rest_forward(heads: np.ndarray, tails: np.ndarray, rig: Rig) -> np.ndarray:
    """Horizontal rest forward (unit, world) of a rig posed in world axes by ``heads``/``tails``.

    The feet say it best (ankle → toe tip); the hips' left→right line gives a second opinion
    (forward = (left − right) × up) that catches a rig whose feet are mis-mapped.
    """
    idx = rig.index
    toe = np.zeros(3)
    for side in SIDES:
        toe += normalized((tails[idx(f"ball_{side}")] - heads[idx(f"foot_{side}")]) * [1.0, 1.0, 0.0])
    lr = (heads[idx("thigh_l")] - heads[idx("thigh_r")]) * [1.0, 1.0, 0.0]
    if np.linalg.norm(lr) < 1e-9:
        raise ValueError("rig rest pose: thigh_l and thigh_r heads coincide, so left/right is undefined")
    from_hips = normalized(np.cross(lr, UP))
    if np.linalg.norm(toe) < 1e-6:
        return from_hips
    from_feet = normalized(toe)
    angle = np.degrees(np.arccos(np.clip(from_feet @ from_hips, -1.0, 1.0)))
    if angle > MAX_FORWARD_DISAGREEMENT:
        raise ValueError(
            f"rig rest pose: the feet point {angle:.0f} deg away from the hips' forward; allowed range: "
            f"up to {MAX_FORWARD_DISAGREEMENT:.0f} deg (are the l/r roles swapped?)"
        )
    return normalized(from_feet + from_hips)


def _check_upright(heads: np.ndarray, rig: Rig) -> None:
    feet = 0.5 * (heads[rig.index("foot_l")] + heads[rig.index("foot_r")])
    rise = heads[rig.index("head")] - feet
    tilt = np.degrees(np.arccos(np.clip(normalized(rise) @ UP, -1.0, 1.0)))
    if tilt > MAX_UPRIGHT_TILT:
        raise ValueError(
            f"world_matrix: the rig stands {tilt:.0f} deg off world up; allowed range: up to {MAX_UPRIGHT_TILT:.0f} "
            "deg (a Y-up export needs its armature object rotated 90 deg about X)"
        )


def transform_rig(rig: Rig, rotation: np.ndarray, scale: float, translation: np.ndarray) -> Rig:
    """The rig with its rest pose moved by ``x -> scale * rotation @ x + translation`` (rotation proper)."""
    return Rig(
        names=rig.names,
        parents=rig.parents,
        heads=scale * rig.heads @ rotation.T + translation,
        tails=scale * rig.tails @ rotation.T + translation,
        rest_rotations=np.einsum("ij,bjk->bik", rotation, rig.rest_rotations),
        roles=rig.roles,
    )


@dataclass(frozen=True)
class SolveFrame:
    """Maps between world space, the armature's own space and the solve frame.

    ``solve = rotation @ (world − origin)``; ``armature → solve`` is ``scale * armature_rotation @ x``.
    """

    world_matrix: np.ndarray  # (4, 4) the armature object's matrix_world
    scale: float  # metres per armature unit
    yaw: float  # radians about world Z taking the world rest forward to −Y
    origin: np.ndarray  # (3,) world position of the armature origin
    rotation: np.ndarray  # (3, 3) world → solve (a turn about Z)
    armature_rotation: np.ndarray  # (3, 3) armature axes → solve axes
    rig: Rig  # the rest pose in the solve frame, metres
    armature_rig: Rig  # the rest pose as given, armature units

    @classmethod
    def from_armature(cls, world_matrix: np.ndarray, rig: Rig) -> SolveFrame:
        """Build the frame from the armature object's world matrix and its rest pose (armature space)."""
        rot, scale, origin = decompose_world_matrix(world_matrix)
        heads_w = scale * rig.heads @ rot.T
        tails_w = scale * rig.tails @ rot.T
        _check_upright(heads_w, rig)
        fwd = rest_forward(heads_w, tails_w, rig)
        yaw = float(np.arctan2(FORWARD[1], FORWARD[0]) - np.arctan2(fwd[1], fwd[0]))
        yaw = float(np.arctan2(np.sin(yaw), np.cos(yaw)))
        rz = rot_z(yaw)
        arm_rot = rz @ rot
        solve_rig = transform_rig(rig, arm_rot, scale, np.zeros(3))
        return cls(
            world_matrix=np.asarray(world_matrix, dtype=float).copy(),
            scale=scale,
            yaw=yaw,
            origin=origin,
            rotation=rz,
            armature_rotation=arm_rot,
            rig=solve_rig,
            armature_rig=rig,
        )

    def to_solve(self, world_points: np.ndarray) -> np.ndarray:
        """World points (…, 3) → solve frame."""
        return (np.asarray(world_points, dtype=float) - self.origin) @ self.rotation.T

    def to_world(self, solve_points: np.ndarray) -> np.ndarray:
        """Solve-frame points (…, 3) → world."""
        return np.asarray(solve_points, dtype=float) @ self.rotation + self.origin

    def directions_to_solve(self, world_vectors: np.ndarray) -> np.ndarray:
        return np.asarray(world_vectors, dtype=float) @ self.rotation.T

    def directions_to_world(self, solve_vectors: np.ndarray) -> np.ndarray:
        return np.asarray(solve_vectors, dtype=float) @ self.rotation

    def rotations_to_world(self, solve_rotations: np.ndarray) -> np.ndarray:
        """Solve-frame orientations (…, 3, 3) → world orientations (unit axes, no scale)."""
        return np.einsum("ji,...jk->...ik", self.rotation, np.asarray(solve_rotations, dtype=float))

    def location_keys(self, solve_locations: np.ndarray) -> np.ndarray:
        """Basis locations from the solve-frame rig (metres) → the armature's keys (armature units)."""
        return np.asarray(solve_locations, dtype=float) / self.scale

    def solve_locations(self, location_keys: np.ndarray) -> np.ndarray:
        """Armature-unit location keys → basis locations for the solve-frame rig (metres)."""
        return np.asarray(location_keys, dtype=float) * self.scale

    def pose_to_world(self, pose: Pose) -> Pose:
        """A pose of :attr:`rig` (solve frame) as world-space heads, tails and orientations."""
        return Pose(
            rotations=self.rotations_to_world(pose.rotations),
            heads=self.to_world(pose.heads),
            tails=self.to_world(pose.tails),
        )

    def armature_pose_to_world(self, pose: Pose) -> Pose:
        """A pose of :attr:`armature_rig` (armature space) mapped by the world matrix."""
        m = self.world_matrix
        rot = self.rotation.T @ self.armature_rotation
        return Pose(
            rotations=np.einsum("ij,...jk->...ik", rot, pose.rotations),
            heads=pose.heads @ m[:3, :3].T + m[:3, 3],
            tails=pose.tails @ m[:3, :3].T + m[:3, 3],
        )
