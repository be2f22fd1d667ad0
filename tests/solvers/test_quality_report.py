"""The motion-quality report: every metric on constructed cases with known answers, the reduced grid
against the thresholds, and the contact sheet."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.special import erf

from solvers.bench import quality_grid
from solvers.bench.quality_sheets import write_outputs
from solvers.body import body_parts
from solvers.footwork import strike_footwork
from solvers.frame import SolveFrame, transform_rig
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality import report as qr
from solvers.quality.kinematics import path_speed
from solvers.rig import forward_kinematics, identity_quats
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike
from solvers.strike_chain import attach_chain

RIG = fighter_rig()
B = RIG.bone_count
FPS = 30.0
SPEC = qr.chain_spec_for(Weapon())


def about(axis: str, degrees: float) -> np.ndarray:
    return Rotation.from_euler(axis, degrees, degrees=True).as_quat()[[3, 0, 1, 2]]


def sample(
    frames: int = 12,
    quats: dict[str, np.ndarray] | None = None,
    root: np.ndarray | None = None,
    chain: np.ndarray | None = None,
    world: np.ndarray | None = None,
    impact: int = 6,
    aim_point: np.ndarray | None = None,
) -> qr.MotionSample:
    """The fighter posed by FK (identity keys but ``quats``, root moved by ``root`` (F, 3) m), placed by
    ``world`` (its armature rig is the fighter mapped back through it, so the solve frame is the fighter's)."""
    world = np.eye(4) if world is None else world
    frame_rig = SolveFrame  # the solve frame's own conversion is under test too
    rot = world[:3, :3] / np.cbrt(np.linalg.det(world[:3, :3]))
    scale = float(np.cbrt(np.linalg.det(world[:3, :3])))
    armature = transform_rig(RIG, rot.T, 1.0 / scale, np.zeros(3))
    q = identity_quats(frames, bones=B)
    for name, value in (quats or {}).items():
        q[:, RIG.index(name)] = value
    loc = np.zeros((frames, B, 3))
    if root is not None:
        loc[:, RIG.index("root")] = np.asarray(root, float) @ RIG.rest_rotations[RIG.index("root")]
    pose = forward_kinematics(RIG, q, loc)
    sf = frame_rig.from_armature(world, armature)
    w = sf.pose_to_world(pose)
    return qr.MotionSample(
        rig=armature,
        world_matrix=world,
        heads=w.heads,
        tails=w.tails,
        rotations=w.rotations,
        fps=FPS,
        phases={"impact": impact},
        chain=None if chain is None else sf.to_world(chain),
        chain_spec=None if chain is None else SPEC,
        aim_point=None if aim_point is None else sf.to_world(aim_point),
    )


def hanging_chain(frames: int = 12, stretch: float = 0.0, anchor=(0.0, -0.9, 1.3)) -> np.ndarray:
    """A chain hanging straight down from ``anchor`` (clear of the body), each link ``1 + stretch`` long."""
    n = SPEC.link_count
    drop = np.arange(n + 1) * SPEC.segment_length * (1.0 + stretch)
    one = np.asarray(anchor, float) - np.outer(drop, [0.0, 0.0, 1.0])
    return np.broadcast_to(one, (frames, n + 1, 3)).copy()


def world_matrix(yaw: float, scale: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = scale * Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    m[:3, 3] = offset
    return m


# --------------------------------------------------------------------------------------------------
# constructed cases


def test_a_still_rest_pose_passes_every_metric_it_has() -> None:
    report = qr.motion_report(sample())
    assert report.passed, report.table()
    for name in ("elbow_hyperextension", "knee_hyperextension", "spine_twist", "foot_slide", "hand_speed"):
        assert report[name].value == pytest.approx(0.0, abs=1e-9)
    assert report["bone_stretch"].value < 1e-12
    flail = {"head_in_body", "chain_in_body", "head_speed", "head_peak_timing", "impact_speed", "chain_length_error"}
    flail.add("miss_distance")
    assert set(report.skipped) == flail | {"hand_peak_timing"}  # a still hand has no blow to time


def test_an_elbow_bent_ten_degrees_backwards_reports_ten_degrees() -> None:
    report = qr.motion_report(sample(quats={"lowerarm_r": about("x", -10.0)}))
    m = report["elbow_hyperextension"]
    assert m.value == pytest.approx(10.0, abs=1e-9)
    assert not m.passed and not report.passed
    assert report.worst.name == "elbow_hyperextension"
    assert report.worst.ratio == pytest.approx(10.0 / qr.HYPEREXTENSION_LIMIT)
    assert report["elbow_flexion"].value == pytest.approx(0.0, abs=1e-9)  # the other elbow is straight


def test_an_elbow_bent_forwards_is_flexion_not_hyperextension() -> None:
    report = qr.motion_report(sample(quats={"lowerarm_l": about("x", 40.0)}))
    assert report["elbow_flexion"].value == pytest.approx(40.0, abs=1e-9)
    assert report["elbow_hyperextension"].value == pytest.approx(0.0, abs=1e-9)
    assert report.passed


def test_a_knee_bent_backwards_and_an_elbow_folded_too_far_fail() -> None:
    report = qr.motion_report(sample(quats={"calf_l": about("x", -7.0), "lowerarm_r": about("x", 155.0)}))
    assert report["knee_hyperextension"].value == pytest.approx(7.0, abs=1e-9)
    assert report["elbow_flexion"].value == pytest.approx(155.0, abs=1e-9)
    assert {m.name for m in report.failures} >= {"knee_hyperextension", "elbow_flexion"}
    assert report.worst.name == "knee_hyperextension"  # 7 / 1 beats 155 / 150.01


def test_a_foot_sliding_one_centimetre_reports_one_centimetre() -> None:
    frames = 11
    root = np.zeros((frames, 3))
    root[:, 0] = np.linspace(0.0, 0.01, frames)  # the whole body, feet down, drifts 1 cm along x
    report = qr.motion_report(sample(frames, root=root))
    assert report["foot_slide"].value == pytest.approx(0.01, abs=1e-12)
    assert not report["foot_slide"].passed  # SLIDE_LIMIT is 5 mm


def test_a_foot_sinking_one_centimetre_reports_it_at_its_frame() -> None:
    root = np.zeros((12, 3))
    root[4:, 2] = -0.01
    report = qr.motion_report(sample(root=root))
    assert report["ground_penetration"].value == pytest.approx(0.01, abs=1e-12)
    assert report["ground_penetration"].frame == 4


def test_a_chain_stretched_two_percent_reports_two_percent() -> None:
    report = qr.motion_report(sample(chain=hanging_chain(stretch=0.02)))
    assert report["chain_length_error"].value == pytest.approx(0.02, abs=1e-12)
    assert not report["chain_length_error"].passed
    assert report["head_in_body"].value == 0.0 and report["chain_in_body"].value == 0.0
    clean = qr.motion_report(sample(chain=hanging_chain()))
    assert clean["chain_length_error"].value < 1e-12 and clean.passed


def test_the_chain_rebuilt_from_link_midpoints_keeps_its_stretch() -> None:
    """The Blender path: link objects at midpoints plus the head object give the particles back exactly."""
    rng = np.random.default_rng(3)
    p = hanging_chain(5, stretch=0.02) + rng.normal(scale=0.01, size=(5, SPEC.link_count + 1, 3))
    centres = 0.5 * (p[:, 1:] + p[:, :-1])
    np.testing.assert_allclose(qr.chain_from_link_centres(centres, p[:, -1]), p, atol=1e-14)


def test_sample_from_armature_matches_the_world_sample() -> None:
    """Blender's pose-bone matrices (armature space) and a placed armature give the same report."""
    world = world_matrix(yaw=70.0, scale=0.01, offset=(2.0, -1.0, 0.0))
    s = sample(quats={"lowerarm_r": about("x", -10.0)}, chain=hanging_chain(stretch=0.02), world=world)
    sf = s.solve_frame()
    inv = np.linalg.inv(world)
    mats = np.zeros((s.frame_count, B, 4, 4))
    mats[..., :3, :3] = np.einsum("ij,fbjk->fbik", inv[:3, :3], s.rotations) / 100.0  # scaled axes: normalised back
    mats[..., :3, 3] = s.heads @ inv[:3, :3].T + inv[:3, 3]
    mats[..., 3, 3] = 1.0
    tails = s.tails @ inv[:3, :3].T + inv[:3, 3]
    centres = 0.5 * (s.chain[:, 1:] + s.chain[:, :-1])
    back = qr.sample_from_armature(
        s.rig, world, mats, tails, FPS, s.phases, link_centres=centres, head_positions=s.chain[:, -1], chain_spec=SPEC
    )
    a, b = qr.motion_report(s), qr.motion_report(back)
    for m in a.metrics:
        assert b[m.name].value == pytest.approx(m.value, abs=1e-5), m.name  # arccos near 1: ~1e-6 deg
    assert sf.scale == pytest.approx(0.01)


def test_the_report_does_not_depend_on_where_the_armature_stands() -> None:
    quats = {"lowerarm_r": about("x", -10.0), "calf_l": about("x", 30.0), "spine_03": about("y", 20.0)}
    here = qr.motion_report(sample(quats=quats, chain=hanging_chain(stretch=0.01)))
    there = qr.motion_report(
        sample(quats=quats, chain=hanging_chain(stretch=0.01), world=world_matrix(-120.0, 0.01, (5.0, 3.0, 0.0)))
    )
    assert [m.name for m in here.metrics] == [m.name for m in there.metrics]
    for m in here.metrics:
        assert there[m.name].value == pytest.approx(m.value, abs=1e-5), m.name  # arccos near 1: ~1e-6 deg


def test_a_spine_turned_past_the_anatomical_limit_fails() -> None:
    # the three spine bones share a 96° turn about the vertical (their local Y)
    report = qr.motion_report(sample(quats={f"spine_0{i}": about("y", 32.0) for i in (1, 2, 3)}))
    assert report["spine_twist"].value == pytest.approx(96.0, abs=1e-9)
    assert not report["spine_twist"].passed


def _upper_arm_turning(steps_deg: np.ndarray, axis: str) -> dict[str, np.ndarray]:
    """Keys for upperarm_r turning about its own ``axis`` by ``steps_deg`` (F − 1,) from frame to frame."""
    angles = np.concatenate([[0.0], np.cumsum(steps_deg)])
    return {"upperarm_r": np.stack([about(axis, a) for a in angles])}


def test_a_smooth_swing_turns_the_bone_at_its_own_rate_and_passes() -> None:
    report = qr.motion_report(sample(quats=_upper_arm_turning(np.full(11, 10.0), "x")))
    rate, step = report["bone_turn_rate"], report["bone_turn_step"]
    assert step.value == pytest.approx(10.0, abs=1e-9) and step.unit == "deg"
    assert rate.value == pytest.approx(10.0 * FPS, abs=1e-7) and rate.unit == "deg/s"
    assert rate.where == RIG.roles["upperarm_r"] and rate.passed and step.passed
    assert report["bone_turn_rate"].as_dict()["where"] == RIG.roles["upperarm_r"]


def test_an_upper_arm_flipping_about_its_own_axis_fails_at_its_frame() -> None:
    steps = np.full(11, 3.0)
    steps[5] = 141.0  # the Mixamo arm: 141° of twist about the bone between two frames
    report = qr.motion_report(sample(quats=_upper_arm_turning(steps, "y")))
    rate, step = report["bone_turn_rate"], report["bone_turn_step"]
    assert step.value == pytest.approx(141.0, abs=1e-9) and step.frame == 6  # the frame the turn ends on
    assert rate.value == pytest.approx(141.0 * FPS, abs=1e-6)
    assert not rate.passed and not step.passed and rate.where == RIG.roles["upperarm_r"]
    assert RIG.roles["upperarm_r"] in report.table()


def test_a_bone_carried_by_its_turning_parent_does_not_turn() -> None:
    """The forearm rides on the swinging upper arm: only the upper arm's own joint turns."""
    report = qr.motion_report(sample(quats=_upper_arm_turning(np.full(11, 20.0), "z")))
    assert report["bone_turn_step"].value == pytest.approx(20.0, abs=1e-9)
    assert report["bone_turn_step"].where == RIG.roles["upperarm_r"]


def test_a_turn_of_almost_half_a_circle_is_measured_as_such() -> None:
    steps = np.zeros(11)
    steps[3] = 179.0
    report = qr.motion_report(sample(quats=_upper_arm_turning(steps, "x")))
    assert report["bone_turn_step"].value == pytest.approx(179.0, abs=1e-7)


def test_jerk_of_a_cubic_path_is_six_times_its_coefficient() -> None:
    frames = 12
    t = np.arange(frames) / FPS
    root = np.zeros((frames, 3))
    root[:, 1] = 100.0 * t**3  # the body glides: x''' = 600 m/s³ everywhere
    report = qr.motion_report(sample(frames, root=root))
    for name in ("hand_jerk", "pelvis_jerk", "head_jerk"):
        assert report[name].value == pytest.approx(600.0, rel=1e-6), name
    assert report["pelvis_jerk"].passed


def test_a_body_gliding_at_two_metres_a_second_has_hand_and_head_speed_two() -> None:
    frames = 12
    root = np.zeros((frames, 3))
    root[:, 0] = 2.0 * np.arange(frames) / FPS
    report = qr.motion_report(sample(frames, root=root, chain=hanging_chain(frames) + root[:, None, :]))
    assert report["hand_speed"].value == pytest.approx(2.0, rel=1e-9)
    assert report["head_speed"].value == pytest.approx(2.0, rel=1e-9)


def test_peak_speeds_and_their_timing_against_the_impact() -> None:
    frames, impact, peak = 24, 8, 14
    x = 0.3 * erf((np.arange(frames) - peak) / (2.0 * math.sqrt(2.0)))  # speed: a bell peaking at frame 14
    root = np.zeros((frames, 3))
    root[:, 0] = x
    chain = hanging_chain(frames) + root[:, None, :]
    report = qr.motion_report(sample(frames, root=root, chain=chain, impact=impact))
    assert report["hand_speed"].frame == peak and report["head_speed"].frame == peak
    assert report["hand_peak_timing"].value == pytest.approx((peak - impact) / FPS)
    assert report["head_peak_timing"].value == pytest.approx((peak - impact) / FPS)
    assert report.details["head_peak_minus_impact_s"] == pytest.approx(0.2)
    assert not report["head_peak_timing"].passed  # 0.2 s > HEAD_PEAK_WINDOW
    assert report["hand_peak_timing"].passed  # 0.2 s <= HAND_PEAK_WINDOW
    speed = np.gradient(x, 1.0 / FPS)
    assert report["head_speed"].value == pytest.approx(speed.max(), rel=1e-9)


@pytest.mark.parametrize(("speed", "passes"), [(2.0, False), (9.0, True)])
def test_the_head_must_strike_at_least_as_fast_as_a_punch(speed: float, passes: bool) -> None:
    frames, impact = 12, 6
    root = np.zeros((frames, 3))
    root[:, 0] = speed * np.arange(frames) / FPS  # the whole fighter, flail and all, glides at ``speed``
    report = qr.motion_report(sample(frames, root=root, chain=hanging_chain(frames) + root[:, None, :], impact=impact))
    m = report["impact_speed"]
    assert m.value == pytest.approx(speed, rel=1e-9) and m.frame == impact
    assert m.passed is passes
    assert m.ratio == pytest.approx(qr.IMPACT_SPEED_MIN / speed)  # above 1 fails, as for every metric
    assert f"| impact_speed | {speed:.4g} | ≥ 8 | m/s |" in report.table()


def test_a_head_stopped_by_the_target_is_measured_at_the_speed_it_arrived_with() -> None:
    frames, impact, speed = 12, 6, 12.0
    chain = hanging_chain(frames)
    travel = np.zeros((frames, 3))
    travel[:, 0] = speed * np.minimum(np.arange(frames), impact) / FPS  # the head stops dead at the impact
    chain[:, -1] += travel
    report = qr.motion_report(sample(frames, chain=chain, impact=impact))
    assert report["impact_speed"].value == pytest.approx(speed, rel=1e-9)
    assert path_speed(chain[:, -1], FPS)[impact] == pytest.approx(speed / 2, rel=1e-9)  # what it used to read


def test_the_head_inside_the_chest_reports_its_depth() -> None:
    chest = RIG.index("spine_02")
    centre = 0.5 * (RIG.heads[chest] + RIG.tails[chest])  # on the capsule's axis
    chain = np.zeros((12, SPEC.link_count + 1, 3))  # level, from in front of the chest to its axis
    chain[..., 1] = np.linspace(centre[1] - SPEC.chain_length, centre[1], SPEC.link_count + 1)
    chain[..., 2] = centre[2]
    report = qr.motion_report(sample(chain=chain))
    torso = next(p for p in body_parts(RIG) if p.name == "torso")  # pelvis to neck, through the chest
    depth = torso.radius + SPEC.head_radius
    assert report["head_in_body"].value == pytest.approx(depth, abs=1e-12)
    assert report["chain_in_body"].value > 0.0 and not report.passed


def test_the_miss_is_from_the_heads_surface_to_the_aimed_point_at_the_impact() -> None:
    chain = hanging_chain(anchor=(0.0, -1.0, 1.5))  # the head hangs at (0, -1.0, 1.1)
    e = np.array([0.0, -1.3, 1.5])  # 0.5 m from the head's centre
    report = qr.motion_report(sample(chain=chain, aim_point=e))
    assert report["miss_distance"].value == pytest.approx(0.5 - SPEC.head_radius, abs=1e-12)
    assert report["miss_distance"].frame == 6 and not report["miss_distance"].passed
    touching = qr.motion_report(sample(chain=chain, aim_point=np.array([0.0, -1.0, 1.1 + 0.5 * SPEC.head_radius])))
    assert touching["miss_distance"].value == 0.0 and touching["miss_distance"].passed


def test_worst_is_the_largest_ratio_and_the_report_serialises() -> None:
    report = qr.motion_report(sample(quats={"lowerarm_r": about("x", 100.0)}, chain=hanging_chain(stretch=0.003)))
    ratios = {m.name: m.ratio for m in report.metrics}
    assert report.worst.name == max(ratios, key=ratios.get)
    assert report.worst.name == "elbow_flexion" and report.worst.ratio == pytest.approx(100.0 / 150.01)
    d = json.loads(json.dumps(report.as_dict()))
    assert d["quality"] == "pass" and d["worst_metric"] == "elbow_flexion"
    summary = json.loads(report.summary_json())
    assert summary["chain_length_error"][0] == pytest.approx(0.003, rel=1e-5)
    assert "| elbow_flexion | 100 | 150 | deg |" in report.table()  # 150.01 to 4 digits


def test_every_metric_has_a_positive_threshold_and_a_unit() -> None:
    names = [m.name for m in qr.METRICS]
    assert len(names) == len(set(names))
    assert all(m.threshold > 0 and m.unit and m.description for m in qr.METRICS)


def test_invalid_samples_are_refused() -> None:
    s = sample()
    with pytest.raises(ValueError, match="heads must have shape"):
        qr.MotionSample(s.rig, s.world_matrix, s.heads[:, :3], s.tails, s.rotations, FPS, s.phases)
    with pytest.raises(ValueError, match="chain must have shape"):
        qr.MotionSample(s.rig, s.world_matrix, s.heads, s.tails, s.rotations, FPS, s.phases, chain=np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match="fps"):
        qr.MotionSample(s.rig, s.world_matrix, s.heads, s.tails, s.rotations, 0.0, s.phases)


def test_strike_report_is_the_report_of_the_strikes_sample() -> None:
    params = StrikeParams()
    strike = plan_strike(RIG, Weapon(), Target(position=(0.4, -1.6, 0.0)), np.eye(4), params, strike_footwork)
    report = qr.strike_report(strike)
    again = qr.motion_report(qr.sample_from_strike(strike))
    assert report.values() == again.values()
    hand = strike.pose.heads[:, RIG.index("hand_r")]
    assert report["hand_speed"].value == pytest.approx(path_speed(hand, params.fps).max(), rel=1e-9)
    with pytest.raises(ValueError, match="no frames"):
        far = plan_strike(RIG, Weapon(), Target(position=(0.0, -9.0, 0.0)), np.eye(4), params, strike_footwork)
        qr.strike_report(far)


def test_a_strikes_sample_keeps_the_strikes_own_solve_pose_and_body_capsules() -> None:
    world = world_matrix(40.0, 0.01, (1.0, 2.0, 0.0))
    rot = world[:3, :3] / 0.01
    armature = transform_rig(RIG, rot.T, 100.0, np.zeros(3))
    target = Target(position=tuple(rot @ [0.3, -1.6, 0.0] + world[:3, 3]))
    strike = plan_strike(armature, Weapon(), target, world, StrikeParams(), strike_footwork)
    strike = attach_chain(strike, Weapon(), target)
    s = qr.sample_from_strike(strike)
    assert strike.body_capsules is not None and strike.body_capsules.a.shape[0] == strike.frame_count
    assert s.frame is strike.frame and s.pose is strike.pose and s.body_capsules is strike.body_capsules
    assert s.solve_pose() is strike.pose
    # rebuilt from the world arrays alone (as Blender's read-back is), the metrics agree to rounding
    rebuilt = qr.motion_report(dataclasses.replace(s, frame=None, pose=None, body_capsules=None))
    kept = qr.motion_report(s)
    assert [m.name for m in kept.metrics] == [m.name for m in rebuilt.metrics] and "head_in_body" in kept
    for m in kept.metrics:
        assert rebuilt[m.name].value == pytest.approx(m.value, rel=1e-9, abs=1e-9), m.name
    with pytest.raises(ValueError, match="frame and pose come together"):
        dataclasses.replace(s, frame=None)


# --------------------------------------------------------------------------------------------------
# the reduced grid (solvers.bench.quality_grid, which scripts/quality.py runs)


REDUCED = quality_grid.grid(reduced=True)
# Cases that fail a threshold because of the solver, not the metric: reported with their numbers, not hidden
# by a looser threshold. Keyed by band/zone/height/type; not strict, so a solver fix shows as XPASS rather than
# breaking the suite.
KNOWN_FAILURES: dict[str, str] = {}  # case name prefix -> why it fails (none since the lunge's spin centre)


@pytest.fixture(scope="module")
def reduced_results():
    return {r.case.name: r for r in quality_grid.run_grid(REDUCED)}


def _marks(name: str) -> list:
    reason = next((why for key, why in KNOWN_FAILURES.items() if name.startswith(key)), None)
    return [pytest.mark.xfail(reason=reason, strict=False)] if reason else []


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(c.name, marks=_marks(c.name), id=c.name) for c in REDUCED])
def test_the_reduced_grid_passes_every_threshold(reduced_results, name: str) -> None:
    r = reduced_results[name]
    assert r.decision_ok, f"{name}: decided {r.decision}/{r.zone}"
    if r.report is None:
        assert r.case.band == "out_of_reach"
        return
    failures = [f"{m.name} = {m.value:.4g} {m.unit} > {m.threshold:.4g}" for m in r.report.failures]
    assert not failures, f"{name}: " + "; ".join(failures)


