"""Behaviour of the flail chain model (solvers.chain) and its quality metrics (solvers.quality.chain)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from solvers.chain import capsules as capsules_mod
from solvers.chain import simulate as simulate_mod
from solvers.chain.links import link_frames
from solvers.chain.simulate import simulate_chain
from solvers.chain.spec import Capsules, ChainMotion, ChainSpec
from solvers.quality.chain import (
    LENGTH_ERROR_MAX,
    chain_length_error,
    head_body_penetration,
    head_speed_profile,
)

FPS = 30.0
SPEC = ChainSpec(link_count=12)
GROUND_TOL = 1e-12  # m: "never below the ground" up to rounding


def circle(speed: float, frames: int = 90, radius: float = 0.5, z: float = 1.5, vertical: bool = False):
    """Anchor on a circle of ``radius`` at tangential ``speed`` m/s (horizontal, or in the XZ plane)."""
    t = np.arange(frames) / FPS
    ang = speed / radius * t
    c, s = radius * np.cos(ang), radius * np.sin(ang)
    if vertical:
        return np.stack([c, np.zeros_like(t), z + s], axis=-1)
    return np.stack([c, s, np.full_like(t, z)], axis=-1)


def back_and_forth(speed: float, frames: int = 90, amp: float = 0.4, z: float = 1.5):
    """Anchor moving along X, x = amp sin(w t), peak speed ``speed``."""
    t = np.arange(frames) / FPS
    return np.stack([amp * np.sin(speed / amp * t), np.zeros_like(t), np.full_like(t, z)], axis=-1)


def figure_eight(speed: float, frames: int = 90, size: float = 0.4, z: float = 1.5):
    """A lemniscate-like path (x = a sin wt, y = a/2 sin 2wt) with peak speed ``speed``."""
    t = np.arange(frames) / FPS
    w = speed / (size * math.sqrt(2.0))  # peak of |d/dt (a sin wt, a/2 sin 2wt)| is a w sqrt(2)
    return np.stack([size * np.sin(w * t), 0.5 * size * np.sin(2 * w * t), z + 0.1 * np.sin(w * t)], axis=-1)


def capsules_static(frames: int, a, b, radius, is_target=None) -> Capsules:
    a = np.broadcast_to(np.asarray(a, dtype=float), (frames, len(radius), 3))
    b = np.broadcast_to(np.asarray(b, dtype=float), (frames, len(radius), 3))
    return Capsules(a=a, b=b, radius=np.asarray(radius, dtype=float), is_target=is_target)


def assert_lengths_ok(positions: np.ndarray, spec: ChainSpec) -> None:
    err = chain_length_error(positions, spec)
    assert err["max_per_link"] < LENGTH_ERROR_MAX, err["max_per_link"]
    assert err["max_total"] < LENGTH_ERROR_MAX, err["max_total"]


def clearance_above_ground(positions: np.ndarray, spec: ChainSpec, ground_z: float = 0.0) -> np.ndarray:
    """Per particle and frame: height of the particle's lowest point above the ground (anchor excluded)."""
    return positions[..., 1:, 2] - spec.particle_radii()[1:] - ground_z


# ----------------------------------------------------------------------------------------------------
# length guarantee


