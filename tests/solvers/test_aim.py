"""The chain on the strike and head-aimed blows (solvers.aim): physics guarantees, the aim, determinism."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers import aim
from solvers.aim import (
    AIM_EVALUATIONS,
    AIM_RETRY_EVALUATIONS,
    attach_chain,
    best_aimed_strike,
    plan_aimed_strike,
    simulate_strikes,
    strike_capsules,
)
from solvers.bench.aim_targets import zone_target as bench_zone_target
from solvers.body import target_segment
from solvers.fighter_rig import fighter_rig
from solvers.flail import chain_spec, chain_substeps, head_miss, impact_window_frames
from solvers.frame import transform_rig
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality.chain import LENGTH_ERROR_MAX, chain_length_error, head_body_penetration
from solvers.strike import Strike, plan_strike

FIGHTER = fighter_rig()
WEAPON = Weapon()
SPEC = chain_spec(WEAPON)
TOLERANCE = 0.05


def world(yaw: float = 0.0, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = scale * Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    m[:3, 3] = offset
    return m


def zone_target(params: StrikeParams, share: float, angle: float, half: float, m: np.ndarray) -> Target:
    """The benchmark's target (``solvers.bench.aim_targets``) for the built-in fighter and weapon."""
    return bench_zone_target(FIGHTER, WEAPON, params, share, angle, half, m)


# the grid: (blow, hand, share of the striking zone, angle off the front, target half height, k, placement, footwork)
# shares: 0.1 by the too-close radius, 0.5 the middle, 0.9 by the striking distance; heights (formula 3.2 on
# the 1.8 m target, k = (z - h) / (h / 2)): the knee (0.5 m), the hip (0.95 m), the blow's own k (chest,
# 1.3 m for a side swing, 1.58 m overhead) and the head (1.65 m); -0.4 / 1.3 are past the radii: a step
# back / a lunge first
KNEE, HIP, HEAD = (-0.8 / 0.9, 0.1 / 0.9, 1.5 / 0.9)
GRID = {
    "side-close-front": ("side_swing", "r", 0.1, 0.0, 0.9, None, False, False),
    "side-middle-front": ("side_swing", "r", 0.5, 0.0, 0.9, None, False, False),
    "side-far-front": ("side_swing", "r", 0.9, 0.0, 0.9, None, False, False),
    "side-middle-left": ("side_swing", "r", 0.5, 55.0, 0.9, None, False, False),
    "side-far-left": ("side_swing", "r", 0.9, 55.0, 0.9, None, False, False),
    "side-close-right": ("side_swing", "r", 0.1, -50.0, 0.9, None, False, False),
    "side-far-right": ("side_swing", "r", 0.9, -50.0, 0.9, None, False, False),
    "side-knee-front": ("side_swing", "r", 0.5, 0.0, 0.9, KNEE, False, False),
    "side-knee-left": ("side_swing", "r", 0.1, 55.0, 0.9, KNEE, False, False),
    "side-hip-front": ("side_swing", "r", 0.9, 0.0, 0.9, HIP, False, False),
    "side-hip-right": ("side_swing", "r", 0.5, -50.0, 0.9, HIP, False, False),
    "side-head-left": ("side_swing", "r", 0.9, 55.0, 0.9, HEAD, False, False),
    "side-head-right": ("side_swing", "r", 0.5, -50.0, 0.9, HEAD, False, False),
    "side-left-hand": ("side_swing", "l", 0.5, 0.0, 0.9, None, False, False),
    "side-placed-cm": ("side_swing", "r", 0.5, 20.0, 0.9, None, True, False),
    "side-step-back": ("side_swing", "r", -0.4, 0.0, 0.9, None, False, True),
    "over-close-front": ("overhead", "r", 0.1, 0.0, 0.9, None, False, False),
    "over-middle-front": ("overhead", "r", 0.5, 0.0, 0.9, None, False, False),
    "over-far-front": ("overhead", "r", 0.9, 0.0, 0.9, None, False, False),
    "over-far-left": ("overhead", "r", 0.9, 55.0, 0.9, None, False, False),
    "over-close-right": ("overhead", "r", 0.1, -50.0, 0.9, None, False, False),
    "over-knee-front": ("overhead", "r", 0.1, 0.0, 0.9, KNEE, False, False),
    "over-knee-left": ("overhead", "r", 0.1, 55.0, 0.9, KNEE, False, False),
    "over-hip-left": ("overhead", "r", 0.5, 55.0, 0.9, HIP, False, False),
    "over-hip-right": ("overhead", "r", 0.9, -50.0, 0.9, HIP, False, False),
    "over-head-front": ("overhead", "r", 0.9, 0.0, 0.9, HEAD, False, False),
    "over-head-right": ("overhead", "r", 0.5, -50.0, 0.9, HEAD, False, False),
    "over-lunge": ("overhead", "r", 1.3, 0.0, 0.9, None, False, True),
}


