"""Hand trajectory (section 3.3): formulas 3.1–3.3, the nine steps, phase timing, C¹ continuity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.params import StrikeParams, Target, Weapon
from solvers.phases import phase_frames
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike
from solvers.trajectory import (
    AimTarget,
    ArmSetup,
    BodyCylinder,
    around_body,
    body_push,
    build_strike_curve,
    construction_basis,
    end_point,
    end_point_height,
    hand_trajectory,
    middle_offset,
    middle_point,
    segment_angle,
    segment_length,
    spline_through,
    start_offset,
    strike_progress,
    sweep_angle,
    to_plane,
    windup_point,
)

RIG = fighter_rig()


def strike_at(angle: float = 0.0, distance: float = 1.65, **kw):
    base = (distance * math.sin(math.radians(angle)), -distance * math.cos(math.radians(angle)), 0.0)
    return plan_strike(RIG, Weapon(), Target(position=base), np.eye(4), StrikeParams(**kw))


# --------------------------------------------------------------------------------------------------
# formulas


def test_formula_3_1_start_offset() -> None:
    assert start_offset(0.5, 1.2, 0.8) == pytest.approx(0.48)  # Sp = i·r·q
    assert start_offset(0.5, 1.2, 0.0) == 0.0  # no quality, no wind-up


def test_formula_3_2_end_point_height() -> None:
    assert end_point_height(0.9, 1.0) == pytest.approx(0.45)  # Ep = h·k/2
    assert end_point_height(0.9, -2.0) == pytest.approx(-0.9)  # k = −2: the capsule's foot
    assert end_point_height(0.9, 2.0) == pytest.approx(0.9)  # k = 2: its top


def test_formula_3_3_middle_offset_uses_s_and_tan() -> None:
    assert middle_offset(0.8, 45.0) == pytest.approx(0.4)  # Mp = s·tan(α)/2
    assert middle_offset(1.0, 30.0) == pytest.approx(math.tan(math.radians(30)) / 2)
    assert middle_offset(1.0, -30.0) == pytest.approx(-middle_offset(1.0, 30.0))
    assert middle_offset(1.0, 30.0) != pytest.approx(math.sin(math.radians(30)) / 2)  # not chapter 4's typo


# --------------------------------------------------------------------------------------------------
# the nine steps


def test_nine_steps_literally_in_the_level_case() -> None:
    """Level A, B and tilt 0: the 3D construction is the thesis's 2D one rotated by the step-4 angle."""
    a = np.array([0.3, -0.2, 1.2])
    b = np.array([0.1, -0.7, 1.2])
    alpha, sp = 35.0, 0.4
    s = segment_length(a, b)  # step 3
    assert s == pytest.approx(np.hypot(0.2, 0.5))
    theta = segment_angle(a, b)  # step 4
    assert theta == pytest.approx(math.degrees(math.atan2(-0.5, -0.2)))
    axis = np.array([0.0, 0.0, 0.0])
    basis = construction_basis(a, b, 0.0, axis)
    np.testing.assert_allclose(to_plane(b, a, basis), [s, 0.0, 0.0], atol=1e-12)  # step 5: B at A + |AB| along X
    c2 = middle_point(s, alpha)  # step 6
    assert c2[1] == pytest.approx(s * math.tan(math.radians(alpha)) / 2)
    # by hand: rotate (x, y) by θ about A; the bulge side is the one away from the body axis
    t = math.radians(theta)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    sign = 1.0 if basis[:2, 1] @ (rot @ [0.0, 1.0]) > 0 else -1.0
    c_hand = a[:2] + rot @ np.array([s / 2, sign * c2[1]])
    curve = build_strike_curve(a, b, alpha, sp, np.array([0.0, 1.0, 0.0]), 0.0, axis)
    np.testing.assert_allclose(curve.c[:2], c_hand, atol=1e-12)
    assert curve.c[2] == pytest.approx(1.2)
    # away from the body axis: C is farther from it than the chord's middle
    assert np.linalg.norm(curve.c[:2]) > np.linalg.norm(0.5 * (a + b)[:2])
    np.testing.assert_allclose(curve.b, b, atol=1e-12)  # step 9 brings B back exactly
    np.testing.assert_allclose(curve.a1, a + sp * np.array([0.0, 1.0, 0.0]), atol=1e-12)  # step 7, formula 3.1
    np.testing.assert_allclose(windup_point(np.array([0.0, 3.0, 4.0]), 0.5), [0.0, 0.3, 0.4])
    # step 8: the spline passes through A¹, C and B
    for point, u in ((curve.a1, 0.0), (curve.b, 1.0)):
        np.testing.assert_allclose(curve(np.array(u)), point, atol=1e-12)
    knots = curve.plane_spline.x
    np.testing.assert_allclose(curve(knots[1]), curve.c, atol=1e-12)