@pytest.mark.parametrize("head_mass", [0.3, 1.5, 6.0])
def test_length_error_below_half_percent_at_every_frame_for_anchor_speeds_1_to_10(head_mass):
    spec = ChainSpec(link_count=12, head_mass=head_mass)
    speeds = [1.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    anchors = np.stack([path(v) for v in speeds for path in (circle, back_and_forth, figure_eight)])
    motion = simulate_chain(anchors, spec, FPS)
    err = chain_length_error(motion, spec)
    assert err["per_link"].shape == (anchors.shape[0], anchors.shape[1])
    assert err["per_link"].max() < LENGTH_ERROR_MAX
    assert err["total"].max() < LENGTH_ERROR_MAX
    # the swings are real: the head moves fast, so the guarantee is not met by a chain at rest
    assert motion.head_speed[speeds.index(8.0) * 3].max() > 8.0


def test_length_error_under_violent_and_jerky_motion():
    rng = np.random.default_rng(7)
    frames = 60
    jitter = np.cumsum(rng.normal(scale=0.3, size=(frames, 3)), axis=0) + [0.0, 0.0, 3.0]  # ~9 m/s jumps
    shake = np.array([[0.0, 0.0, 1.5]]) + 0.5 * np.sign(np.sin(np.arange(frames) * 2.0))[:, None] * [1, 0, 0]
    fast = circle(25.0, frames, radius=0.3)
    anchors = np.stack([jitter, shake, fast])
    motion = simulate_chain(anchors, SPEC, FPS, substeps=4)
    assert np.isfinite(motion.positions).all() and np.isfinite(motion.velocities).all()
    assert_lengths_ok(motion.positions, SPEC)
    assert motion.head_speed.max() > 20.0


# ----------------------------------------------------------------------------------------------------
# collisions


@pytest.mark.parametrize("speed", [2.0, 8.0])
@pytest.mark.parametrize("ground_z", [0.0, 0.3])
def test_links_and_head_never_below_the_ground_in_a_low_swing(speed, ground_z):
    # vertical circle whose lowest anchor point is 5 cm above the ground: the 40 cm chain must hit it
    anchor = circle(speed, 120, radius=0.5, z=ground_z + 0.55, vertical=True)
    motion = simulate_chain(anchor, SPEC, FPS, ground_z=ground_z)
    clear = clearance_above_ground(motion.positions, SPEC, ground_z)
    assert clear.min() >= -GROUND_TOL
    assert (clear < 1e-6).any()  # it did reach the ground
    assert_lengths_ok(motion.positions, SPEC)


def test_chain_dropped_on_the_ground_lies_on_it_and_friction_stops_it():
    init = np.zeros((SPEC.link_count + 1, 3))
    init[:, 0] = np.linspace(0.0, SPEC.chain_length, SPEC.link_count + 1)
    init[:, 2] = 0.3  # the chain is longer than the anchor is high: the head lands and the chain piles up
    anchor = np.tile([0.0, 0.0, 0.3], (150, 1))
    motion = simulate_chain(anchor, SPEC, FPS, initial=init)
    clear = clearance_above_ground(motion.positions, SPEC)
    assert clear.min() >= -GROUND_TOL
    assert_lengths_ok(motion.positions, SPEC)
    assert abs(motion.positions[-1, -1, 2] - SPEC.head_radius) < 1e-6  # the head rests on the ground
    assert motion.head_speed[-1] < 0.05  # friction and damping brought it to rest


def test_head_never_inside_a_capsule_placed_in_its_path():
    frames = 90
    anchor = circle(6.0, frames, radius=0.3, z=1.4)
    free = simulate_chain(anchor, SPEC, FPS)
    # a torso on the free head's path at frame 40 and an arm across it at frame 55
    p40, p55 = free.positions[40, -1], free.positions[55, -1]
    a = np.array([[p40[0], p40[1], 0.4], p55 - [0.2, 0.0, 0.0]])
    b = np.array([[p40[0], p40[1], 1.6], p55 + [0.2, 0.0, 0.0]])
    caps = capsules_static(frames, a, b, [0.15, 0.05])
    assert head_body_penetration(free, caps, SPEC).max() > 0.15  # without collisions it goes through
    motion = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    assert head_body_penetration(motion, caps, SPEC).max() == 0.0
    assert_lengths_ok(motion.positions, SPEC)


def test_head_stays_out_of_moving_capsules_and_of_a_ground_wedge():
    frames = 90
    t = np.arange(frames) / FPS
    anchor = circle(5.0, frames, radius=0.35, z=0.45, vertical=True)
    # a leg lying near the ground, sweeping through the swing: wedges the head against the ground
    a = np.stack([0.4 * np.sin(3 * t), np.full_like(t, -0.3), np.full_like(t, 0.06)], axis=-1)[:, None]
    b = a + np.array([0.0, 0.6, 0.02])
    caps = Capsules(a=a, b=b, radius=np.array([0.06]))
    motion = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    assert head_body_penetration(motion, caps, SPEC).max() == 0.0
    assert clearance_above_ground(motion.positions, SPEC).min() >= -GROUND_TOL
    assert_lengths_ok(motion.positions, SPEC)


def test_target_contact_is_reported_with_a_point_on_its_surface():
    frames = 60
    anchor = circle(6.0, frames, radius=0.3, z=1.4)
    caps = capsules_static(frames, [[0.6, 0.0, 0.5], [-2.0, 0, 0]], [[0.6, 0.0, 1.7], [-2.0, 0, 1]], [0.12, 0.1])
    caps = Capsules(caps.a, caps.b, caps.radius, is_target=np.array([True, False]))
    motion = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    hit = np.nonzero(motion.contact)[0]
    assert hit.size > 0 and hit.min() > 0
    assert not motion.contact[0]
    assert (motion.contact_capsule[hit] == 0).all() and (motion.contact_capsule[~motion.contact] == -1).all()
    pts, nrm = motion.contact_point[hit], motion.contact_normal[hit]
    radial = np.linalg.norm(pts[:, :2] - [0.6, 0.0], axis=-1)  # vertical axis: distance in XY
    np.testing.assert_allclose(radial, 0.12, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-12)
    assert (motion.contact_speed[hit] >= 0).all() and motion.contact_speed[hit].max() > 1.0
    assert (motion.contact_point[~motion.contact] == 0).all()
    far = capsules_static(frames, [[5.0, 0, 0]], [[5.0, 0, 1]], [0.1], is_target=np.array([True]))
    assert not simulate_chain(anchor, SPEC, FPS, capsules=far).contact.any()


# ----------------------------------------------------------------------------------------------------
# degenerate inputs, determinism, batching


@pytest.mark.parametrize(
    "anchor",
    [
        np.tile([0.0, 0.0, 1.0], (40, 1)),  # still (a zero-length path)
        np.where((np.arange(40) >= 20)[:, None], [6.0, -3.0, 2.0], [0.0, 0.0, 1.0]),  # teleport of 7 m
        np.array([[0.0, 0.0, 1.0]]),  # a single frame
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]),
        np.tile([0.0, 0.0, 0.0], (30, 1)),  # anchor on the ground
    ],
    ids=["still", "teleport", "single-frame", "two-still-frames", "on-ground"],
)
def test_degenerate_anchors_give_finite_output(anchor):
    motion = simulate_chain(anchor, SPEC, FPS)
    assert motion.positions.shape == (anchor.shape[0], SPEC.link_count + 1, 3)
    for arr in (motion.positions, motion.velocities, motion.head_speed):
        assert np.isfinite(arr).all()
    assert_lengths_ok(motion.positions, SPEC)
    mid, rot = link_frames(motion)
    assert np.isfinite(mid).all() and np.isfinite(rot).all()