def case_inputs(name: str) -> tuple:
    kind, side, share, angle, half, k, placed, stepping = GRID[name]
    params = StrikeParams(strike_type=kind, strike_side=side, height_coef=k)
    m = world(70.0, 0.01, (2.0, -1.0, 0.0)) if placed else np.eye(4)
    rig = transform_rig(FIGHTER, np.eye(3), 100.0, np.zeros(3)) if placed else FIGHTER  # centimetres
    footwork = None
    if stepping:
        footwork = pytest.importorskip("solvers.footwork").strike_footwork
    return rig, zone_target(params, share, angle, half, m), m, params, footwork


@cache
def aimed(name: str) -> tuple[Strike, Target]:
    rig, target, m, params, footwork = case_inputs(name)
    return best_aimed_strike(rig, WEAPON, target, m, params, footwork, TOLERANCE), target


def on_case(name: str) -> pytest.MarkDecorator:
    """The xdist group of the grid case ``name``: each searched blow is a unit of work of its own, so both
    workers share the grid; a test reading ``aimed(name)`` joins its group and reuses the search."""
    return pytest.mark.xdist_group(f"aim-{name}")


def grid_case(name: str):
    return pytest.param(name, id=name, marks=[on_case(name), pytest.mark.slow])


# --------------------------------------------------------------------------------------------------
# the aim


@pytest.mark.parametrize("name", [grid_case(name) for name in GRID])
def test_the_head_lands_on_the_target_point(name: str) -> None:
    strike, target = aimed(name)
    assert strike.miss_m < TOLERANCE, (name, strike.miss_m, strike.warnings)
    frame = strike.impact_frame
    assert strike.phases["impact"] == frame  # what the Blender side marks
    assert abs(frame - strike.hand_impact_frame) <= impact_window_frames(strike.fps)
    head = strike.chain.positions[frame, -1]
    assert strike.miss_m == pytest.approx(max(np.linalg.norm(head - strike.aim_point) - WEAPON.head_radius, 0.0))
    assert strike.head_speed == pytest.approx(strike.chain.head_speed[frame])
    assert 0 < strike.aim_evaluations <= AIM_RETRY_EVALUATIONS
    assert not any("misses the target point" in w for w in strike.warnings)
    if GRID[name][-1]:  # the footwork moved the fighter: lunge or step back
        assert strike.plan.decision in ("lunge", "step_back")


@pytest.mark.slow
@on_case("side-head-right")
def test_the_aim_point_is_formula_3_2_on_the_targets_near_side() -> None:
    strike, target = aimed("side-head-right")
    base = np.asarray(target.position)
    assert strike.aim_point[2] == pytest.approx(base[2] + target.half_height * (1.0 + HEAD / 2.0))
    assert np.linalg.norm((strike.aim_point - base)[:2]) == pytest.approx(target.radius)


@pytest.mark.slow
@on_case("side-middle-front")
def test_the_thesis_hand_path_alone_misses_and_the_aim_leads() -> None:
    """The unaimed strike (B on the line to E) lands the head far off; the aimed hand aims past E."""
    rig, target, m, params, footwork = case_inputs("side-middle-front")
    plain = attach_chain(plan_strike(rig, WEAPON, target, m, params, footwork), WEAPON, target)
    strike, _ = aimed("side-middle-front")
    assert plain.miss_m > 4 * strike.miss_m + 0.1
    np.testing.assert_array_equal(plain.hand_aim, plain.aim_point)
    assert np.linalg.norm(strike.hand_aim - strike.aim_point) > 0.2


