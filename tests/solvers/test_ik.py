"""Tests for solvers.ik (TwoBoneIK) and the benchmark's solvers.bench.ik_reference: bone lengths, reaching,
straight limbs, degenerate poses, limits, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from solvers import ik
from solvers.bench import ik_reference

ITERATIVE = {
    "fabrik": ik_reference.fabrik,
    "ccd": ik_reference.ccd,
    "jacobian_transpose": ik_reference.jacobian_transpose,
    "dls": ik_reference.dls,
    "svd_dls": ik_reference.svd_dls,
}


def bone_lengths(chain: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(chain, axis=-2), axis=-1)


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_chain(rng: np.random.Generator, n: int, batch: tuple[int, ...] = ()) -> np.ndarray:
    """A random chain with bones of length 0.3..1.5 in random directions, rooted near the origin."""
    dirs = unit(rng.normal(size=batch + (n, 3)))
    lengths = rng.uniform(0.3, 1.5, size=batch + (n, 1))
    root = rng.normal(scale=0.5, size=batch + (1, 3))
    return np.concatenate([root, root + np.cumsum(dirs * lengths, axis=-2)], axis=-2)


def arc_chain(n: int = 10) -> np.ndarray:
    """The benchmark's start pose: unit bones, each joint bent 0.1 rad about z."""
    a = 0.1 * np.arange(n)
    dirs = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    return np.vstack([np.zeros(3), np.cumsum(dirs, axis=0)])


def targets_in_ball(rng: np.random.Generator, count: int, radius: float, center: np.ndarray) -> np.ndarray:
    v = unit(rng.normal(size=(count, 3)))
    return center + v * (radius * rng.uniform(0.05, 1.0, size=(count, 1)) ** (1 / 3))


def assert_straight_toward(chain: np.ndarray, target: np.ndarray) -> None:
    """Every joint on the ray root→target, in order, bones end to end."""
    root = chain[..., :1, :]
    u = unit(target - chain[..., 0, :])[..., None, :]
    rel = chain - root
    along = np.sum(rel * u, axis=-1)
    off_line = np.linalg.norm(rel - along[..., None] * u, axis=-1)
    assert np.all(off_line < 1e-9)
    np.testing.assert_allclose(np.diff(along, axis=-1), bone_lengths(chain), rtol=1e-9)
    assert np.all(np.diff(along, axis=-1) > 0)


# --------------------------------------------------------------------------------------------------
# two_bone_ik


def two_bone_setup(rng: np.random.Generator, count: int):
    root = rng.normal(size=(count, 3))
    mid = root + unit(rng.normal(size=(count, 3))) * rng.uniform(0.2, 1.0, size=(count, 1))
    end = mid + unit(rng.normal(size=(count, 3))) * rng.uniform(0.2, 1.0, size=(count, 1))
    pole = rng.normal(scale=3.0, size=(count, 3))
    return root, mid, end, pole


def test_two_bone_reaches_and_keeps_lengths() -> None:
    rng = np.random.default_rng(0)
    root, mid, end, pole = two_bone_setup(rng, 500)
    l1 = np.linalg.norm(mid - root, axis=-1)
    l2 = np.linalg.norm(end - mid, axis=-1)
    lo, hi = np.abs(l1 - l2), l1 + l2
    dist = lo + rng.uniform(0.0, 1.0, size=500) * (hi - lo)
    target = root + unit(rng.normal(size=(500, 3))) * dist[:, None]
    new_mid, new_end = ik.two_bone_ik(root, mid, end, target, pole)
    assert np.max(np.linalg.norm(new_end - target, axis=-1)) < 1e-9
    np.testing.assert_allclose(np.linalg.norm(new_mid - root, axis=-1), l1, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(new_end - new_mid, axis=-1), l2, rtol=1e-9)