def test_still_anchor_hangs_straight_down_at_rest():
    motion = simulate_chain(np.tile([0.2, -0.1, 1.5], (30, 1)), SPEC, FPS)
    expect = np.array([0.2, -0.1, 1.5 - SPEC.chain_length])
    np.testing.assert_allclose(motion.positions[:, -1], np.broadcast_to(expect, (30, 3)), atol=1e-9)
    assert motion.head_speed.max() < 1e-6
    assert motion.head_index == SPEC.link_count


def test_identical_inputs_give_bit_identical_outputs():
    frames = 60
    anchor = figure_eight(7.0, frames)
    caps = capsules_static(frames, [[0.3, 0.2, 0.8]], [[0.3, 0.2, 1.6]], [0.1], is_target=np.array([True]))
    first = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    second = simulate_chain(anchor.copy(), SPEC, FPS, capsules=caps)
    for name in ("positions", "velocities", "head_speed", "contact", "contact_point", "contact_speed"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name


def test_a_run_of_the_first_frames_is_the_full_runs_first_frames_bit_for_bit():
    """``frames`` stops the simulation early; the anchor after it still shapes the motion up to it."""
    total, first = 40, 23
    anchor = figure_eight(7.0, total)
    caps = capsules_static(total, [[0.3, 0.2, 0.8]], [[0.3, 0.2, 1.6]], [0.1], is_target=np.array([True]))
    full = simulate_chain(anchor, SPEC, FPS, capsules=caps, settle_frames=2)
    short = simulate_chain(anchor, SPEC, FPS, capsules=caps, settle_frames=2, frames=first)
    assert short.positions.shape == (first, SPEC.link_count + 1, 3)
    for name in ("positions", "velocities", "head_speed", "contact", "contact_point", "contact_speed"):
        np.testing.assert_array_equal(getattr(short, name), getattr(full, name)[:first], err_msg=name)


@pytest.mark.parametrize("with_capsules", [False, True])
def test_batched_run_equals_per_character_runs(with_capsules):
    frames = 75
    anchors = np.stack([circle(3.0, frames), figure_eight(8.0, frames), back_and_forth(5.0, frames, z=0.5)])
    caps = None
    if with_capsules:
        shift = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.0], [-0.3, 0.1, -0.6]])[:, None, None, :]
        base = capsules_static(frames, [[0.5, 0.0, 0.3], [0, 0.5, 1.2]], [[0.5, 0.0, 1.6], [0, 0.7, 1.2]], [0.15, 0.05])
        caps = Capsules(base.a[None] + shift, base.b[None] + shift, base.radius, np.array([True, False]))
    batched = simulate_chain(anchors, SPEC, FPS, capsules=caps)
    assert batched.positions.shape == (3, frames, SPEC.link_count + 1, 3)
    for i in range(3):
        ci = None if caps is None else Capsules(caps.a[i], caps.b[i], caps.radius, caps.is_target)
        single = simulate_chain(anchors[i], SPEC, FPS, capsules=ci)
        np.testing.assert_allclose(batched.positions[i], single.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batched.velocities[i], single.velocities, rtol=0, atol=1e-12)
        assert np.array_equal(batched.contact[i], single.contact)


def test_batched_run_with_mixed_contacts_equals_single_runs_bit_for_bit():
    # characters that do and do not need the rare paths (ground, head fix, IK) in the same batch: the
    # chain is chaotic, so any cross-talk between characters would show up as a large difference
    frames, c = 60, 24
    rng = np.random.default_rng(3)
    speeds = rng.uniform(1.0, 10.0, c)
    heights = rng.uniform(0.1, 1.6, c)
    anchors = np.stack([circle(speeds[i], frames, radius=0.35, z=heights[i], vertical=i % 2 == 0) for i in range(c)])
    anchors[..., 2] = np.maximum(anchors[..., 2], 0.05)
    k = 4
    a = rng.uniform([-0.7, -0.7, 0.0], [0.7, 0.7, 1.8], size=(c, 1, k, 3)) + np.zeros((1, frames, 1, 1))
    b = a + rng.normal(scale=0.3, size=(c, 1, k, 3))
    caps = Capsules(a=a, b=b, radius=rng.uniform(0.04, 0.15, k), is_target=np.array([True, False, False, False]))
    batched = simulate_chain(anchors, SPEC, FPS, capsules=caps)
    for i in (0, 5, 11, 23):
        single = simulate_chain(anchors[i], SPEC, FPS, capsules=Capsules(a[i], b[i], caps.radius, caps.is_target))
        assert np.array_equal(batched.positions[i], single.positions)
        assert np.array_equal(batched.contact_point[i], single.contact_point)


# ----------------------------------------------------------------------------------------------------
# physics sanity


