"""The chain on a strike (solvers.strike_chain): its physics guarantees on aimed and plain strikes, the
batched and shortened runs the aim relies on, and bad input."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solvers.bench.aim_targets import zone_target as bench_zone_target
from solvers.body import target_segment
from solvers.flail import chain_spec, chain_substeps, head_miss, impact_window_frames
from solvers.footwork import strike_footwork
from solvers.head_first import HEAD_FIRST_CANDIDATES, plan_head_first_strike
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality.chain import LENGTH_ERROR_MAX, chain_length_error, head_body_penetration
from solvers.request import StrikeRequest
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import Strike, plan_strike
from solvers.strike_chain import attach_chain, simulate_strikes, strike_capsules

FIGHTER = fighter_rig()
WEAPON = Weapon()
SPEC = chain_spec(WEAPON)


def world(yaw: float = 0.0, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = scale * Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    m[:3, 3] = offset
    return m


# aimed blows: (blow, share of the striking zone, angle off the front, k of formula 3.2); shares past 1
# are a lunge first, below 0 a step back
HEAD = 1.5 / 0.9
AIMED = {
    "side-middle-left": ("side_swing", 0.5, 55.0, None),
    "over-far-left": ("overhead", 0.9, 55.0, None),
    "side-step-back": ("side_swing", -0.4, 0.0, None),
    "side-head-right": ("side_swing", 0.5, -50.0, HEAD),
}


@cache
def aimed(name: str) -> tuple[Strike, Target]:
    kind, share, angle, k = AIMED[name]
    params = StrikeParams(strike_type=kind, height_coef=k)
    target = bench_zone_target(FIGHTER, WEAPON, params, share, angle, 0.9, np.eye(4))
    return plan_head_first_strike(StrikeRequest(FIGHTER, WEAPON, target, np.eye(4), params, strike_footwork)), target


def on_case(name: str) -> pytest.MarkDecorator:
    """The xdist group of the aimed blow ``name``: a test reading ``aimed(name)`` reuses its strike."""
    return pytest.mark.xdist_group(f"strike-chain-{name}")


def aimed_case(name: str):
    return pytest.param(name, id=name, marks=[on_case(name)])


def test_a_short_or_batched_run_is_bit_identical_to_the_full_run() -> None:
    """The aim simulates candidates in batches and only up to the impact: its frames must be the full
    run's, or the miss it found would not be the miss returned."""
    target = Target(position=(0.3, -1.4, 0.0))
    a = plan_strike(FIGHTER, WEAPON, target, np.eye(4), StrikeParams())
    b = plan_strike(FIGHTER, WEAPON, Target(position=(0.7, -1.2, 0.0)), np.eye(4), StrikeParams(strike_type="overhead"))
    full = simulate_strikes([b], target, SPEC, b.frame_count, 0.0, None)
    short = simulate_strikes([a, b], target, SPEC, 26, 0.0, None)
    np.testing.assert_array_equal(short.positions[1, :25], full.positions[0, :25])
    np.testing.assert_array_equal(short.velocities[1, :25], full.velocities[0, :25])


@pytest.mark.parametrize("name", [aimed_case(name) for name in ("side-middle-left", "over-far-left", "side-step-back")])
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


@on_case("over-far-left")
def test_the_speed_into_the_target_is_the_normal_part_of_the_head_s_first_touch() -> None:
    strike, _ = aimed("over-far-left")
    assert strike.contact_frame is not None
    f = strike.contact_frame
    into = strike.speed_into_target
    assert into == strike.chain.contact_speed[f]
    # the part of the head's velocity along the normal: never more than its speed (the target stands still)
    assert 0.0 <= into <= 1.2 * strike.chain.head_speed[max(f - 1, 0) : f + 2].max()
    assert replace(strike, contact_frame=None).speed_into_target is None  # no touch: nothing to measure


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


def test_substeps_keep_a_half_millisecond_step_and_the_window_its_seconds() -> None:
    assert [chain_substeps(f) for f in (24, 30, 60, 120, 240)] == [80, 64, 32, 16, 8]
    assert [impact_window_frames(f) for f in (24, 30, 60, 120)] == [2, 2, 4, 8]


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
    strike = plan_head_first_strike(StrikeRequest(FIGHTER, weapon, target, m, params))
    spec = chain_spec(weapon)
    assert strike.aim_evaluations <= HEAD_FIRST_CANDIDATES
    for arr in (strike.chain.positions, strike.chain.velocities, strike.chain.head_speed, strike.aim_point):
        assert np.all(np.isfinite(arr))
    assert math.isfinite(strike.miss_m) and math.isfinite(strike.head_speed)
    assert chain_length_error(strike.chain, spec)["ok"]
    assert np.min(strike.chain.positions[..., 2] - spec.particle_radii()) >= -1e-9


def test_out_of_reach_gives_the_empty_strike() -> None:
    strike = plan_head_first_strike(StrikeRequest(FIGHTER, WEAPON, Target(position=(0.0, -9.0, 0.0)), np.eye(4)))
    assert strike.frame_count == 0 and strike.chain is None and strike.aim_evaluations == 0
    assert strike.plan.decision == "out_of_reach"
    assert attach_chain(strike, WEAPON, Target(position=(0.0, -9.0, 0.0))) is strike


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


def test_the_head_lands_as_a_smooth_function_of_the_hand_plan():
    """Where the head is at the impact (in free flight) is a smooth function of the hand's plan: moving the
    target in 1 cm steps moves E by 0.8 cm a step and the head by at most 2 cm per cm E moves (measured
    0.6-0.8; 0.6-0.9 without the chain's joint friction). The steps moved the point the hand aims at until
    that input (hand_aim) went with the search planner that used it: 0.2-1.8 then, and up to 4.8 before the
    friction and the chain's 0.5 ms step."""
    offsets = np.linspace(-0.04, 0.04, 9)
    targets = [Target(position=(-0.8 + o, -1.0, 0.0)) for o in offsets]
    strikes = [plan_strike(FIGHTER, WEAPON, target, np.eye(4)) for target in targets]
    impact = strikes[0].phases["impact"]
    assert {s.phases["impact"] for s in strikes} == {impact}
    heads = simulate_strikes(strikes, None, SPEC, impact + 2, 0.0, None).positions[:, impact, -1]
    aims = np.array([s.aim_point for s in strikes])
    gains = np.linalg.norm(np.diff(heads, axis=0), axis=1) / np.linalg.norm(np.diff(aims, axis=0), axis=1)
    assert gains.max() <= 2.0