def test_two_bone_mid_in_pole_plane_on_pole_side() -> None:
    """The elbow never bends backwards: it is in plane (root, target, pole), on the pole's side."""
    rng = np.random.default_rng(1)
    root, mid, end, pole = two_bone_setup(rng, 500)
    l1 = np.linalg.norm(mid - root, axis=-1)
    l2 = np.linalg.norm(end - mid, axis=-1)
    lo, hi = np.abs(l1 - l2), l1 + l2  # strictly between them the elbow is off the line
    dist = lo + rng.uniform(0.02, 0.98, size=500) * (hi - lo)
    target = root + unit(rng.normal(size=(500, 3))) * dist[:, None]
    new_mid, _ = ik.two_bone_ik(root, mid, end, target, pole)
    u = unit(target - root)
    p = pole - root
    w = p - np.sum(p * u, axis=-1, keepdims=True) * u
    normal = unit(np.cross(u, w))
    m = new_mid - root
    assert np.max(np.abs(np.sum(m * normal, axis=-1))) < 1e-9
    bend = np.sum(m * unit(w), axis=-1)
    assert np.all(bend > 0)


def test_two_bone_beyond_reach_is_straight_at_target() -> None:
    rng = np.random.default_rng(2)
    root, mid, end, pole = two_bone_setup(rng, 200)
    target = root + unit(rng.normal(size=(200, 3))) * rng.uniform(2.01, 10.0, size=(200, 1))
    new_mid, new_end = ik.two_bone_ik(root, mid, end, target, pole)
    chain = np.stack([root, new_mid, new_end], axis=1)
    assert_straight_toward(chain, target)
    np.testing.assert_allclose(bone_lengths(chain), bone_lengths(np.stack([root, mid, end], axis=1)), rtol=1e-9)


def test_two_bone_too_close_clamps_to_minimum_reach() -> None:
    root = np.zeros(3)
    mid = np.array([1.0, 0.0, 0.0])
    end = np.array([1.0, 0.4, 0.0])  # l1 = 1, l2 = 0.4: minimum reach 0.6
    target = np.array([0.0, 0.0, 0.1])
    new_mid, new_end = ik.two_bone_ik(root, mid, end, target, np.array([0.0, 5.0, 0.0]))
    np.testing.assert_allclose(new_end, [0.0, 0.0, 0.6], atol=1e-12)
    np.testing.assert_allclose(new_mid, [0.0, 0.0, 1.0], atol=1e-12)


def test_two_bone_target_at_root_keeps_limb_direction() -> None:
    root = np.array([1.0, 2.0, 3.0])
    mid = root + [0.0, 0.0, -0.5]
    end = mid + [0.3, 0.0, 0.0]
    new_mid, new_end = ik.two_bone_ik(root, mid, end, root, root + [0.0, 1.0, 0.0])
    assert np.all(np.isfinite(new_mid)) and np.all(np.isfinite(new_end))
    np.testing.assert_allclose(np.linalg.norm(new_mid - root), 0.5, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(new_end - new_mid), 0.3, rtol=1e-12)
    # folded to the minimum reach 0.2 along the old root→end direction
    np.testing.assert_allclose(new_end, root + 0.2 * unit(end - root), atol=1e-12)


def test_two_bone_equal_bones_target_at_root() -> None:
    """l1 == l2 and zero distance: the limb folds back onto the root, still finite."""
    root = np.zeros(3)
    mid = np.array([0.0, 0.0, 1.0])
    end = np.array([0.0, 1.0, 1.0])
    new_mid, new_end = ik.two_bone_ik(root, mid, end, root, np.array([5.0, 0.0, 0.0]))
    np.testing.assert_allclose(new_end, root, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(new_mid), 1.0, rtol=1e-12)