def test_heavy_head_swings_with_the_pendulum_period():
    # light links, heavy head, small amplitude, no damping: T = 2 pi sqrt(l / g)
    spec = ChainSpec(link_count=8, chain_length=0.5, link_mass=1e-3, head_mass=5.0, damping=0.0)
    theta = 0.1
    n = spec.link_count
    init = np.zeros((n + 1, 3))
    s = np.linspace(0.0, spec.chain_length, n + 1)
    init[:, 0], init[:, 2] = s * math.sin(theta), 2.0 - s * math.cos(theta)
    frames = 120
    motion = simulate_chain(np.tile([0.0, 0.0, 2.0], (frames, 1)), spec, FPS, substeps=16, initial=init)
    x = motion.positions[:, -1, 0]
    crossings = np.nonzero((x[:-1] > 0) & (x[1:] <= 0))[0]
    frac = x[crossings] / (x[crossings] - x[crossings + 1])  # linear interpolation of the zero crossing
    times = (crossings + frac) / FPS
    period = float(np.mean(np.diff(times)))
    expect = 2 * math.pi * math.sqrt(spec.chain_length / 9.81)
    assert abs(period / expect - 1.0) < 0.03, (period, expect)


def test_energy_does_not_grow_and_damping_removes_it():
    init = np.zeros((SPEC.link_count + 1, 3))
    init[:, 0] = np.linspace(0.0, SPEC.chain_length, SPEC.link_count + 1)
    init[:, 2] = 2.0
    anchor = np.tile([0.0, 0.0, 2.0], (90, 1))

    def energy(spec: ChainSpec) -> np.ndarray:
        motion = simulate_chain(anchor, spec, FPS, initial=init)
        m = spec.particle_masses()[1:]
        kinetic = 0.5 * (m * np.einsum("...i,...i->...", motion.velocities[:, 1:], motion.velocities[:, 1:])).sum(-1)
        return kinetic + (m * 9.81 * motion.positions[:, 1:, 2]).sum(-1)

    free = energy(ChainSpec(link_count=12, damping=0.0))
    assert free.max() <= free[0] + 1e-6
    damped = energy(ChainSpec(link_count=12, damping=5.0))
    assert damped[-1] < free[-1] - 1.0


def _pendulum_swing(spec: ChainSpec, frames: int = 120) -> np.ndarray:
    """The head's x over time, a straight chain released at 0.3 rad from a fixed anchor."""
    n = spec.link_count
    init = np.zeros((n + 1, 3))
    s = np.linspace(0.0, spec.chain_length, n + 1)
    init[:, 0], init[:, 2] = s * math.sin(0.3), 2.0 - s * math.cos(0.3)
    anchor = np.tile([0.0, 0.0, 2.0], (frames, 1))
    return simulate_chain(anchor, spec, FPS, substeps=32, initial=init).positions[:, -1, 0]


def test_joint_friction_damps_bending_but_not_a_chain_swinging_as_one():
    loose = ChainSpec(link_count=12, damping=0.0)
    stiff = ChainSpec(link_count=12, damping=0.0, joint_damping=200.0)
    free, damped = _pendulum_swing(loose), _pendulum_swing(stiff)
    # swinging straight, as one, the chain keeps its swing: friction acts only where neighbours bend
    assert np.abs(damped[-30:]).max() > 0.9 * np.abs(free[-30:]).max()

    # a flick of the handle sends a bend down a weightless chain: joint friction stills it
    weightless = ChainSpec(link_count=12, damping=0.0, gravity=(0.0, 0.0, 0.0))
    weightless_stiff = ChainSpec(link_count=12, damping=0.0, gravity=(0.0, 0.0, 0.0), joint_damping=200.0)
    n = weightless.link_count
    straight = np.zeros((n + 1, 3))
    straight[:, 0] = np.linspace(0.0, weightless.chain_length, n + 1)
    straight[:, 2] = 2.0
    t = np.arange(15) / FPS
    anchor = np.tile([0.0, 0.0, 2.0], (15, 1))
    anchor[:, 1] = np.where(t < 0.125, 0.05 * np.sin(2 * np.pi * 8 * t), 0.0)

    def bending(spec: ChainSpec) -> float:  # how fast the inner joints move off their neighbours' mean, late on
        vel = simulate_chain(anchor, spec, FPS, substeps=32, initial=straight).velocities[-5:]
        return float(np.linalg.norm(vel[:, :-2] - 2 * vel[:, 1:-1] + vel[:, 2:], axis=-1).max())

    assert bending(weightless) > 0.05  # the flick leaves the chain rattling, m/s
    assert bending(weightless_stiff) < 0.2 * bending(weightless)


def test_joint_friction_keeps_lengths_exact_and_batches_bit_identical():
    spec = ChainSpec(link_count=12, joint_damping=200.0)
    anchors = np.stack([circle(3.0 + k, 40) for k in range(3)])
    batch = simulate_chain(anchors, spec, FPS)
    assert_lengths_ok(batch.positions[1], spec)
    for k in range(3):
        alone = simulate_chain(anchors[k], spec, FPS)
        np.testing.assert_array_equal(batch.positions[k], alone.positions)


# ----------------------------------------------------------------------------------------------------
# initial state and settling