def test_tilt_turns_the_bulge_upward() -> None:
    a, b = np.array([-0.3, -0.3, 1.2]), np.array([-0.1, -0.7, 1.3])
    level = construction_basis(a, b, 0.0, np.zeros(3))
    up = construction_basis(a, b, 90.0, np.zeros(3))
    assert abs(level[2, 1]) < 0.2  # the level bulge is nearly horizontal
    assert up[2, 1] > 0.95  # tilted 90°: C bulges upward
    for basis in (level, up):
        np.testing.assert_allclose(basis.T @ basis, np.eye(3), atol=1e-12)
        assert np.linalg.det(basis) == pytest.approx(1.0)


def test_spline_through_three_points() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.0], [1.0, 0.0, 0.2]])
    sp = spline_through(*pts)
    np.testing.assert_allclose(sp(sp.x), pts, atol=1e-12)


def test_end_point_on_the_line_to_the_aim() -> None:
    shoulder = np.array([-0.17, 0.0, 1.4])
    base = np.array([0.0, -1.8, 0.0])
    b, e, short = end_point(shoulder, base, 0.9, 1.0, 0.3, 1.0, 0.2, 0.53)
    assert e[2] == pytest.approx(0.9 + 0.45)  # formula 3.2 above the capsule centre
    assert np.linalg.norm((e - base)[:2]) == pytest.approx(0.3)  # on the capsule's surface
    u = (e - shoulder) / np.linalg.norm(e - shoulder)
    np.testing.assert_allclose(np.cross(b - shoulder, u), 0.0, atol=1e-12)
    assert np.linalg.norm(e - b) == pytest.approx(1.0) and short == 0.0  # the weapon's reach short of E
    far = end_point(shoulder, base - [0.0, 2.0, 0.0], 0.9, 1.0, 0.3, 1.0, 0.2, 0.53)
    assert np.linalg.norm(far[0] - shoulder) == pytest.approx(0.53) and far[2] > 0.0


# --------------------------------------------------------------------------------------------------
# timing


def test_phase_frames_quantise_cumulatively() -> None:
    ph = phase_frames(StrikeParams(fps=30.0, windup_time=0.45, strike_time=0.3, follow_time=0.25, recovery_time=0.6))
    assert (ph.windup_start, ph.strike_start, ph.impact, ph.follow_end, ph.recovery_end) == (0, 14, 22, 30, 48)
    assert ph.frame_count == 49
    fast = phase_frames(StrikeParams(fps=24.0, windup_time=0.1, strike_time=0.08, follow_time=0.05))
    gaps = np.diff([fast.windup_start, fast.strike_start, fast.impact, fast.follow_end])
    assert np.all(gaps >= 2)
    held = phase_frames(StrikeParams(return_to_stance=False))
    assert held.recovery_end == held.follow_end


def test_strike_progress_peaks_near_the_impact() -> None:
    tau = np.linspace(0.0, 1.0, 1001)
    s, rate = strike_progress(tau)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0) and rate[0] == 0.0
    assert np.all(np.diff(s) > 0)
    assert tau[np.argmax(rate)] == pytest.approx(0.9, abs=1e-3)
    assert rate[-1] > 0.95 * rate.max()  # still near top speed at the impact


def test_sweep_angle_starts_at_the_rate_and_ends_at_rest() -> None:
    for rate, total in ((1.0, 1.0), (5.0, 1.0)):
        tau = np.linspace(0.0, 1.0, 2001)
        phi = sweep_angle(tau, rate, total)
        d = np.gradient(phi, tau)
        assert phi[-1] == pytest.approx(total) and phi[0] == 0.0
        assert d[0] == pytest.approx(rate, rel=2e-2) and abs(d[-1]) < 2e-2
        assert np.all(np.diff(phi) >= -1e-12)  # never turns back


