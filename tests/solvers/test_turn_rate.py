"""No arm flips (issue 15): where the IK has a choice (the elbow's side about the shoulder→hand line, the
hand's roll), a bone never turns faster than an arm can, on the built-in fighter, a Mixamo-named one and the
cases a fuzz of in-range settings found flipping (up to 174° between two frames before the fix)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.decision import centre_of
from solvers.footwork import strike_footwork
from solvers.limbs import HAND_TURN_RATE, arm_turn_bound, rotation_angle, turn_about_line
from solvers.params import StrikeParams, Target, Weapon
from solvers.quality import report as qr
from solvers.quality.pose import bone_turns
from solvers.rig import Rig, normalized
from solvers.scene import bone_maps
from solvers.scene.fighter_rig import FIGHTER_ROLES, fighter_rig
from solvers.strike import plan_strike

FIGHTER = fighter_rig()


def mixamo_fighter() -> Rig:
    """The fighter's skeleton with Mixamo's names and no weapon sockets, as the Blender tests build it."""
    keep = [i for i, n in enumerate(FIGHTER.names) if not n.startswith("weapon_")]
    renamed = {FIGHTER_ROLES[r]: bone_maps.MIXAMO[r] for r in bone_maps.MIXAMO if r in FIGHTER_ROLES}
    names = tuple(renamed.get(FIGHTER.names[i], FIGHTER.names[i]) for i in keep)
    index = {old: new for new, old in enumerate(keep)}
    parents = np.array([index[FIGHTER.parents[i]] if FIGHTER.parents[i] >= 0 else -1 for i in keep])
    roles = bone_maps.require(bone_maps.MIXAMO, names)
    return Rig(names, parents, FIGHTER.heads[keep], FIGHTER.tails[keep], FIGHTER.rest_rotations[keep], roles)


def target_at(rig: Rig, angle_deg: float, distance: float) -> Target:
    """A target ``angle_deg`` to the fighter's left (negative: right) of its forward, ``distance`` m away."""
    c = centre_of(rig)
    a = math.radians(angle_deg)
    return Target(position=(c[0] + distance * math.sin(a), c[1] - distance * math.cos(a), 0.0))


def arm_turn_rates(strike) -> dict[str, float]:
    """Deg/s: the fastest turn against its parent of each arm bone (the quality report's measure)."""
    srig = strike.frame.rig
    turns = bone_turns(srig, strike.pose) * strike.fps
    return {
        f"{part}_{side}": float(turns[:, srig.index(f"{part}_{side}")].max())
        for part in ("upperarm", "lowerarm", "hand")
        for side in ("l", "r")
    }


# -- the rig: a Mixamo skeleton, a target near the left/behind border ----------------------------


@pytest.mark.parametrize("fps", [24.0, 30.0])
@pytest.mark.parametrize("distance", [1.0, 1.6])  # a step back and a lunge
def test_the_mixamo_arm_no_longer_flips_at_a_target_89_degrees_left(fps: float, distance: float) -> None:
    """Before: the right upper arm turned 105–146° between two frames just before the impact (2,500–4,400°/s)
    with the default settings. Now no bone turns faster than the report's limit, and the upper arm, whose
    pole swung round it, no faster than the IK's own bound."""
    rig = mixamo_fighter()
    strike = plan_strike(
        rig, Weapon(), target_at(rig, 89.0, distance), np.eye(4), StrikeParams(fps=fps), strike_footwork
    )
    report = qr.strike_report(strike)
    assert report["bone_turn_rate"].passed and report["bone_turn_step"].passed, report.table()
    rates = arm_turn_rates(strike)
    assert rates["upperarm_r"] / fps <= math.degrees(arm_turn_bound(fps)) * (1 + 1e-9), rates


# -- cases a fuzz of in-range settings on the built-in fighter found flipping ----------------------------