def test_initial_positions_are_made_exact_and_used():
    init = np.zeros((SPEC.link_count + 1, 3))
    init[:, 0] = np.linspace(0.0, SPEC.chain_length * 1.3, SPEC.link_count + 1)  # 30 % too long
    init[:, 2] = 1.5
    anchor = np.tile([0.0, 0.0, 1.5], (20, 1))
    motion = simulate_chain(anchor, SPEC, FPS, initial=init)
    assert_lengths_ok(motion.positions, SPEC)
    np.testing.assert_allclose(motion.positions[0, -1], [SPEC.chain_length, 0.0, 1.5], atol=1e-12)
    assert motion.positions[-1, -1, 2] < 1.4  # and it falls


def test_settle_frames_bring_the_chain_to_rest_before_frame_zero():
    init = np.zeros((SPEC.link_count + 1, 3))
    init[:, 0] = np.linspace(0.0, SPEC.chain_length, SPEC.link_count + 1)
    init[:, 2] = 1.5
    spec = ChainSpec(link_count=12, damping=8.0)
    motion = simulate_chain(np.tile([0.0, 0.0, 1.5], (5, 1)), spec, FPS, initial=init, settle_frames=90)
    assert motion.positions.shape[0] == 5
    assert motion.head_speed[0] < 0.05
    assert abs(motion.positions[0, -1, 2] - (1.5 - spec.chain_length)) < 5e-3


# ----------------------------------------------------------------------------------------------------
# link frames


def test_link_frames_are_rotations_along_the_links_with_smooth_roll():
    motion = simulate_chain(circle(4.0, 60, vertical=True), SPEC, FPS)  # links pass through vertical
    mid, rot = link_frames(motion)
    pos = motion.positions
    np.testing.assert_allclose(mid, 0.5 * (pos[:, :-1] + pos[:, 1:]), atol=1e-15)
    np.testing.assert_allclose(
        np.einsum("...ji,...jk->...ik", rot, rot), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    along = (pos[:, 1:] - pos[:, :-1]) / SPEC.segment_length
    np.testing.assert_allclose(rot[..., :, 1], along, atol=1e-9)
    # parallel transport: the local X turns no more than the link itself does between frames
    dx = np.arccos(np.clip(np.einsum("...i,...i->...", rot[1:, ..., 0], rot[:-1, ..., 0]), -1, 1))
    dy = np.arccos(np.clip(np.einsum("...i,...i->...", rot[1:, ..., 1], rot[:-1, ..., 1]), -1, 1))
    assert (dx <= dy + 1e-7).all()
    again = link_frames(motion.positions)
    assert np.array_equal(again[1], rot)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), frames=st.integers(1, 70), step=st.floats(0.01, 2.0))