def test_two_bone_pole_on_line_uses_old_mid_offset() -> None:
    root = np.zeros(3)
    mid = np.array([0.5, 0.5, 0.0])
    end = np.array([1.0, 0.0, 0.0])
    target = np.array([1.2, 0.0, 0.0])
    for pole in ([3.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]):
        new_mid, new_end = ik.two_bone_ik(root, mid, end, target, np.array(pole))
        assert np.all(np.isfinite(new_mid))
        assert new_mid[1] > 0 and abs(new_mid[2]) < 1e-12  # bends toward the old elbow
        np.testing.assert_allclose(new_end, target, atol=1e-12)
    # pole on the line and old mid on the line too: any perpendicular, still well defined
    straight_mid = np.array([0.7, 0.0, 0.0])
    new_mid, new_end = ik.two_bone_ik(root, straight_mid, end, target, np.array([3.0, 0.0, 0.0]))
    assert np.all(np.isfinite(new_mid))
    np.testing.assert_allclose(np.linalg.norm(new_mid), 0.7, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(new_end - new_mid), 0.3, rtol=1e-12)


def test_two_bone_batch_dims_and_broadcast() -> None:
    rng = np.random.default_rng(3)
    root = np.zeros(3)
    mid = np.array([0.0, -0.3, 0.0])
    end = np.array([0.0, -0.6, 0.0])
    target = rng.normal(scale=0.4, size=(4, 5, 3))
    pole = np.array([0.0, 0.0, 1.0])
    new_mid, new_end = ik.two_bone_ik(root, mid, end, target, pole)
    assert new_mid.shape == new_end.shape == (4, 5, 3)
    one_mid, one_end = ik.two_bone_ik(root, mid, end, target[2, 3], pole)
    np.testing.assert_array_equal(one_mid, new_mid[2, 3])
    np.testing.assert_array_equal(one_end, new_end[2, 3])


finite = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
point = hnp.arrays(np.float64, 3, elements=finite)


@settings(max_examples=100, deadline=None)
@given(root=point, mid=point, end=point, target=point, pole=point, snap=st.sampled_from(["", "target", "pole"]))
def test_two_bone_property_finite_lengths_deterministic(root, mid, end, target, pole, snap) -> None:
    assume(np.linalg.norm(mid - root) > 1e-3 and np.linalg.norm(end - mid) > 1e-3)
    if snap == "target":  # exact degenerate: target at the root
        target = root.copy()
    elif snap == "pole":  # exact degenerate: pole on the root→target line
        pole = root + 2.0 * (target - root)
    a = ik.two_bone_ik(root, mid, end, target, pole)
    b = ik.two_bone_ik(root, mid, end, target, pole)
    for x, y in zip(a, b, strict=True):
        assert np.all(np.isfinite(x))
        np.testing.assert_array_equal(x, y)
    new_mid, new_end = a
    np.testing.assert_allclose(np.linalg.norm(new_mid - root), np.linalg.norm(mid - root), rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(new_end - new_mid), np.linalg.norm(end - mid), rtol=1e-9)


# --------------------------------------------------------------------------------------------------
# iterative solvers: common behaviour


@pytest.mark.parametrize("name", list(ITERATIVE))
def test_reachable_targets_reached_lengths_kept(name: str) -> None:
    rng = np.random.default_rng(4)
    chain = arc_chain(6)
    targets = targets_in_ball(rng, 40, 0.9 * 6, chain[0])
    res = ITERATIVE[name](chain, targets, tol=1e-3, max_iter=400)
    assert res.joints.shape == (40, 7, 3)
    assert res.iterations.shape == res.error.shape == res.converged.shape == (40,)
    np.testing.assert_allclose(bone_lengths(res.joints), np.ones((40, 6)), rtol=1e-6)
    np.testing.assert_array_equal(res.joints[:, 0], np.broadcast_to(chain[0], (40, 3)))
    np.testing.assert_allclose(res.error, np.linalg.norm(res.joints[:, -1] - targets, axis=-1))
    assert np.all(res.error[res.converged] <= 1e-3)
    assert res.converged.mean() >= 0.9
    assert np.all(res.iterations <= 400)
    assert np.all(res.iterations[~res.converged] == 400)  # only the cap stops an unconverged item


