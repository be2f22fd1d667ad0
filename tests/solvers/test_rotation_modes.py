"""Bone rotations in a bone's own mode: the same rotation, continuous keys, clear messages."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.rotation_modes import EULER_ORDERS, ROTATION_MODES, channel_count, identity_values, quats_in_mode


def _as_rotation(values: np.ndarray, mode: str) -> Rotation:
    """Back from a mode's channel values to a rotation, by the definition of each mode."""
    flat = values.reshape(-1, values.shape[-1])
    if mode == "QUATERNION":
        return Rotation.from_quat(flat[:, [1, 2, 3, 0]])
    if mode == "AXIS_ANGLE":
        return Rotation.from_rotvec(flat[:, 1:] * flat[:, :1])
    in_order = flat[:, ["XYZ".index(axis) for axis in mode]]
    return Rotation.from_euler(mode.lower(), in_order)


def _wxyz(rotation: Rotation) -> np.ndarray:
    return rotation.as_quat()[..., [3, 0, 1, 2]]


def _turning_quats(seed: int, frames: int, bones: int, step_deg: float) -> np.ndarray:
    """(F, B, 4) rotations that turn by at most ``step_deg`` per frame about random axes, from random starts."""
    rng = np.random.default_rng(seed)
    start = Rotation.random(bones, random_state=seed)
    steps = Rotation.from_rotvec(rng.normal(size=(frames, bones, 3)).reshape(-1, 3))
    steps = Rotation.from_rotvec(
        steps.as_rotvec()
        / np.maximum(np.linalg.norm(steps.as_rotvec(), axis=1, keepdims=True), 1e-9)
        * np.radians(step_deg)
    )
    steps_fb = steps.as_quat().reshape(frames, bones, 4)
    current = start
    out = np.empty((frames, bones, 4))
    for f in range(frames):
        current = Rotation.from_quat(steps_fb[f]) * current
        quat = current.as_quat()
        quat[rng.random(bones) < 0.5] *= -1  # either sign, as a solver may give
        out[f] = quat[:, [3, 0, 1, 2]]
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), mode=st.sampled_from(ROTATION_MODES))
def test_every_mode_holds_the_same_rotation(seed: int, mode: str) -> None:
    quats = _turning_quats(seed, frames=12, bones=3, step_deg=20.0)
    values = quats_in_mode(quats, mode)
    assert values.shape == (12, 3, channel_count(mode))
    back = _as_rotation(values, mode)
    difference = (back.inv() * Rotation.from_quat(quats.reshape(-1, 4)[:, [1, 2, 3, 0]])).magnitude()
    assert np.degrees(difference).max() < 1e-6


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), order=st.sampled_from(EULER_ORDERS))
def test_euler_keys_move_little_when_the_bone_turns_little(seed: int, order: str) -> None:
    """Away from gimbal lock a small turn is a small change of every angle: no 2π jumps, no flipped triple."""
    quats = _turning_quats(seed, frames=30, bones=4, step_deg=3.0)
    angles = quats_in_mode(quats, order)
    middle = Rotation.from_quat(quats.reshape(-1, 4)[:, [1, 2, 3, 0]]).as_euler(order.lower())[:, 1]
    far_from_lock = (np.abs(np.abs(middle) - np.pi / 2) > np.radians(20)).reshape(30, 4)
    steady = far_from_lock[1:] & far_from_lock[:-1]
    jumps = np.abs(np.diff(angles, axis=0)).max(axis=-1)
    assert np.degrees(jumps[steady]).max(initial=0.0) < 15.0


def test_a_quaternion_bone_gets_one_hemisphere_and_axis_angle_no_jump() -> None:
    quats = _turning_quats(3, frames=40, bones=2, step_deg=10.0)
    q = quats_in_mode(quats, "QUATERNION")
    assert (np.sum(q[1:] * q[:-1], axis=-1) >= 0).all()
    angle = quats_in_mode(quats, "AXIS_ANGLE")[..., 0]
    assert np.degrees(np.abs(np.diff(angle, axis=0))).max() < 10.0 + 1e-6


def test_rest_values_are_the_identity_in_every_mode() -> None:
    for mode in ROTATION_MODES:
        rest = np.array(identity_values(mode))
        assert _as_rotation(rest[None], mode).magnitude()[0] == pytest.approx(0.0)
        assert np.allclose(quats_in_mode(np.array([[1.0, 0.0, 0.0, 0.0]]), mode)[0], rest)


def test_an_unknown_mode_is_named_with_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match="'QUAT'.*XYZ"):
        quats_in_mode(np.array([[1.0, 0, 0, 0]]), "QUAT")
