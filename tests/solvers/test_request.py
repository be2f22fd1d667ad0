"""StrikeRequest (solvers.request): its fields are checked when it is made, and the planners take only one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from solvers.footwork import strike_footwork
from solvers.params import StrikeParams, Target, Weapon
from solvers.request import StrikeRequest
from solvers.scene.fighter_rig import fighter_rig
from solvers.strike import plan_strike, strike_planner

FIGHTER = fighter_rig()
REQUEST = StrikeRequest(FIGHTER, Weapon(), Target(), np.eye(4), StrikeParams(), strike_footwork)
SHEARED = np.eye(4)
SHEARED[0, 1] = 0.5


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("rig", "fighter", r"rig must be a solvers.rig.Rig; got str"),
        ("weapon", None, r"weapon must be a solvers.params.Weapon; got NoneType"),
        ("target", (0.0, -1.5, 0.0), r"target must be a solvers.params.Target; got tuple"),
        ("params", {"fps": 30.0}, r"params must be a solvers.params.StrikeParams; got dict"),
        ("footwork", "planted", r"footwork must be None or a callable taking a FootworkRequest"),
        ("world_matrix", np.eye(3), r"world_matrix must have shape \(4, 4\)"),
        ("world_matrix", SHEARED, r"world_matrix must have a uniform scale"),
    ],
)
def test_a_broken_field_is_refused_by_name_when_the_request_is_made(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        replace(REQUEST, **{field: value})


def test_the_defaults_and_a_read_only_copy_of_the_world_matrix() -> None:
    world = np.eye(4, dtype=np.float32)
    request = StrikeRequest(FIGHTER, Weapon(), Target(), world, None)
    assert request.params == StrikeParams() and request.footwork is None
    assert request.world_matrix.dtype == float and not request.world_matrix.flags.writeable
    world[0, 3] = 1.0  # the caller's matrix is not the request's
    assert request.world_matrix[0, 3] == 0.0


def test_plan_strike_is_the_planner_of_its_request() -> None:
    target = Target(position=(0.4, -1.3, 0.0))
    direct = plan_strike(FIGHTER, Weapon(), target, np.eye(4), StrikeParams(strike_type="overhead"))
    staged = strike_planner(StrikeRequest(FIGHTER, Weapon(), target, np.eye(4), StrikeParams(strike_type="overhead")))
    again = staged(None)
    assert np.array_equal(again.local_quats, direct.local_quats)
    assert np.array_equal(again.handle_tip, direct.handle_tip)
    with pytest.raises(ValueError, match=r"request must be a solvers.request.StrikeRequest; got tuple"):
        strike_planner((FIGHTER, Weapon(), target, np.eye(4)))