def _continuity(strike) -> tuple[float, float, float]:
    """Largest position and velocity jumps across the phase boundaries, and the top speed."""
    f = strike.trajectory.position_at
    eps = 1e-6
    times = np.array(list(strike.phases.values()), float) / strike.fps
    worst_p = worst_v = 0.0
    for t in times[1:-1]:
        left = f(np.array([t - 2 * eps, t - eps]))
        right = f(np.array([t, t + eps]))
        worst_p = max(worst_p, float(np.linalg.norm(right[0] - left[1])))
        v_left = (left[1] - left[0]) / eps
        v_right = (right[1] - right[0]) / eps
        worst_v = max(worst_v, float(np.linalg.norm(v_right - v_left)))
    top = float(np.linalg.norm(strike.trajectory.velocities, axis=1).max())
    return worst_p, worst_v, top


@pytest.mark.parametrize("kind", ["side_swing", "overhead"])
@pytest.mark.parametrize("angle", [0.0, 45.0, -50.0])
def test_path_is_continuous_in_position_and_velocity(kind: str, angle: float) -> None:
    s = strike_at(angle, strike_type=kind)
    jump_p, jump_v, top = _continuity(s)
    assert jump_p < 1e-4
    assert jump_v < 0.01 * top  # a velocity kink would be of the order of the speed itself
    np.testing.assert_allclose(s.trajectory.positions[0], s.trajectory.positions[-1], atol=1e-12)  # recovery


def test_the_arm_keeps_going_past_the_impact() -> None:
    s = strike_at(0.0)
    ph = s.phases
    speed = np.linalg.norm(s.trajectory.velocities, axis=1)
    assert speed[ph["impact"]] > 0.7 * speed.max()
    strike_speeds = speed[ph["strike_start"] : ph["follow_end"] + 1]
    peak = ph["strike_start"] + int(np.argmax(strike_speeds))
    assert ph["impact"] - 3 <= peak <= ph["impact"] + 1  # fastest around the impact
    assert np.linalg.norm(s.trajectory.follow_point - s.trajectory.curve.b) > 0.1
    assert speed[ph["follow_end"]] < 0.05 * speed.max()  # and comes to rest at the follow-through's end


def test_hand_path_samples_the_construction() -> None:
    s = strike_at(0.0)
    tr = s.trajectory
    np.testing.assert_allclose(tr.positions[s.phases["strike_start"]], tr.curve.a1, atol=1e-9)
    np.testing.assert_allclose(tr.positions[s.phases["impact"]], tr.curve.b, atol=1e-9)
    np.testing.assert_allclose(tr.positions[0], tr.curve.a, atol=1e-12)


def test_blow_types_differ_where_they_should() -> None:
    side = strike_at(0.0, strike_type="side_swing").trajectory
    over = strike_at(0.0, strike_type="overhead").trajectory
    shoulder_z = RIG.heads[RIG.index("upperarm_r"), 2]
    assert over.curve.a1[2] > shoulder_z + 0.2  # the overhead winds up above the shoulder ...
    assert over.curve.a1[1] > 0.0  # ... and behind it
    assert abs(side.curve.a1[2] - side.curve.a[2]) < 0.15  # the side swing winds up level ...
    assert side.curve.a1[1] > side.curve.a[1] + 0.2  # ... backward
    assert over.follow_point[2] < over.curve.b[2] - 0.15  # the overhead follows through downward
    impact = phase_frames(StrikeParams()).impact
    assert over.velocities[impact, 2] < -0.5 * np.linalg.norm(over.velocities[impact])  # a downward blow
    chord_mid = 0.5 * (over.curve.a1 + over.curve.b)
    assert over.curve.c[2] > chord_mid[2] + 0.05  # its arc (on A¹B) goes over the top
    assert abs(side.follow_point[2] - side.curve.b[2]) < 0.15  # the side swing stays level