# (settings that differ from the defaults, target position, the arm bone that flipped, its turn before): the
# pole swinging round the arm's line (a hand path sweeping the line past it, or a pole point hung near the
# shoulder), or the handle wanted along the forearm (the roll that brings it round is undefined there)
FUZZ_FLIPS = {
    "pole swept past, near the impact": (
        dict(fps=24.0, windup_time=0.803, strike_time=0.553, follow_time=0.183, recovery_time=0.436,
             swing_angle=-4.411, windup_deviation=0.595, windup_scale=0.895, quality=0.701, height_coef=-0.219,
             elbow_pole_offset=-14.084, wrist_cone=34.852, twist_limit=85.386, windup_twist=56.27,
             drive_twist=44.358),
        (-0.336, -0.368, 0.0), "upperarm_r", 174.3,
    ),
    "pole near the shoulder, wind-up": (
        dict(strike_type="overhead", windup_time=0.237, strike_time=0.244, follow_time=0.173,
             recovery_time=0.889, swing_angle=61.151, windup_deviation=0.726, windup_scale=1.409, quality=0.482,
             height_coef=1.455, elbow_pole_offset=-71.795, wrist_cone=34.752, twist_limit=105.922,
             windup_twist=41.453, drive_twist=42.005),
        (0.703, 0.502, 0.0), "upperarm_r", 171.7,
    ),
    "left hand, pole swept past": (
        dict(strike_side="l", windup_time=0.238, strike_time=0.26, follow_time=0.187, recovery_time=0.464,
             swing_angle=-56.192, windup_deviation=0.471, windup_scale=1.194, quality=0.537, height_coef=1.56,
             elbow_pole_offset=64.758, wrist_cone=34.481, twist_limit=23.89, windup_twist=46.092,
             drive_twist=10.801),
        (-1.456, -0.827, 0.0), "upperarm_l", 164.0,
    ),
    "left overhead at 24 fps": (
        dict(strike_type="overhead", strike_side="l", fps=24.0, windup_time=0.865, strike_time=0.248,
             follow_time=0.349, recovery_time=0.684, swing_angle=-50.977, windup_deviation=0.793,
             windup_scale=1.135, quality=0.367, height_coef=0.941, elbow_pole_offset=-23.536, wrist_cone=37.486,
             twist_limit=94.496, windup_twist=2.324, drive_twist=34.952),
        (0.957, -1.717, 0.0), "upperarm_l", 161.9,
    ),
    "handle wanted along the forearm (left)": (
        dict(strike_type="overhead", strike_side="l", windup_time=0.559, strike_time=0.315, follow_time=0.144,
             recovery_time=0.363, swing_angle=-32.429, windup_deviation=0.314, windup_scale=0.707, quality=0.704,
             height_coef=1.707, elbow_pole_offset=49.44, wrist_cone=73.291, twist_limit=95.927,
             windup_twist=35.819, drive_twist=41.296),
        (1.394, -0.556, 0.0), "hand_l", 100.6,
    ),
    "handle wanted along the forearm (right, 24 fps)": (
        dict(fps=24.0, windup_time=0.57, strike_time=0.308, follow_time=0.4, recovery_time=0.825,
             swing_angle=-72.35, windup_deviation=0.162, windup_scale=0.432, quality=0.547, height_coef=-0.324,
             elbow_pole_offset=44.873, wrist_cone=68.362, twist_limit=108.241, windup_twist=40.98,
             drive_twist=26.799),
        (0.065, 1.811, 0.0), "hand_r", 102.3,
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", list(FUZZ_FLIPS))
def test_a_case_the_fuzz_found_flipping_turns_its_arm_within_the_bound(name: str) -> None:
    """The bone that flipped (100–174° between two frames, 2,400–5,200°/s, on d7271f9) turns no faster than
    the IK's bound now."""
    settings_, position, bone, _before_deg = FUZZ_FLIPS[name]
    params = StrikeParams(**settings_)
    strike = plan_strike(FIGHTER, Weapon(), Target(position=position), np.eye(4), params, strike_footwork)
    rates = arm_turn_rates(strike)
    bound = arm_turn_bound(params.fps, HAND_TURN_RATE) if bone.startswith("hand") else arm_turn_bound(params.fps)
    assert rates[bone] / params.fps <= math.degrees(bound) * (1 + 1e-9), rates


# -- a property over in-range settings --------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(
    strike_type=st.sampled_from(["side_swing", "overhead"]),
    side=st.sampled_from(["r", "l"]),
    fps=st.sampled_from([24.0, 30.0, 60.0]),
    strike_time=st.floats(0.15, 0.6),
    swing_angle=st.floats(-75.0, 75.0),
    windup_deviation=st.floats(0.0, 1.0),
    pole_offset=st.floats(-90.0, 90.0),
    angle=st.floats(-180.0, 180.0),
    distance=st.floats(0.6, 2.4),
)
def test_where_the_elbow_has_a_choice_the_upper_arm_never_turns_faster_than_the_bound(
    strike_type: str,
    side: str,
    fps: float,
    strike_time: float,
    swing_angle: float,
    windup_deviation: float,
    pole_offset: float,
    angle: float,
    distance: float,
) -> None:
    """For each arm and frame, the upper arm turns against its parent by at most arm_turn_bound(fps), or, where
    the hand's path alone forces more, by the least any side of the elbow allows (measured from the pose:
    the upper arm turned about the shoulder→wrist line, the elbow's free direction)."""
    params = StrikeParams(
        strike_type=strike_type,
        strike_side=side,
        fps=fps,
        strike_time=strike_time,
        swing_angle=swing_angle,
        windup_deviation=windup_deviation,
        elbow_pole_offset=pole_offset,
    )
    strike = plan_strike(FIGHTER, Weapon(), target_at(FIGHTER, angle, distance), np.eye(4), params, strike_footwork)
    if not strike.frame_count:
        return
    srig, pose = strike.frame.rig, strike.pose
    bound = arm_turn_bound(fps)
    for arm_side in ("l", "r"):
        upper, wrist = srig.index(f"upperarm_{arm_side}"), srig.index(f"hand_{arm_side}")
        parent = srig.parents[upper]
        relative = np.swapaxes(pose.rotations[:, parent], -1, -2) @ pose.rotations[:, upper]
        line = normalized(pose.heads[:, wrist] - pose.heads[:, upper])
        turns = rotation_angle(np.swapaxes(relative[:-1], -1, -2) @ relative[1:])
        for f in range(1, strike.frame_count):
            local_line = pose.rotations[f, parent].T @ line[f]
            along, reach, _ = turn_about_line(relative[f - 1], relative[f], local_line)
            least = math.acos(np.clip(0.5 * (along + reach - 1.0), -1.0, 1.0))
            turn = float(turns[f - 1])
            assert turn <= max(bound, least) + 1e-6, (arm_side, f, math.degrees(turn), math.degrees(least))
