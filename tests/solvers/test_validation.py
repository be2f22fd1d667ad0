"""One range per quantity: every module that takes it refuses and accepts the same values, by name."""

from __future__ import annotations

import numpy as np
import pytest

from solvers.chain.simulate import simulate_chain
from solvers.chain.spec import ChainSpec
from solvers.params import StrikeParams, Weapon, describe_fields
from solvers.quality.chain import head_speed_profile
from solvers.validation import FPS, LINK_COUNT, Range, check_count, check_number

HANGING = np.tile([0.0, 0.0, 1.5], (3, 1))


def _takers_of_fps():
    """Everything that takes a strike's frame rate, called with ``fps``."""
    return {
        "StrikeParams": lambda fps: StrikeParams(fps=fps),
        "simulate_chain": lambda fps: simulate_chain(HANGING, ChainSpec(), fps, substeps=1),
        "head_speed_profile": lambda fps: head_speed_profile(np.zeros((3, 4, 3)), fps),
    }


@pytest.mark.parametrize("taker", sorted(_takers_of_fps()))
def test_every_taker_of_a_frame_rate_has_the_one_range(taker: str) -> None:
    call = _takers_of_fps()[taker]
    for fps in (FPS.lo, 24000 / 1001, 30, FPS.hi):
        call(fps)
    for fps in (FPS.lo - 0.001, FPS.hi + 0.001, 1.0, 1000.0, 0.0):
        with pytest.raises(ValueError, match=rf"fps = .* is out of range; allowed range: {FPS.text()}"):
            call(fps)


def test_the_panel_shows_the_range_the_solver_checks() -> None:
    fields = {f.name: f for f in describe_fields(StrikeParams) + describe_fields(Weapon)}
    assert fields["fps"].allowed is FPS and (fields["fps"].min, fields["fps"].max) == (FPS.lo, FPS.hi)
    assert fields["link_count"].allowed is LINK_COUNT


@pytest.mark.parametrize("name", ["chain_length", "link_count", "link_mass", "head_mass", "head_radius"])
def test_the_weapon_and_its_chain_take_the_same_sizes(name: str) -> None:
    allowed = next(f.allowed for f in describe_fields(Weapon) if f.name == name)
    for value in (allowed.lo, allowed.hi):
        Weapon(**{name: value})
        ChainSpec(**{name: value})
    step = 1 if allowed.integer else 1e-4
    for value in (allowed.lo - step, allowed.hi + step):
        with pytest.raises(ValueError, match=f"{name} = .* allowed range: {allowed.text()}"):
            Weapon(**{name: value})
        with pytest.raises(ValueError, match=f"{name} = .* allowed range: {allowed.text()}"):
            ChainSpec(**{name: value})


def test_a_bound_as_blender_stores_it_is_the_bound() -> None:
    assert check_number("fps", float(np.float32(FPS.lo)), FPS) == FPS.lo  # float32 rounds 23.976 down
    with pytest.raises(ValueError, match="fps must be finite; allowed range: 23.976 to 240.0 1/s"):
        check_number("fps", float("nan"), FPS)
    with pytest.raises(ValueError, match="fps must be a number"):
        check_number("fps", "30", FPS)


def test_a_count_is_an_integer() -> None:
    frames = Range(0, 10, integer=True)
    assert check_count("frames", np.int64(3), frames) == 3
    for bad in (3.0, True, "3"):
        with pytest.raises(ValueError, match=r"frames must be an integer; allowed range: 0 to 10"):
            check_count("frames", bad, frames)
    with pytest.raises(ValueError, match="frames = 11 is out of range; allowed range: 0 to 10"):
        check_count("frames", 11, frames)