@pytest.mark.parametrize("name", list(ITERATIVE))
def test_unreachable_gives_straight_chain_toward_target(name: str) -> None:
    rng = np.random.default_rng(5)
    chains = random_chain(rng, 5, (8,))
    total = bone_lengths(chains).sum(-1)
    targets = chains[:, 0] + unit(rng.normal(size=(8, 3))) * (total * rng.uniform(1.01, 3.0, 8))[:, None]
    res = ITERATIVE[name](chains, targets)
    assert_straight_toward(res.joints, targets)
    np.testing.assert_allclose(bone_lengths(res.joints), bone_lengths(chains), rtol=1e-9)
    np.testing.assert_allclose(res.error, np.linalg.norm(targets - chains[:, 0], axis=-1) - total, rtol=1e-9)
    assert not res.converged.any()


@pytest.mark.parametrize("name", list(ITERATIVE))
def test_degenerate_targets_finite(name: str) -> None:
    """Target at the root, at a joint, and on the chain's own line: finite poses, lengths kept."""
    chain = arc_chain(4)
    straight = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0]])
    cases = [
        (chain, chain[0]),
        (chain, chain[2]),
        (chain, chain[-2]),
        (straight, np.array([2.5, 0.0, 0.0])),
        (straight, np.array([-1.0, 0.0, 0.0])),
    ]
    for joints, target in cases:
        res = ITERATIVE[name](joints, target, max_iter=50)
        assert np.all(np.isfinite(res.joints)) and np.isfinite(res.error)
        np.testing.assert_allclose(bone_lengths(res.joints), bone_lengths(joints), rtol=1e-6)


@pytest.mark.parametrize("name", list(ITERATIVE))
def test_batch_dims_and_per_item_independence(name: str) -> None:
    """Leading batch dims broadcast, and an item solved in a batch equals the item solved alone."""
    rng = np.random.default_rng(6)
    chain = arc_chain(5)
    targets = targets_in_ball(rng, 6, 4.5, chain[0]).reshape(2, 3, 3)
    res = ITERATIVE[name](chain, targets, max_iter=60)
    assert res.joints.shape == (2, 3, 6, 3) and res.iterations.shape == (2, 3)
    alone = ITERATIVE[name](chain, targets[1, 2], max_iter=60)
    np.testing.assert_array_equal(alone.joints, res.joints[1, 2])
    assert alone.iterations == res.iterations[1, 2]


def test_already_converged_input_is_untouched() -> None:
    chain = arc_chain(5)
    for name, solve in ITERATIVE.items():
        res = solve(chain, chain[-1] + [0.0, 0.0, 1e-4], tol=1e-3)
        np.testing.assert_array_equal(res.joints, chain, err_msg=name)
        assert res.iterations == 0 and res.converged


chains = st.integers(1, 6).flatmap(
    lambda n: st.tuples(
        hnp.arrays(np.float64, (n + 1, 3), elements=st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)),
        hnp.arrays(np.float64, 3, elements=st.floats(-8.0, 8.0, allow_nan=False, allow_infinity=False)),
    )
)


@settings(max_examples=60, deadline=None)
@given(case=chains, name=st.sampled_from(list(ITERATIVE)))
def test_property_finite_lengths_deterministic(case, name: str) -> None:
    joints, target = case
    assume(np.all(bone_lengths(joints) > 1e-3))
    a = ITERATIVE[name](joints, target, max_iter=30)
    b = ITERATIVE[name](joints, target, max_iter=30)
    assert np.all(np.isfinite(a.joints)) and np.isfinite(a.error)
    np.testing.assert_array_equal(a.joints, b.joints)
    assert a.iterations == b.iterations
    np.testing.assert_allclose(bone_lengths(a.joints), bone_lengths(joints), rtol=1e-6)
    np.testing.assert_array_equal(a.joints[0], joints[0])


# --------------------------------------------------------------------------------------------------
# FABRIK specifics