def test_hand_rotations_are_rotations() -> None:
    r = strike_at(30.0).trajectory.rotations
    np.testing.assert_allclose(np.einsum("fji,fjk->fik", r, r), np.broadcast_to(np.eye(3), r.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)


def test_around_body_never_goes_behind() -> None:
    centre = np.zeros(2)
    tau = np.linspace(0.0, 1.0, 101)
    path = around_body(np.array([0.3, 0.1, 1.2]), np.array([-0.3, -0.2, 1.3]), tau, centre)
    assert np.all(path[:, 1] < 0.15)  # round the front, not behind the back (+Y)
    np.testing.assert_allclose(path[[0, -1]], [[0.3, 0.1, 1.2], [-0.3, -0.2, 1.3]], atol=1e-12)


def test_the_wind_up_is_drawn_back_from_where_the_shoulder_has_moved() -> None:
    """A lunge carries the shoulder forward, outward and down during the wind-up: the wind-up is
    measured from the shoulder there, so the hand keeps its distance from it (measured on a lunge, a
    wind-up measured from the frame-0 shoulder brought the hand within 8 cm of it and spun the forearm)."""
    params = StrikeParams(strike_type="side_swing")  # (an overhead's wind-up stays clear of it either way)
    phases = phase_frames(params)
    frames = phases.frame_count
    arm = ArmSetup(0.55, 0.36, 0.5, 0.146, 0.55, 1.0, np.array([0.0, 1.0, 0.0]))
    target = AimTarget(base=np.array([0.0, -1.2, 0.0]), half_height=0.9, radius=0.3)
    body = BodyCylinder(centre=np.zeros(2), radius=0.2, z_range=(0.95, 1.4))
    still = np.tile([-0.17, 0.02, 1.4], (frames, 1))
    x = np.clip(np.arange(frames) / phases.strike_start, 0.0, 1.0)
    moved = still + np.outer(x * x * (3 - 2 * x), [-0.12, -0.05, -0.1])  # carried there by the strike's start
    blow = slice(phases.strike_start - 3, phases.impact + 1)

    def closest(shoulder: np.ndarray) -> float:
        traj = hand_trajectory(params, phases, shoulder, arm, target, body, stepping=True)
        return float(np.linalg.norm(traj.positions - shoulder, axis=1)[blow].min())

    assert closest(moved) > closest(still) - 0.03


def test_body_push_keeps_paths_out_of_the_torso_and_leaves_far_points_alone() -> None:
    pts = np.random.default_rng(2).uniform(-0.6, 0.6, size=(500, 3)) + [0.0, 0.0, 1.2]
    out = body_push(pts, np.zeros(2), 0.2, 0.1, (0.9, 1.5, 0.1))
    inside_band = (pts[:, 2] > 0.9) & (pts[:, 2] < 1.5)
    assert np.all(np.linalg.norm(out[inside_band, :2], axis=1) >= 0.2 - 1e-12)
    far = np.linalg.norm(pts[:, :2], axis=1) >= 0.3
    np.testing.assert_allclose(out[far], pts[far])


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(["side_swing", "overhead"]),
    angle=st.floats(-170.0, 170.0),
    distance=st.floats(0.6, 1.9),
    alpha=st.floats(-75.0, 75.0),
    deviation=st.floats(0.0, 1.5),
    k=st.floats(-2.0, 2.0),
    fps=st.sampled_from([24.0, 30.0, 60.0, 120.0]),
    times=st.tuples(st.floats(0.1, 1.0), st.floats(0.08, 0.6), st.floats(0.05, 0.6), st.floats(0.1, 1.0)),
    side=st.sampled_from(["r", "l"]),
)
def test_any_valid_plan_gives_a_finite_continuous_path(kind, angle, distance, alpha, deviation, k, fps, times, side):
    s = strike_at(
        angle,
        distance,
        strike_type=kind,
        swing_angle=alpha,
        windup_deviation=deviation,
        height_coef=k,
        fps=fps,
        windup_time=times[0],
        strike_time=times[1],
        follow_time=times[2],
        recovery_time=times[3],
        strike_side=side,
    )
    if s.frame_count == 0:
        return
    tr = s.trajectory
    for arr in (tr.positions, tr.velocities, tr.rotations, tr.poles):
        assert np.all(np.isfinite(arr))
    jump_p, jump_v, top = _continuity(s)
    assert jump_p < 1e-4
    assert jump_v < 0.02 * top + 1e-3