def test_a_target_out_of_the_heads_reach_gives_the_closest_strike_and_a_warning() -> None:
    params = StrikeParams(strike_radius=2.5)  # an overridden striking distance well past the head's reach
    target = zone_target(params, 0.9, 40.0, 0.9, np.eye(4))
    strike = plan_aimed_strike(FIGHTER, WEAPON, target, np.eye(4), params, max_evaluations=14)
    assert strike.aim_evaluations <= 14
    assert strike.miss_m > TOLERANCE
    (warning,) = [w for w in strike.warnings if "misses the target point" in w]
    assert f"{strike.miss_m * 100:.1f} cm" in warning


@pytest.mark.slow
@on_case("over-close-front")
def test_same_inputs_give_identical_chains() -> None:
    strike, target = aimed("over-close-front")
    rig, target, m, params, footwork = case_inputs("over-close-front")
    again = best_aimed_strike(rig, WEAPON, target, m, params, footwork, TOLERANCE)  # as aimed() made it
    for field in ("positions", "velocities", "head_speed", "contact", "contact_point"):
        np.testing.assert_array_equal(getattr(again.chain, field), getattr(strike.chain, field))
    np.testing.assert_array_equal(again.local_quats, strike.local_quats)
    assert (again.miss_m, again.impact_frame, again.aim_evaluations) == (
        strike.miss_m,
        strike.impact_frame,
        strike.aim_evaluations,
    )
    # and attaching the chain to the chosen strike once more reproduces it bit for bit
    redo = attach_chain(replace(strike, chain=None), WEAPON, target, impact_frame=strike.impact_frame)
    np.testing.assert_array_equal(redo.chain.positions, strike.chain.positions)


@pytest.mark.slow
@on_case("over-middle-front")
def test_the_longer_search_only_goes_on_where_the_first_misses() -> None:
    """best_aimed_strike is plan_aimed_strike's search continued: identical where 40 candidates suffice."""
    strike, _ = aimed("over-middle-front")
    assert strike.aim_evaluations < AIM_EVALUATIONS
    rig, target, m, params, footwork = case_inputs("over-middle-front")
    first = plan_aimed_strike(rig, WEAPON, target, m, params, footwork, TOLERANCE)
    np.testing.assert_array_equal(first.chain.positions, strike.chain.positions)
    assert first.aim_evaluations == strike.aim_evaluations


def test_a_short_or_batched_run_is_bit_identical_to_the_full_run() -> None:
    """The search simulates candidates in batches and only up to the impact window: its frames must be the
    full run's, or the miss it found would not be the miss returned."""
    target = Target(position=(0.3, -1.4, 0.0))
    a = plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams())
    b = plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams(), hand_aim=a.aim_point + [0.4, 0.1, -0.3])
    full = simulate_strikes([b], target, SPEC, b.frame_count, 0.0, None)
    short = simulate_strikes([a, b], target, SPEC, 26, 0.0, None)
    np.testing.assert_array_equal(short.positions[1, :25], full.positions[0, :25])
    np.testing.assert_array_equal(short.velocities[1, :25], full.velocities[0, :25])


def test_hand_aim_at_e_is_the_thesis_strike() -> None:
    params = StrikeParams(strike_type="overhead")
    target = Target(position=(0.5, -1.3, 0.0))
    plain = plan_strike(FIGHTER, WEAPON, target, world(30.0), params)
    again = plan_strike(FIGHTER, WEAPON, target, world(30.0), params, hand_aim=plain.aim_point)
    np.testing.assert_allclose(again.local_quats, plain.local_quats, atol=1e-12)  # world → body frame rounding
    np.testing.assert_allclose(again.handle_tip, plain.handle_tip, atol=1e-12)
    far = plan_strike(FIGHTER, WEAPON, target, world(30.0), params, hand_aim=plain.aim_point + [0.0, 0.0, -0.5])
    assert np.abs(far.hand_path[plain.phases["impact"]] - plain.hand_path[plain.phases["impact"]]).max() > 0.05


# --------------------------------------------------------------------------------------------------
# the chain's physics on aimed strikes