def test_fabrik_scalar_and_batched_paths_agree_bitwise() -> None:
    """A single chain takes the scalar kernel, a batch the numpy one (with a scalar tail): same bits."""
    rng = np.random.default_rng(7)
    chain = arc_chain(10)
    targets = targets_in_ball(rng, 300, 10.0, chain[0])
    batched = ik_reference.fabrik(chain, targets, tol=1e-3)
    for k in range(0, 300, 23):
        alone = ik_reference.fabrik(chain, targets[k], tol=1e-3)
        np.testing.assert_array_equal(alone.joints, batched.joints[k])
        assert alone.iterations == batched.iterations[k]
        assert alone.error == batched.error[k]


def test_fabrik_coincident_joint_fallback_matches_in_both_paths() -> None:
    """Target exactly on the last-but-one joint makes a zero-length line in the first pass."""
    chain = arc_chain(4)
    target = chain[-2].copy()
    alone = ik_reference.fabrik(chain, target, max_iter=5)
    pair = ik_reference.fabrik(np.stack([chain, chain]), np.stack([target, target + 10.0]), max_iter=5)
    assert np.all(np.isfinite(alone.joints))
    np.testing.assert_array_equal(alone.joints, pair.joints[0])
    np.testing.assert_allclose(bone_lengths(alone.joints), bone_lengths(chain), rtol=1e-9)


def test_fabrik_lengths_override() -> None:
    chain = arc_chain(4)
    lengths = np.array([0.5, 1.0, 1.5, 2.0])
    res = ik_reference.fabrik(chain, np.array([2.0, 2.0, 1.0]), lengths=lengths, tol=1e-6, max_iter=500)
    np.testing.assert_allclose(bone_lengths(res.joints), lengths, rtol=1e-9)
    assert res.converged


def test_fabrik_iterations_grow_as_tolerance_shrinks() -> None:
    rng = np.random.default_rng(8)
    chain = arc_chain(10)
    targets = targets_in_ball(rng, 100, 9.0, chain[0])
    coarse = ik_reference.fabrik(chain, targets, tol=1e-2)
    fine = ik_reference.fabrik(chain, targets, tol=1e-4, max_iter=1000)
    assert np.all(fine.iterations >= coarse.iterations)
    assert fine.converged.all() and np.all(fine.error <= 1e-4)


# --------------------------------------------------------------------------------------------------
# CCD limits and hinges


def bend_angles(joints: np.ndarray, ref: np.ndarray) -> np.ndarray:
    bones = np.diff(joints, axis=-2)
    parents = np.concatenate([ref[..., None, :], bones[..., :-1, :]], axis=-2)
    cross = np.linalg.norm(np.cross(parents, bones), axis=-1)
    return np.arctan2(cross, np.sum(parents * bones, axis=-1))


def test_ccd_respects_ball_limits_at_every_joint() -> None:
    rng = np.random.default_rng(9)
    chain = arc_chain(6)  # starts within the limits below (0.1 rad bends)
    limits = np.array([np.pi, 0.5, 0.4, 0.3, 0.6, 0.2])
    targets = targets_in_ball(rng, 60, 6.0, chain[0])
    res = ik_reference.ccd(chain, targets, angle_limits=limits, max_iter=80)
    ref = chain[1] - chain[0]
    angles = bend_angles(res.joints, np.broadcast_to(ref, (60, 3)))
    assert np.all(angles <= limits + 1e-9)
    np.testing.assert_allclose(bone_lengths(res.joints), 1.0, rtol=1e-9)
    free = ik_reference.ccd(chain, targets, max_iter=80)
    assert np.any(bend_angles(free.joints, np.broadcast_to(ref, (60, 3))) > limits + 0.05)


def test_ccd_min_angles_and_projection_of_the_input_pose() -> None:
    """A straight input violates a minimum bend: it is projected first, then kept inside."""
    rng = np.random.default_rng(10)
    straight = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0]])
    lo, hi = np.array([0.0, 0.2, 0.2, 0.2]), np.array([np.pi, 0.8, 0.8, 0.8])
    targets = targets_in_ball(rng, 30, 3.5, straight[0])
    res = ik_reference.ccd(straight, targets, angle_limits=hi, min_angles=lo, max_iter=60)
    angles = bend_angles(res.joints, np.broadcast_to([1.0, 0.0, 0.0], (30, 3)))
    assert np.all(angles >= lo - 1e-9) and np.all(angles <= hi + 1e-9)


