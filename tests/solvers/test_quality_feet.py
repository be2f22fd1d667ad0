"""Feet metrics on constructed cases with known answers: slide, penetration, knee, ankle, CoM support."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import ConvexHull, Delaunay
from scipy.spatial.transform import Rotation

from solvers.quality.feet import (
    CONTACT_HEIGHT,
    SEGMENT_MASS_SHARES,
    ankle_angles,
    centre_of_mass,
    com_outside_support,
    feet_report,
    foot_points,
    foot_slide,
    foot_slide_spans,
    ground_penetration,
    knee_flexion,
    plant_spans,
    sole_positions,
    support_distance,
)
from solvers.rig import Pose, forward_kinematics, identity_quats
from solvers.scene.fighter_rig import FIGHTER_HEIGHT, fighter_rig

RIG = fighter_rig()
B = RIG.bone_count


def posed(frames: int = 1, quats: dict[str, np.ndarray] | None = None, root: np.ndarray | None = None) -> Pose:
    """FK of the fighter: identity keys but the given local quats (w, x, y, z) and root locations (F, 3)."""
    q = identity_quats(frames, bones=B)
    for name, value in (quats or {}).items():
        q[:, RIG.index(name)] = value
    loc = np.zeros((frames, B, 3))
    if root is not None:
        loc[:, RIG.index("root")] = np.asarray(root, float) @ RIG.rest_rotations[RIG.index("root")]  # into its frame
    return forward_kinematics(RIG, q, loc)


def about(axis: str, degrees: float) -> np.ndarray:
    xyzw = Rotation.from_euler(axis, degrees, degrees=True).as_quat()
    return xyzw[[3, 0, 1, 2]]


# --------------------------------------------------------------------------------------------------
# slide


def test_a_foot_sliding_one_centimetre_reports_one_centimetre() -> None:
    frames = 11
    points = np.zeros((frames, 2, 3, 3))
    points[:, :, :, 0] = np.arange(3) * 0.05  # three contact points per foot on the ground
    points[:, 0, :, 0] += np.linspace(0.0, 0.01, frames)[:, None]  # the left foot drifts 1 cm along x
    planted = np.ones((frames, 2), dtype=bool)
    assert foot_slide(points, planted) == pytest.approx(0.01, abs=1e-15)
    spans = foot_slide_spans(points, planted)
    assert [(s.foot, s.start, s.stop) for s in spans] == [(0, 0, frames), (1, 0, frames)]
    assert spans[0].slide == pytest.approx(0.01, abs=1e-15) and spans[1].slide == 0.0


def test_a_posed_rig_sliding_one_centimetre_reports_it() -> None:
    frames = 5
    root = np.zeros((frames, 3))
    root[:, 0] = np.linspace(0.0, 0.01, frames)
    pose = posed(frames, root=root)
    soles = sole_positions(RIG, pose)
    assert foot_slide(soles, np.ones((frames, 2), dtype=bool)) == pytest.approx(0.01, abs=1e-12)


def test_a_step_between_plants_is_not_a_slide() -> None:
    frames = 9
    points = np.zeros((frames, 2, 1, 3))
    points[4:, 0, 0, 1] = -0.4  # the left foot stepped 40 cm while frames 3–4 were in the air
    planted = np.ones((frames, 2), dtype=bool)
    planted[3:5, 0] = False
    assert foot_slide(points, planted) == 0.0
    assert plant_spans(planted[:, 0]) == [(0, 3), (5, 9)]
    planted[:, 0] = True  # the same motion while "planted" is a 40 cm slide
    assert foot_slide(points, planted) == pytest.approx(0.4)


def test_a_lifting_heel_does_not_count_as_sliding() -> None:
    frames = 4
    points = np.zeros((frames, 2, 2, 3))  # point 0: the heel, point 1: the ball
    points[:, 0, 0, 2] = [0.0, 0.003, 0.02, 0.05]  # the heel rises off the ground ...
    points[:, 0, 0, 1] = [0.0, 0.001, 0.015, 0.02]  # ... moving as it turns about the ball
    planted = np.ones((frames, 2), dtype=bool)
    assert CONTACT_HEIGHT == 0.005
    assert foot_slide(points, planted) == pytest.approx(0.001)  # only while it still touched (frame 1)
    assert foot_slide(points, planted, in_contact=np.zeros((frames, 2, 2), bool)) == 0.0


def pivoting_sole(yaws: np.ndarray, heel_up: np.ndarray, drift: np.ndarray | None = None) -> np.ndarray:
    """Sole points (F, 2, 5, 3) of a left foot turning by ``yaws`` about its ball's centre (moved by
    ``drift`` (F, 2)), its heel 3 cm up where ``heel_up``; the right foot stands still."""
    local = np.array([[-0.03, 0.17], [0.03, 0.17], [-0.04, 0.0], [0.04, 0.0], [0.0, -0.07]])  # heel ×2, ball ×2, toe
    frames = len(yaws)
    points = np.zeros((frames, 2, 5, 3))
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    points[:, 0, :, 0] = c * local[:, 0] - s * local[:, 1]
    points[:, 0, :, 1] = s * local[:, 0] + c * local[:, 1]
    if drift is not None:
        points[:, 0, :, :2] += drift[:, None, :]
    points[:, 0, :2, 2] = np.where(heel_up, 0.03, 0.0)[:, None]
    points[:, 1, :, :2] = local + [0.19, 0.0]
    return points


def test_a_foot_turning_on_its_ball_with_the_heel_up_is_not_a_slide() -> None:
    """Issue 16's pivot: flat, heel up and turned 90° on the ball, flat again; only the ball's centre must hold."""
    frames = 20
    yaws = np.radians(np.clip(np.arange(frames) - 5, 0, 9) * 10.0)  # turns over frames 6–14
    heel_up = (np.arange(frames) >= 5) & (np.arange(frames) < 15)
    planted = np.ones((frames, 2), dtype=bool)
    points = pivoting_sole(yaws, heel_up)
    assert foot_slide(points, planted, turn_on_ball=True) == pytest.approx(0.0, abs=1e-12)
    assert foot_slide(points, planted) > 0.1  # point by point, the turned ball and toe points moved
    flat = pivoting_sole(yaws, np.zeros(frames, bool))  # the same turn with the heel down drags the sole
    assert foot_slide(flat, planted, turn_on_ball=True) > 0.1
    drift = np.zeros((frames, 2))
    drift[5:, 0] = np.linspace(0.0, 0.01, frames - 5)  # the ball itself wanders 1 cm while it turns
    assert foot_slide(pivoting_sole(yaws, heel_up, drift), planted, turn_on_ball=True) == pytest.approx(0.01, abs=1e-12)
    flicker = (np.arange(frames) % 3 == 0) & (np.arange(frames) > 0)  # a flat swivel, the heel 6 mm up at times
    swivel = pivoting_sole(yaws, np.zeros(frames, bool))
    swivel[flicker, 0, :2, 2] = 0.006
    assert foot_slide(swivel, planted, turn_on_ball=True) > 0.1  # ... still slides: the heel is not up
    with pytest.raises(ValueError, match="sole_positions' five"):
        foot_slide(points[:, :, :3], planted, turn_on_ball=True)


def test_slide_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match=r"points must be \(F, 2, P, 3\) and planted \(F, 2\)"):
        foot_slide(np.zeros((4, 2, 3)), np.ones((4, 2), bool))
    with pytest.raises(ValueError, match="points must be"):
        foot_slide(np.zeros((4, 2, 5, 3)), np.ones((3, 2), bool))


# --------------------------------------------------------------------------------------------------
# ground penetration


def test_the_rest_pose_stands_on_the_ground_and_a_sunk_one_is_measured() -> None:
    rest = posed()
    soles = sole_positions(RIG, rest)
    np.testing.assert_allclose(soles[..., 2], 0.0, atol=1e-15)  # the sole points are the rest feet on z = 0
    assert ground_penetration(foot_points(RIG, rest)) == pytest.approx(0.0, abs=1e-15)
    sunk = posed(1, root=np.array([[0.0, 0.0, -0.02]]))
    assert ground_penetration(foot_points(RIG, sunk)) == pytest.approx(0.02, abs=1e-12)
    toe_down = posed(1, quats={"ball_l": about("x", -30.0)})  # toes down through the floor (local X is the right)
    depth = ground_penetration(foot_points(RIG, toe_down))
    assert depth == pytest.approx(RIG.lengths[RIG.index("ball_l")] * math.sin(math.radians(30.0)), abs=0.01)


# --------------------------------------------------------------------------------------------------
# knee and ankle


@pytest.mark.parametrize("degrees", [-10.0, 0.0, 35.0, 120.0])
def test_knee_flexion_is_signed_about_the_hinge(degrees: float) -> None:
    pose = posed(quats={"calf_l": about("x", degrees)})  # + about local X is flexion on the fighter
    flex, off = knee_flexion(RIG, pose)
    assert flex[0, 0] == pytest.approx(degrees, abs=1e-9)  # a knee bent 10° backwards reports −10°
    assert flex[0, 1] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(off, 0.0, atol=1e-9)


def test_a_knee_bent_sideways_is_off_its_hinge() -> None:
    pose = posed(quats={"calf_r": about("z", 12.0)})
    _, off = knee_flexion(RIG, pose)
    assert off[0, 1] == pytest.approx(12.0, abs=1e-6)


def test_ankle_flexion_and_its_off_axis_part() -> None:
    """The feet's local X points to the character's right (rest Z up), so − about it turns the toes down."""
    plantar = posed(quats={"foot_l": about("x", -20.0)})  # toes down: plantarflexion
    flex, off = ankle_angles(RIG, plantar)
    assert flex[0, 0] == pytest.approx(20.0, abs=1e-9) and off[0, 0] == pytest.approx(0.0, abs=1e-9)
    dorsi = posed(quats={"foot_r": about("x", 30.0)})
    flex, _ = ankle_angles(RIG, dorsi)
    assert flex[0, 1] == pytest.approx(-30.0, abs=1e-9)
    # inversion: a turn about the foot's own long axis (its local Y) is all off-axis
    inverted = posed(quats={"foot_l": about("y", 15.0)})
    flex, off = ankle_angles(RIG, inverted)
    assert flex[0, 0] == pytest.approx(0.0, abs=1e-9) and off[0, 0] == pytest.approx(15.0, abs=1e-9)


def test_joint_angles_follow_the_parent_not_the_world() -> None:
    """Turning the whole fighter changes no joint angle."""
    turn = about("z", 70.0)
    pose = posed(quats={"root": turn, "calf_l": about("x", 40.0), "foot_l": about("x", 15.0)})
    assert knee_flexion(RIG, pose)[0][0, 0] == pytest.approx(40.0, abs=1e-9)
    assert ankle_angles(RIG, pose)[0][0, 0] == pytest.approx(-15.0, abs=1e-9)


# --------------------------------------------------------------------------------------------------
# centre of mass and support


def test_segment_shares_sum_to_one_and_the_rest_com_is_central() -> None:
    assert sum(SEGMENT_MASS_SHARES.values()) == pytest.approx(1.0, abs=1e-12)
    com = centre_of_mass(RIG, posed())[0]
    assert abs(com[0]) < 1e-12  # left/right symmetric
    assert 0.5 * FIGHTER_HEIGHT < com[2] < 0.62 * FIGHTER_HEIGHT  # about 55 % of the height, as measured on people
    shifted = centre_of_mass(RIG, posed(1, root=np.array([[0.1, -0.2, 0.0]])))[0]
    np.testing.assert_allclose(shifted - com, [0.1, -0.2, 0.0], atol=1e-12)


def test_support_distance_known_answers() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    queries = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [-1.0, -1.0], [1.0, 0.3], [0.5, -0.25]])
    got = support_distance(queries, np.broadcast_to(square, (len(queries), 4, 2)))
    np.testing.assert_allclose(got, [0.0, 1.0, math.sqrt(2.0), math.sqrt(2.0), 0.0, 0.25], atol=1e-12)
    mask = np.array([True, True, False, False])  # only the bottom edge supports
    assert support_distance(np.array([0.5, 0.5]), square, mask) == pytest.approx(0.5)
    one = np.array([True, False, False, False])
    assert support_distance(np.array([3.0, 4.0]), square, one) == pytest.approx(5.0)
    assert support_distance(np.array([0.5, 0.5]), square, np.zeros(4, bool)) == np.inf


def _reference_distance(q: np.ndarray, pts: np.ndarray) -> float:
    """Brute force: 0 inside the hull (Delaunay), else the distance to the nearest hull edge."""
    try:
        hull = ConvexHull(pts)
    except Exception:  # degenerate (collinear or repeated points): the nearest segment between any two
        segs = [(pts[i], pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts))]
        return min(_segment_distance(q, a, b) for a, b in segs) if segs else float(np.linalg.norm(q - pts[0]))
    if Delaunay(pts[hull.vertices]).find_simplex(q) >= 0:
        return 0.0
    v = pts[hull.vertices]
    return min(_segment_distance(q, v[i], v[(i + 1) % len(v)]) for i in range(len(v)))


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if ab @ ab == 0 else float(np.clip((q - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(q - (a + t * ab)))


@settings(max_examples=60, deadline=None)
@given(
    pts=hnp.arrays(np.float64, st.tuples(st.integers(1, 10), st.just(2)), elements=st.floats(-1.0, 1.0)),
    q=hnp.arrays(np.float64, (2,), elements=st.floats(-2.0, 2.0)),
)
def test_support_distance_matches_a_brute_force_hull(pts: np.ndarray, q: np.ndarray) -> None:
    got = float(support_distance(q, pts))
    assert got == pytest.approx(_reference_distance(q, pts), abs=1e-9)


def test_com_over_one_foot_and_over_both() -> None:
    rest = posed()
    both = np.ones((1, 2), dtype=bool)
    assert com_outside_support(RIG, rest, both)[0] == 0.0
    right_only = np.array([[False, True]])
    soles = sole_positions(RIG, rest)[0, 1, :, :2]
    com = centre_of_mass(RIG, rest)[0, :2]
    assert com_outside_support(RIG, rest, right_only)[0] == pytest.approx(_reference_distance(com, soles), abs=1e-12)
    assert com_outside_support(RIG, rest, right_only)[0] > 0.04  # the CoM is between the feet
    assert com_outside_support(RIG, rest, np.zeros((1, 2), bool))[0] == np.inf


def test_the_rest_pose_passes_every_threshold() -> None:
    report = feet_report(RIG, posed(3), np.ones((3, 2), dtype=bool))
    assert all(report.passed.values()), report
    assert report.knee_min == pytest.approx(0.0, abs=1e-9) and report.com_stance == 0.0


def test_a_hyperextended_knee_fails_its_threshold() -> None:
    report = feet_report(RIG, posed(quats={"calf_l": about("x", -10.0)}), np.ones((1, 2), dtype=bool))
    assert report.knee_min == pytest.approx(-10.0, abs=1e-9)
    assert not report.passed["knee"]