@pytest.mark.parametrize("name", [grid_case(name) for name in ("side-middle-left", "over-far-left", "side-step-back")])
def test_chain_keeps_its_length_stays_above_ground_and_out_of_the_wielder(name: str) -> None:
    strike, target = aimed(name)
    motion = strike.chain
    err = chain_length_error(motion, SPEC)
    assert err["per_link"].shape == (strike.frame_count,)
    assert err["max_per_link"] < LENGTH_ERROR_MAX and err["max_total"] < LENGTH_ERROR_MAX
    assert strike.chain_stretch_max < LENGTH_ERROR_MAX
    # links and head never below the ground plane (z = 0 in world), each by its own radius
    radii = SPEC.particle_radii()
    assert np.min(motion.positions[..., 2] - radii) >= -1e-9
    # the head never inside the wielder's own body (penetration 0 to within 1e-6 m at every frame)
    caps = strike_capsules(strike, target)
    depth = head_body_penetration(motion, caps, SPEC, include_targets=False)
    assert depth.shape == (strike.frame_count,) and depth.max() <= 1e-6
    # the anchor is the handle's tip, in world
    np.testing.assert_array_equal(motion.positions[:, 0], strike.handle_tip)
    assert np.all(np.isfinite(motion.positions))


@pytest.mark.slow
@on_case("side-head-right")
def test_contact_with_the_target_is_reported_in_world() -> None:
    strike, target = aimed("side-head-right")
    if strike.contact_frame is None:  # a blow that lands on E without touching the capsule first
        assert strike.contact_point is None
        return
    assert strike.phases["strike_start"] <= strike.contact_frame <= strike.phases["follow_end"]
    a, b, r = target_segment(target)
    p = strike.contact_point
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    assert np.linalg.norm(p - (a + t * (b - a))) == pytest.approx(r, abs=1e-6)  # on the capsule's surface
    assert np.linalg.norm(p - strike.aim_point) < 0.5


@settings(max_examples=6, deadline=None)
@given(
    x=st.floats(-1.0, 1.0),
    y=st.floats(-1.6, -1.0),
    half=st.floats(0.5, 1.1),
    kind=st.sampled_from(["side_swing", "overhead"]),
    ground=st.floats(-0.2, 0.0),
)
def test_attached_chain_guarantees_hold_for_any_strike(
    x: float, y: float, half: float, kind: str, ground: float
) -> None:
    target = Target(position=(x, y, 0.0), half_height=half)
    strike = attach_chain(
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams(strike_type=kind)), WEAPON, target, ground_z=ground
    )
    assert strike.impact_frame == strike.phases["impact"]
    assert strike.miss_m == pytest.approx(
        float(head_miss(strike.chain.positions[strike.impact_frame, -1], strike.aim_point, WEAPON.head_radius))
    )
    assert strike.chain_stretch_max < LENGTH_ERROR_MAX
    assert np.min(strike.chain.positions[..., 2] - SPEC.particle_radii()) >= ground - 1e-9
    caps = strike_capsules(strike, target)
    assert head_body_penetration(strike.chain, caps, SPEC, include_targets=False).max() <= 1e-6
    assert np.all(np.isfinite(strike.chain.velocities))


def test_the_chain_starts_hanging_at_rest() -> None:
    target = Target()
    strike = attach_chain(plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams()), WEAPON, target)
    first = strike.chain.positions[0]
    # straight down from the handle's tip (to the millimetres the anchor's first frame-to-frame tangent adds)
    np.testing.assert_allclose(first[1:, :2], np.broadcast_to(first[0, :2], first[1:, :2].shape), atol=5e-3)
    assert np.all(np.diff(first[:, 2]) < -0.99 * SPEC.segment_length)
    # moving with the anchor at most (the handle's first tangent is 0.4 m/s; a dropped chain would be at 3)
    anchor_speed = np.linalg.norm(strike.handle_tip[1] - strike.handle_tip[0]) * strike.fps
    assert np.linalg.norm(strike.chain.velocities[0], axis=-1).max() < anchor_speed + 0.05


def test_substeps_keep_a_one_millisecond_step_and_the_window_its_seconds() -> None:
    assert [chain_substeps(f) for f in (24, 30, 60, 120, 240)] == [40, 32, 16, 8, 4]
    assert [impact_window_frames(f) for f in (24, 30, 60, 120)] == [2, 2, 4, 8]


# --------------------------------------------------------------------------------------------------
# degenerate and invalid input