def test_ccd_hinge_keeps_plane_and_signed_limits() -> None:
    """Hinges about z on a chain in the xy plane: it stays planar; a knee range [0, 2.4] holds."""
    rng = np.random.default_rng(11)
    chain = arc_chain(4)
    axes = np.broadcast_to([0.0, 0.0, 1.0], (4, 3))
    targets = targets_in_ball(rng, 40, 4.0, chain[0])
    targets[:, 2] = 0.0
    lo = np.array([-np.pi, 0.0, 0.0, 0.0])
    hi = np.array([np.pi, 2.4, 2.4, 2.4])
    res = ik_reference.ccd(chain, targets, hinge_axes=axes, angle_limits=hi, min_angles=lo, max_iter=200)
    assert np.max(np.abs(res.joints[..., 2])) < 1e-12
    bones = np.diff(res.joints, axis=-2)
    parents = np.concatenate([np.broadcast_to(chain[1] - chain[0], (40, 1, 3)), bones[:, :-1]], axis=1)
    signed = np.arctan2(np.cross(parents, bones)[..., 2], np.sum(parents * bones, axis=-1))
    assert np.all(signed >= lo - 1e-9) and np.all(signed <= hi + 1e-9)
    assert res.converged.mean() > 0.5


def test_ccd_hinge_axes_turn_with_the_bones_above() -> None:
    """Root hinge about z, second hinge about x in the input pose: after the root turns by α about z,
    the second axis is Rz(α)·x, so bone 1 keeps its angle to that turned axis."""
    chain = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    axes = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    res = ik_reference.ccd(chain, np.array([0.3, 1.2, 0.6]), hinge_axes=axes, max_iter=50)
    b0, b1 = np.diff(res.joints, axis=0)
    assert abs(b0[2]) < 1e-12  # bone 0 only turned about z
    alpha = np.arctan2(b0[1], b0[0])
    turned_x = np.array([np.cos(alpha), np.sin(alpha), 0.0])
    np.testing.assert_allclose(b1 @ turned_x, (chain[2] - chain[1]) @ axes[1], atol=1e-12)
    assert abs(b1 @ np.array([1.0, 0.0, 0.0])) > 0.05  # and the axis really did turn away from x


def test_ccd_hinge_out_of_plane_target_stays_planar() -> None:
    chain = arc_chain(3)
    res = ik_reference.ccd(chain, np.array([1.0, 1.0, 2.0]), hinge_axes=np.array([0.0, 0.0, 1.0]), max_iter=50)
    assert np.max(np.abs(res.joints[:, 2])) < 1e-12
    assert not res.converged


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    hinge=st.booleans(),
    limit=st.floats(0.0, np.pi),
    low=st.floats(0.0, 1.0),
)
@example(seed=126, n=5, hinge=True, limit=np.pi, low=1.0)  # a hinge range [0, π] with a joint folded back at π
def test_ccd_property_limits_hold_for_any_chain(seed: int, n: int, hinge: bool, limit: float, low: float) -> None:
    """Any start pose (projected first), any limits: every joint's bend is inside them afterwards."""
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    target = rng.normal(scale=2.0, size=3)
    hi = np.full(n, limit)
    if hinge:
        # one random axis shared by all joints and a chain in its plane: the axes then stay fixed,
        # so the signed hinge angles of the output can be measured independently
        axis = unit(rng.normal(size=3))
        flat = chain - np.outer((chain - chain[0]) @ axis, axis)
        chain = chain[0] + (flat - chain[0]) / bone_lengths(flat).max()  # keep bones away from 0
        assume(np.all(bone_lengths(chain) > 1e-3))
        lo = -hi + low * hi  # a range not symmetric about 0
        res = ik_reference.ccd(chain, target, angle_limits=hi, min_angles=lo, hinge_axes=axis, max_iter=20)
        bones = np.diff(res.joints, axis=0)
        parents = np.vstack([chain[1] - chain[0], bones[:-1]])
        signed = np.arctan2(np.cross(parents, bones) @ axis, np.sum(parents * bones, axis=-1))
        # measured in the turn centred on the range: where it ends at ±π, a joint at that limit (folded
        # back on its parent) is at atan2's cut, and the rounding of its cross product picks -π or π
        mid = 0.5 * (lo + hi)
        signed = mid + np.arctan2(np.sin(signed - mid), np.cos(signed - mid))
        assert np.all(signed >= lo - 1e-9) and np.all(signed <= hi + 1e-9)
        assert np.max(np.abs((res.joints - chain[0]) @ axis)) < 1e-9
    else:
        lo = np.full(n, low * limit)
        res = ik_reference.ccd(chain, target, angle_limits=hi, min_angles=lo, max_iter=20)
        angles = bend_angles(res.joints, chain[1] - chain[0])
        assert np.all(angles >= lo - 1e-9) and np.all(angles <= hi + 1e-9)
    assert np.all(np.isfinite(res.joints))
    np.testing.assert_allclose(bone_lengths(res.joints), bone_lengths(chain), rtol=1e-9)