def test_link_frames_are_the_frame_by_frame_transport(seed: int, frames: int, step: float) -> None:
    """The transports composed over time in batched products give the frames one frame-by-frame minimal
    rotation after another would (scipy's rotation vectors, here), links turning up to half a turn a frame."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(scale=step, size=(frames, 4, 3)), axis=1)  # 3 links, each frame's own shape
    pos = np.cumsum(np.concatenate([pos[:1], 0.2 * rng.normal(size=(frames - 1, 4, 3))]), axis=0)
    _, rot = link_frames(pos)
    y = pos[:, 1:] - pos[:, :-1]
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    x = rot[0, :, :, 0]
    for i in range(1, frames):
        axis = np.cross(y[i - 1], y[i])
        angle = np.arctan2(np.linalg.norm(axis, axis=-1), np.einsum("ni,ni->n", y[i - 1], y[i]))
        turn = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-300) * angle[:, None]
        x = Rotation.from_rotvec(turn).apply(x)
        np.testing.assert_allclose(rot[i, :, :, 0], x, atol=1e-9)


def test_link_frames_keep_batch_axes():
    motion = simulate_chain(np.stack([circle(2.0, 10), circle(3.0, 10)]), SPEC, FPS)
    mid, rot = link_frames(motion)
    assert mid.shape == (2, 10, SPEC.link_count, 3) and rot.shape == (2, 10, SPEC.link_count, 3, 3)


# ----------------------------------------------------------------------------------------------------
# quality metrics on constructed cases


def straight_chain(frames: int, spec: ChainSpec, stretch: float = 1.0) -> np.ndarray:
    s = np.linspace(0.0, spec.chain_length * stretch, spec.link_count + 1)
    pos = np.zeros((frames, spec.link_count + 1, 3))
    pos[..., 0], pos[..., 2] = s, 1.0
    return pos


def test_length_error_metric_reports_a_two_percent_stretch():
    err = chain_length_error(straight_chain(4, SPEC, stretch=1.02), SPEC)
    np.testing.assert_allclose(err["per_link"], 0.02, atol=1e-12)
    np.testing.assert_allclose(err["total"], 0.02, atol=1e-12)
    assert not err["ok"]
    pos = straight_chain(3, SPEC)
    pos[:, 5:, 0] += 0.02 * SPEC.segment_length  # one link 2 % long, the rest exact
    err = chain_length_error(pos, SPEC)
    np.testing.assert_allclose(err["per_link"], 0.02, atol=1e-12)
    np.testing.assert_allclose(err["total"], 0.02 / SPEC.link_count, atol=1e-12)
    exact = chain_length_error(straight_chain(3, SPEC), SPEC)
    assert exact["max_per_link"] < 1e-12 and exact["ok"]


def test_penetration_metric_reports_the_depth_of_the_head():
    pos = straight_chain(3, SPEC)  # head centre at (0.4, 0, 1)
    r = 0.1
    # capsule surface 3 cm inside the head's sphere at frame 1, just clear at frames 0 and 2
    gap = np.array([0.001, -0.03, 0.0])
    axis_x = SPEC.chain_length + SPEC.head_radius + r + gap
    a = np.stack([axis_x, np.zeros(3), np.full(3, 0.0)], axis=-1)[:, None]
    b = np.stack([axis_x, np.zeros(3), np.full(3, 2.0)], axis=-1)[:, None]
    caps = Capsules(a=a, b=b, radius=np.array([r]), is_target=np.array([True]))
    depth = head_body_penetration(pos, caps, SPEC)
    np.testing.assert_allclose(depth, [0.0, 0.03, 0.0], atol=1e-12)
    assert (head_body_penetration(pos, caps, SPEC, include_targets=False) == 0).all()


def test_speed_profile_of_a_head_moving_at_constant_speed():
    pos = straight_chain(20, SPEC)
    pos[..., 1] += (3.0 / FPS) * np.arange(20)[:, None]  # 3 m/s along Y
    prof = head_speed_profile(pos, FPS)
    np.testing.assert_allclose(prof["speed"], 3.0, atol=1e-9)
    assert not prof["suspicious"]
    pos[10:, :, 2] += 5.0  # a teleport of 5 m
    prof = head_speed_profile(pos, FPS)
    assert prof["peak_frame"] in (9, 10) and prof["suspicious"]
    motion = simulate_chain(circle(5.0, 30), SPEC, FPS)
    assert head_speed_profile(motion)["peak"] > 5.0


# ----------------------------------------------------------------------------------------------------
# validation


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("link_count", 1),
        ("link_count", 65),
        ("link_count", 10.0),
        ("link_count", True),
        ("chain_length", 0.01),
        ("chain_length", 3.5),
        ("chain_length", float("nan")),
        ("link_mass", 0.0),
        ("head_mass", 0.05),
        ("head_mass", 11.0),
        ("head_mass", float("inf")),
        ("head_radius", 0.005),
        ("head_radius", 0.31),
        ("damping", -0.1),
        ("damping", 51.0),
        ("joint_damping", -1.0),
        ("joint_damping", 401.0),
        ("link_radius", 0.06),
        ("friction", -1.0),
        ("gravity", (0.0, 0.0)),
        ("gravity", (0.0, 0.0, float("nan"))),
        ("gravity", (0.0, 0.0, -200.0)),
        ("chain_length", "0.4"),
    ],
)
def test_invalid_spec_fields_raise_naming_the_field_and_range(field, value):
    with pytest.raises(ValueError, match=field) as info:
        ChainSpec(**{field: value})
    assert "allowed range" in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fps": 0.0}, "fps"),
        ({"fps": float("nan")}, "fps"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2.5}, "substeps"),
        ({"anchor": np.full((5, 3), np.nan)}, "anchor"),
        ({"anchor": np.zeros((5, 2))}, "anchor"),
        ({"anchor": np.zeros((0, 3))}, "anchor"),
        ({"initial": np.zeros((3, 3))}, "initial"),
        ({"ground_z": float("inf")}, "ground_z"),
        ({"settle_frames": -1}, "settle_frames"),
        ({"frames": 0}, "frames"),
        ({"frames": 6}, "frames"),
        ({"capsules": capsules_static(7, [[0, 0, 0]], [[0, 0, 1]], [0.1])}, "frames"),
    ],
)
def test_invalid_simulation_arguments_raise(kwargs, match):
    args = {"anchor": np.zeros((5, 3)) + [0, 0, 1], "spec": SPEC, "fps": FPS}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate_chain(**args)


def test_invalid_capsules_raise():
    with pytest.raises(ValueError, match="radius"):
        Capsules(a=np.zeros((2, 1, 3)), b=np.zeros((2, 1, 3)), radius=np.array([-0.1]))
    with pytest.raises(ValueError, match="capsules.b"):
        Capsules(a=np.zeros((2, 1, 3)), b=np.zeros((2, 2, 3)), radius=np.array([0.1]))
    with pytest.raises(ValueError, match="is_target"):
        Capsules(a=np.zeros((2, 1, 3)), b=np.zeros((2, 1, 3)), radius=np.array([0.1]), is_target=np.array([1]))


# ----------------------------------------------------------------------------------------------------
# properties


@st.composite
def anchor_paths(draw):
    """Smooth-ish random anchor paths: a few random sinusoids per axis plus occasional hard jumps."""
    frames = draw(st.integers(1, 40))
    t = np.arange(frames) / FPS
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    amp = rng.uniform(0.0, 0.6, size=(3, 3))
    freq = rng.uniform(0.0, 4.0, size=(3, 3))
    phase = rng.uniform(0.0, 2 * math.pi, size=(3, 3))
    path = (amp[..., None] * np.sin(2 * math.pi * freq[..., None] * t + phase[..., None])).sum(axis=1).T
    path += [0.0, 0.0, draw(st.floats(0.0, 2.5))]
    if draw(st.booleans()) and frames > 2:
        path[frames // 2 :] += rng.uniform(-3.0, 3.0, size=3)
    path[:, 2] = np.maximum(path[:, 2], 0.05)  # the handle tip stays above the ground
    return path


specs = st.builds(
    ChainSpec,
    link_count=st.integers(2, 24),
    chain_length=st.floats(0.1, 1.5),
    link_mass=st.floats(0.005, 0.2),
    head_mass=st.floats(0.1, 10.0),
    head_radius=st.floats(0.01, 0.1),
    damping=st.floats(0.0, 5.0),
)


@settings(max_examples=30, deadline=None)
@given(path=anchor_paths(), spec=specs, substeps=st.integers(1, 12))
def test_property_random_paths_and_specs_stay_finite_exact_and_above_ground(path, spec, substeps):
    motion = simulate_chain(path, spec, FPS, substeps=substeps)
    assert isinstance(motion, ChainMotion)
    assert np.isfinite(motion.positions).all() and np.isfinite(motion.velocities).all()
    assert_lengths_ok(motion.positions, spec)
    assert clearance_above_ground(motion.positions, spec).min() >= -GROUND_TOL


@settings(max_examples=20, deadline=None)
@given(path=anchor_paths(), seed=st.integers(0, 2**32 - 1))
def test_property_head_outside_capsules_that_leave_the_anchor_free(path, seed):
    rng = np.random.default_rng(seed)
    frames, k = path.shape[0], int(rng.integers(1, 5))
    a = rng.uniform([-1.0, -1.0, 0.0], [1.0, 1.0, 2.5], size=(k, 3))
    b = a + rng.normal(scale=0.3, size=(k, 3))
    radius = rng.uniform(0.03, 0.2, size=k)
    caps = capsules_static(frames, a[None], b[None], radius, is_target=rng.random(k) < 0.5)
    # keep the anchor out of the capsules (a body capsule never contains the handle's tip)
    ab = b - a
    ap = path[:, None, :] - a
    t = np.clip(np.einsum("fki,ki->fk", ap, ab) / np.einsum("ki,ki->k", ab, ab), 0, 1)
    gap = np.linalg.norm(ap - t[..., None] * ab, axis=-1) - radius
    assume(gap.min() >= 0.1)
    motion = simulate_chain(path, SPEC, FPS, capsules=caps)
    assert np.isfinite(motion.positions).all()
    assert head_body_penetration(motion, caps, SPEC).max() <= 1e-9
    assert_lengths_ok(motion.positions, SPEC)


# --------------------------------------------------------------------------------------------------
# contacts: a target the chain starts inside


def _still_capsule(frames: int, a, b, radius: float, target: bool) -> Capsules:
    return Capsules(
        a=np.tile(np.asarray(a, float), (frames, 1, 1)),
        b=np.tile(np.asarray(b, float), (frames, 1, 1)),
        radius=np.array([radius]),
        is_target=np.array([target]),
    )


def test_a_chain_that_starts_inside_a_target_is_not_thrown_out() -> None:
    """The handle's tip inside the opponent's capsule (a target closer than the weapon's rest pose): the
    chain passes through it until free instead of being flung out of a capsule it cannot leave."""
    frames = 30
    anchor = np.tile([0.0, 0.0, 1.2], (frames, 1))
    caps = _still_capsule(frames, [[0.1, 0.0, 0.0]], [[0.1, 0.0, 2.0]], 0.3, target=True)
    motion = simulate_chain(anchor, SPEC, FPS, capsules=caps, settle_frames=2)
    assert motion.head_speed.max() < 0.5  # hangs still, where pushing it out threw it at tens of m/s
    assert not motion.contact.any()  # a target it never left is never struck
    np.testing.assert_allclose(motion.positions[-1, -1], [0.0, 0.0, 1.2 - SPEC.chain_length], atol=1e-3)


def anchor_walking_into_a_target(frames: int = 90) -> np.ndarray:
    """A handle's tip walking slowly (0.6 m/s at most) 0.2 m into a target and out again, turning round it a
    little: a close step back's recovery returns the handle into the opponent so."""
    t = np.arange(frames) / FPS
    bump = np.sin(np.pi * t / t[-1])
    distance, turn = 0.6 - 0.5 * bump, 0.5 * bump
    return np.stack([distance * np.cos(turn), distance * np.sin(turn), np.full(frames, 1.5)], axis=1)


def test_a_chain_whose_anchor_walks_into_a_target_hangs_calm_through_it() -> None:
    """While the anchor is inside a target the chain passes through the target, at any frame, not only
    the first: pushed out of a capsule its anchor is inside, it shook at 8-10 m/s (velocities 25 m/s)."""
    anchor = anchor_walking_into_a_target()
    caps = _still_capsule(len(anchor), [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.8]], 0.3, target=True)
    motion = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    head = motion.positions[:, -1]
    assert (np.linalg.norm(np.gradient(head, axis=0), axis=1) * FPS).max() < 2.0
    assert motion.head_speed.max() < 2.0
    assert_lengths_ok(motion.positions, SPEC)