@pytest.mark.parametrize(
    "weapon, params, target, m",
    [
        (WEAPON, StrikeParams(quality=0.0), Target(position=(0.0, -1.4, 0.0)), np.eye(4)),  # no wind-up at all
        (Weapon(link_count=2, chain_length=0.05, head_radius=0.01), StrikeParams(), Target(), np.eye(4)),
        (Weapon(head_mass=10.0, link_mass=0.001, chain_length=1.2), StrikeParams(fps=24.0), Target(), np.eye(4)),
        (WEAPON, StrikeParams(), Target(position=(0.0, 1.4, 0.0)), np.eye(4)),  # behind, no footwork to turn
        (WEAPON, StrikeParams(strike_type="overhead"), Target(position=(0.0, -1.4, 0.3)), world(offset=(0, 0, 0.3))),
        (WEAPON, StrikeParams(fps=60.0, height_coef=-1.0), Target((0.0, -1.0, 0.0), half_height=0.4), np.eye(4)),
    ],
)
def test_degenerate_strikes_stay_finite(weapon: Weapon, params: StrikeParams, target: Target, m: np.ndarray) -> None:
    strike = plan_aimed_strike(FIGHTER, weapon, target, m, params, max_evaluations=3)
    spec = chain_spec(weapon)
    assert strike.aim_evaluations <= 3
    for arr in (strike.chain.positions, strike.chain.velocities, strike.chain.head_speed, strike.aim_point):
        assert np.all(np.isfinite(arr))
    assert math.isfinite(strike.miss_m) and math.isfinite(strike.head_speed)
    assert chain_length_error(strike.chain, spec)["ok"]
    assert np.min(strike.chain.positions[..., 2] - spec.particle_radii()) >= -1e-9


def test_out_of_reach_gives_the_empty_strike() -> None:
    strike = plan_aimed_strike(FIGHTER, WEAPON, Target(position=(0.0, -9.0, 0.0)), np.eye(4))
    assert strike.frame_count == 0 and strike.chain is None and strike.aim_evaluations == 0
    assert strike.plan.decision == "out_of_reach"
    assert attach_chain(strike, WEAPON, Target(position=(0.0, -9.0, 0.0))) is strike


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tolerance=0.0), r"tolerance = 0.0 is out of range; allowed range: 0.001 to 1 m"),
        (dict(tolerance=float("nan")), r"tolerance = nan is out of range"),
        (dict(tolerance="5cm"), r"tolerance must be a number in 0.001 to 1 m"),
        (dict(max_evaluations=0), r"max_evaluations = 0 is out of range; allowed range: 1 to 1000"),
        (dict(max_evaluations=2.5), r"max_evaluations must be a whole number in 1 to 1000"),
        (dict(max_evaluations=True), r"max_evaluations must be a whole number"),
        (dict(extra_evaluations=-1), r"extra_evaluations = -1 is out of range; allowed range: 0 to 1000"),
        (dict(ground_z=float("inf")), r"ground_z = inf is out of range; allowed range: -100000 to 100000 m"),
        (dict(params="fast"), r"params must be a solvers.params.StrikeParams"),
        (dict(radii={"wing": 0.1}), r"radii: unknown body part 'wing'"),
    ],
)
def test_invalid_aim_arguments_name_the_parameter_and_range(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plan_aimed_strike(FIGHTER, WEAPON, Target(), np.eye(4), **kwargs)


def test_invalid_attach_arguments_name_the_parameter_and_range() -> None:
    target = Target()
    strike = plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams())
    last = strike.frame_count - 1
    with pytest.raises(ValueError, match=rf"impact_frame must be a whole number in 0 to {last}"):
        attach_chain(strike, WEAPON, target, impact_frame=strike.frame_count)
    with pytest.raises(ValueError, match="strike must be a solvers.strike.Strike"):
        attach_chain("strike", WEAPON, target)
    with pytest.raises(ValueError, match="weapon must be a solvers.params.Weapon"):
        attach_chain(strike, None, target)
    with pytest.raises(ValueError, match="target must be a solvers.params.Target"):
        attach_chain(strike, WEAPON, (0.0, -1.5, 0.0))
    with pytest.raises(ValueError, match=r"hand_aim must be None or 3 finite numbers"):
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), hand_aim=(0.0, np.nan, 1.0))
    with pytest.raises(ValueError, match=r"within 100 m of the armature's origin"):
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), hand_aim=(0.0, 500.0, 1.0))