# --------------------------------------------------------------------------------------------------
# validation


GOOD = arc_chain(3)


@pytest.mark.parametrize("name", list(ITERATIVE))
@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"joints": np.where(np.arange(12).reshape(4, 3) == 4, np.nan, GOOD)}, "joints"),
        ({"joints": np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]])}, "joints"),
        ({"joints": np.zeros((1, 3))}, "joints"),
        ({"joints": np.zeros((3, 2))}, "joints"),
        ({"target": np.array([np.inf, 0.0, 0.0])}, "target"),
        ({"target": np.zeros(2)}, "target"),
        ({"tol": 0.0}, "tol"),
        ({"tol": -1e-3}, "tol"),
        ({"tol": np.nan}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"max_iter": 2.5}, "max_iter"),
    ],
)
def test_invalid_input_names_parameter(name: str, kwargs: dict, word: str) -> None:
    args = {"joints": GOOD, "target": np.array([1.0, 1.0, 0.0])} | kwargs
    with pytest.raises(ValueError, match=word):
        ITERATIVE[name](**args)


@pytest.mark.parametrize(
    ("call", "word"),
    [
        (lambda: ik_reference.fabrik(GOOD, [1.0, 1, 0], lengths=[1.0, 0.0, 1.0]), "lengths"),
        (lambda: ik_reference.fabrik(GOOD, [1.0, 1, 0], lengths=[1.0, 1.0]), "lengths"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], angle_limits=-0.1), "angle_limits"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], angle_limits=[0.1, 4.0, 0.1]), "angle_limits"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], angle_limits=[0.1, 0.1]), "angle_limits"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], angle_limits=0.5, min_angles=0.6), "min_angles"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], hinge_axes=np.zeros(3)), "hinge_axes"),
        (lambda: ik_reference.ccd(GOOD, [1.0, 1, 0], hinge_axes=np.ones((2, 3))), "hinge_axes"),
        (lambda: ik_reference.dls(GOOD, [1.0, 1, 0], damping=0.0), "damping"),
        (lambda: ik_reference.svd_dls(GOOD, [1.0, 1, 0], max_angle=-1.0), "max_angle"),
        (lambda: ik.two_bone_ik([0.0, 0, 0], [0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0.0, 1, 0]), "mid"),
        (lambda: ik.two_bone_ik([0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0.0, 1, 0]), "end"),
        (lambda: ik.two_bone_ik([0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [np.nan, 1, 0], [0.0, 1, 0]), "target"),
        (lambda: ik.two_bone_ik([0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [1.0, 1, 0], [0.0, 1]), "pole"),
    ],
)
def test_invalid_specific_parameters(call, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        call()