def test_the_target_acts_once_the_chain_has_left_it() -> None:
    """The same target still stops a chain that starts outside it: the head swung into it is reported."""
    frames = 40
    t = np.arange(frames) / FPS
    anchor = np.stack([np.zeros(frames), -0.9 + 1.2 * np.minimum(t, 0.5), np.full(frames, 1.2)], axis=1)
    caps = _still_capsule(frames, [[0.0, 0.3, 0.0]], [[0.0, 0.3, 2.0]], 0.25, target=True)
    motion = simulate_chain(anchor, SPEC, FPS, substeps=32, capsules=caps, settle_frames=2)
    assert motion.contact.any()
    head = motion.positions[:, -1]
    assert np.min(np.linalg.norm(head[:, :2] - [0.0, 0.3], axis=-1)) >= 0.25 + SPEC.head_radius - 0.01


def test_capsules_out_of_the_chains_reach_are_skipped_without_changing_a_bit(monkeypatch):
    """The per-frame broad phase (capsules no particle can reach that frame are not tested) is exact: the
    same motion, to the last bit, as testing every capsule at every substep (a slack nothing is out of)."""
    anchor = circle(3.0, 40)
    post = ([0.75, 0.0, 0.8], [0.75, 0.0, 1.6], 0.1)  # in the chain's sweep: it wraps round it
    pillars = [post, ([-3.0, 0.0, 0.0], [-3.0, 0.0, 1.0], 0.3), ([0.0, 0.0, 0.0], [0.0, 0.0, 0.6], 0.15)]
    caps = Capsules(
        a=np.tile([p[0] for p in pillars], (40, 1, 1)),
        b=np.tile([p[1] for p in pillars], (40, 1, 1)),
        radius=np.array([p[2] for p in pillars]),
        is_target=np.array([True, False, False]),
    )
    skipping = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    monkeypatch.setattr(simulate_mod, "CAPSULE_REACH_SLACK", 1e9)
    testing_all = simulate_chain(anchor, SPEC, FPS, capsules=caps)
    assert testing_all.contact.any()  # the post is hit
    for field in ("positions", "velocities", "contact", "contact_point", "contact_speed", "contact_capsule"):
        np.testing.assert_array_equal(getattr(skipping, field), getattr(testing_all, field), err_msg=field)