@pytest.mark.slow
def test_progress_hears_every_batch_and_ends_at_the_evaluations_used() -> None:
    """The Bake operator's progress bar follows the search: counts rise and end where the search stopped."""
    heard: list[tuple[int, int]] = []
    rig, target, m, params, footwork = case_inputs("side-middle-front")
    strike = plan_aimed_strike(rig, WEAPON, target, m, params, footwork, TOLERANCE, progress=lambda *a: heard.append(a))
    done = [d for d, _ in heard]
    assert done == sorted(done) and len(set(done)) == len(done) >= 2
    assert done[-1] == strike.aim_evaluations
    assert {most for _, most in heard} == {AIM_EVALUATIONS}


def test_the_search_ranks_a_clean_hit_above_a_closer_flawed_one_and_any_hit_above_a_miss() -> None:
    """_Search.score's tiers: the quality report passes a clean hit, so it beats a closer blow whose head
    peaked early or whose wrist jerked; and a flawed hit still beats a miss."""
    fps, frames, landing = 30.0, 30, 20
    geo = SimpleNamespace(fps=fps)
    search = SimpleNamespace(geo=geo, tolerance=TOLERANCE)

    def candidate(miss: float, peak: int = landing, jerky: bool = False) -> aim._Candidate:
        misses = np.full(frames, 1.0)
        misses[landing] = miss
        zero = np.zeros((frames, 3))
        return aim._Candidate(np.zeros(5), None, zero, zero, misses, frames, peak, np.zeros(3), landing, jerky)

    def score(c: aim._Candidate) -> float:
        return aim._Search.score(search, c, landing)

    clean, early, jerky, miss = (
        candidate(0.04),
        candidate(0.01, peak=landing - 4),
        candidate(0.0, jerky=True),
        candidate(0.06),
    )
    assert score(clean) == pytest.approx(0.04)  # a clean hit scores its miss: the search may stop on it
    assert score(clean) < score(early) and score(clean) < score(jerky)
    assert max(score(early), score(jerky)) < score(miss)
    assert min(score(early), score(jerky)) > TOLERANCE  # never "good enough" to stop the search


def test_a_head_that_met_the_target_on_the_way_to_the_frame_is_measured_where_it_met_it() -> None:
    """Past its first touch the head rests against the target, so the frame's position says little about
    where the blow landed: the crossing residual is then the touch point's offset from E."""
    frames, landing = 30, 20
    e = np.array([0.1, -1.2, 1.3])
    geo = SimpleNamespace(e=e, window=(18, 22), head_radius=WEAPON.head_radius, fps=30.0)
    zero = np.zeros((frames, 3))
    touch = e + np.array([0.0, 0.03, 0.04])
    cand = aim._Candidate(np.zeros(5), None, zero, zero, np.ones(frames), landing, landing, touch, landing, False)
    offset, when, distance = aim._crossing(cand, geo, landing)
    np.testing.assert_allclose(offset, [0.0, 0.03, 0.04])
    assert (when, distance) == (landing, pytest.approx(0.05))


def test_the_head_lands_as_a_smooth_function_of_the_hand_plan():
    """Friction in the chain's joints makes where the head is at the impact a smooth function of the hand's
    plan, so the aim is a well-posed problem whose answer does not hang on a rounding bit: moving the point
    the hand aims at in 1 cm steps moves the head by at most 2 cm per step (measured 0.1-1.3). Without it
    (the chain before joint friction) the same steps moved the head by up to 4.8 cm each."""
    target = Target(position=(-0.8, -1.0, 0.0))
    seed = plan_strike(FIGHTER, WEAPON, target, np.eye(4))
    impact = seed.phases["impact"]
    offsets = np.linspace(-0.04, 0.04, 9)
    strikes = [
        plan_strike(FIGHTER, WEAPON, target, np.eye(4), hand_aim=seed.aim_point + [o, 0.0, 0.0]) for o in offsets
    ]

    def gains(spec) -> np.ndarray:
        motion = simulate_strikes(strikes, target, spec, impact + 2, 0.0, None)
        heads = motion.positions[:, impact, -1]
        return np.linalg.norm(np.diff(heads, axis=0), axis=1) / np.diff(offsets)

    assert gains(SPEC).max() <= 2.0
    assert gains(chain_spec(WEAPON, joint_damping=0.0)).max() > 2.0