def test_the_reduced_grid_covers_every_band_zone_height_and_type() -> None:
    assert {c.band for c in REDUCED} == set(quality_grid.BANDS)
    assert {c.zone for c in REDUCED} == set(quality_grid.ZONES)
    assert {c.height for c in REDUCED} == set(quality_grid.HEIGHTS)
    assert {c.strike_type for c in REDUCED} == set(quality_grid.STRIKE_TYPES)


@pytest.mark.slow
def test_outputs_are_written_and_the_contact_sheet_is_not_blank(reduced_results, tmp_path) -> None:
    import matplotlib.image

    results = list(reduced_results.values())
    paths = write_outputs(results, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert len(data["cases"]) == len(REDUCED) and data["summary"]["cases"] == len(REDUCED)
    assert set(data["thresholds"]) == {m.name for m in qr.METRICS}
    markdown = paths["markdown"].read_text()
    assert all(c.name in markdown for c in REDUCED)
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically: no temporary left behind
    for key in ("contact_sheet", "profiles"):
        image = matplotlib.image.imread(paths[key])[..., :3]
        assert image.shape[0] > 300 and image.shape[1] > 600
        grey = image.mean(axis=-1)
        inked = float(np.mean(grey < 0.9))  # share of pixels that are not (near) white
        assert 0.01 < inked < 0.6, (key, inked)
        assert float(grey.std()) > 0.05, key
        hand_blue = np.linalg.norm(image - np.array([0x24, 0x71, 0xA3]) / 255.0, axis=-1) < 0.15
        assert float(np.mean(hand_blue)) > 2e-4, key  # the hand's paths (blue in both sheets) are drawn


def test_math_of_a_target_angle() -> None:
    """The grid places each target at its zone's angle and its band's distance (a check of the set-up)."""
    c = next(c for c in REDUCED if c.zone == "left")
    x, y = c.target.position[:2]
    assert math.degrees(math.atan2(x, -y)) == pytest.approx(c.angle)
    assert math.hypot(x, y) - c.target.radius == pytest.approx(c.distance)


def test_the_quality_script_runs_only_the_chosen_bands_and_zones(tmp_path) -> None:
    """``scripts/quality.py --bands/--zones`` solves and draws only those cases (the README's sheet of the
    behind-zone lunges is made so); a choice no case has is refused with a message, exit status 2."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "quality.py"
    run = [sys.executable, str(script), "--reduced", "--bands", "out_of_reach", "--out", str(tmp_path)]
    done = subprocess.run(run, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    cases = json.loads((tmp_path / "quality.json").read_text())["cases"]
    assert [c["case"].split("/")[0] for c in cases] == ["out_of_reach"]
    none = [sys.executable, str(script), "--reduced", "--bands", "lunge", "--zones", "right", "--out", str(tmp_path)]
    refused = subprocess.run(none, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "no case of the grid" in refused.stderr