def _contact_scenes() -> dict[str, tuple[np.ndarray, Capsules]]:
    """Chains among capsules: wrapping round a post, wedged by a moving leg, and a batch of mixed contacts."""
    frames = 60
    t = np.arange(frames) / FPS
    post = capsules_static(frames, [[0.75, 0.0, 0.8]], [[0.75, 0.0, 1.6]], [0.1], is_target=np.array([True]))
    leg_a = np.stack([0.4 * np.sin(3 * t), np.full_like(t, -0.3), np.full_like(t, 0.06)], axis=-1)[:, None]
    leg = Capsules(a=leg_a, b=leg_a + np.array([0.0, 0.6, 0.02]), radius=np.array([0.06]))
    rng = np.random.default_rng(5)
    anchors = np.stack(
        [circle(s, frames, radius=0.35, z=0.9, vertical=i % 2 == 0) for i, s in enumerate([3.0, 7.0, 9.0])]
    )
    a = rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.4], size=(3, 1, 4, 3)) + np.zeros((1, frames, 1, 1))
    mixed = Capsules(a=a, b=a + rng.normal(scale=0.3, size=(3, 1, 4, 3)), radius=rng.uniform(0.04, 0.15, 4))
    return {
        "post": (circle(3.0, frames), post),
        "leg": (circle(5.0, frames, radius=0.35, z=0.45, vertical=True), leg),
        "mixed": (anchors, mixed),
    }


@pytest.mark.parametrize("scene", ["post", "leg", "mixed"])
def test_substeps_whose_capsule_test_is_skipped_change_no_bit(scene, monkeypatch):
    """A substep skips the particle-capsule test when no particle can have reached a capsule since the
    last one (capsules.FrameCapsules.clear): the same motion, to the last bit, as testing every substep."""
    anchor, caps = _contact_scenes()[scene]
    monkeypatch.setattr(simulate_mod, "KERNEL", None)  # the skip is the numpy loop's (the kernel tests all)
    frame_caps = capsules_mod.FrameCapsules
    counts = {"skipped": 0, "pushed": 0}
    clear, touching = frame_caps.clear, frame_caps.touching

    def counted_clear(self, s):
        skip = clear(self, s)
        counts["skipped"] += skip
        return skip

    def counted_touching(self, pen):
        touch = touching(self, pen)
        counts["pushed"] += touch
        return touch

    monkeypatch.setattr(frame_caps, "clear", counted_clear)
    skipping = simulate_chain(anchor, SPEC, FPS, capsules=caps, settle_frames=2)
    monkeypatch.setattr(frame_caps, "clear", lambda self, s: False)
    monkeypatch.setattr(frame_caps, "touching", counted_touching)
    testing_all = simulate_chain(anchor, SPEC, FPS, capsules=caps, settle_frames=2)
    assert counts["skipped"] > 0 and counts["pushed"] > 0  # both paths taken
    for field in ("positions", "velocities", "contact", "contact_point", "contact_speed", "contact_capsule"):
        np.testing.assert_array_equal(getattr(skipping, field), getattr(testing_all, field), err_msg=field)
