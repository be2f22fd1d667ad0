"""Strike inputs: defaults, documented ranges, validation errors that name the field and its range."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.params import STRIKE_TYPES, TYPE_DEFAULTS, StrikeParams, Target, Weapon, describe_fields


def test_weapon_defaults_and_length() -> None:
    w = Weapon()
    assert (w.handle_length, w.chain_length, w.link_count, w.head_radius, w.head_mass) == (0.5, 0.4, 10, 0.04, 1.5)
    assert w.length == pytest.approx(0.94)


def test_describe_fields_lists_unit_default_range_description() -> None:
    specs = {s.name: s for s in describe_fields(StrikeParams)}
    fps = specs["fps"]
    assert (fps.unit, fps.default, fps.min, fps.max) == ("1/s", 30.0, 24.0, 240.0)
    assert specs["twist_shares"].default == (0.6, 0.4, 0.3, 0.2)
    assert specs["strike_type"].choices == STRIKE_TYPES
    assert specs["strike_radius"].optional and specs["strike_radius"].default is None
    assert specs["front_min_angle"].default == -20.0 and specs["front_max_angle"].default == 30.0
    assert specs["left_max_angle"].default == 90.0 and specs["right_min_angle"].default == -80.0
    for spec in specs.values():
        assert spec.description, spec.name
        assert spec.unit, spec.name
        if spec.unit not in ("choice", "bool"):
            assert spec.min is not None and spec.max is not None, spec.name
    weapon = {s.name: s for s in describe_fields(Weapon)}
    assert (weapon["chain_length"].min, weapon["chain_length"].max) == (0.05, 3.0)
    assert (weapon["link_count"].min, weapon["link_count"].max) == (2, 64)


def test_every_numeric_default_lies_in_its_range() -> None:
    for cls in (Weapon, StrikeParams):
        for spec in describe_fields(cls):
            if spec.default is None or spec.unit in ("choice", "bool"):
                continue
            values = spec.default if isinstance(spec.default, tuple) else (spec.default,)
            for v in values:
                assert spec.min <= v <= spec.max, spec.name


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("fps", 10.0, "24.0 to 240.0"),
        ("fps", math.nan, "finite"),
        ("fps", math.inf, "finite"),
        ("quality", 1.5, "0.0 to 1.0"),
        ("swing_angle", 80.0, "-75.0 to 75.0"),
        ("windup_time", 0.0, "0.1 to 3.0"),
        ("strike_type", "uppercut", "side_swing, overhead"),
        ("strike_side", "x", "r, l"),
        ("return_to_stance", 1, "True or False"),
        ("twist_shares", (0.6, 0.4, -0.3, 0.2), "twist_shares[2]"),
        ("twist_shares", (0.0, 0.0, 0.0, 0.0), "sum > 0"),
        ("front_max_angle", 95.0, "front_max_angle"),
        ("crouch", "a lot", "must be a number"),
    ],
)
def test_invalid_strike_params_name_field_and_range(field: str, value: object, fragment: str) -> None:
    with pytest.raises(ValueError) as err:
        StrikeParams(**{field: value})
    text = str(err.value)
    assert field.split("[")[0] in text or "zone angles" in text
    assert fragment in text


def test_zone_boundaries_must_be_ordered() -> None:
    with pytest.raises(ValueError, match="right_min_angle < front_min_angle"):
        StrikeParams(right_min_angle=-30.0, front_min_angle=-20.0, front_max_angle=30.0, left_max_angle=20.0)
    with pytest.raises(ValueError, match="too_close_radius"):
        StrikeParams(too_close_radius=2.0, strike_radius=1.0)
    with pytest.raises(ValueError, match="lunge_radius"):
        StrikeParams(lunge_radius=1.0, strike_radius=2.0)


def test_weapon_and_target_validation() -> None:
    with pytest.raises(ValueError, match=r"Weapon.chain_length = 5.0 is out of range; allowed range: 0.05 to 3.0 m"):
        Weapon(chain_length=5.0)
    with pytest.raises(ValueError, match="Weapon.link_count must be a whole number"):
        Weapon(link_count=3.5)
    with pytest.raises(ValueError, match="Target.half_height"):
        Target(half_height=0.1)
    with pytest.raises(ValueError, match="Target.position"):
        Target(position=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="Target.position"):
        Target(position=(0.0, 1.0))
    with pytest.raises(ValueError, match="Target.facing"):
        Target(facing=(0.0, 0.0, 0.0))
    assert Target(facing=(0.0, 3.0, 0.0)).facing == (0.0, 1.0, 0.0)


def test_normalised_shares_of_formula_3_5() -> None:
    shares = StrikeParams().normalized_shares
    np.testing.assert_allclose(shares, np.array([0.6, 0.4, 0.3, 0.2]) / 1.5)
    assert shares.sum() == pytest.approx(1.0)


def test_phase_times_total_and_no_return() -> None:
    p = StrikeParams(windup_time=0.4, strike_time=0.2, follow_time=0.2, recovery_time=0.2, total_time=2.0)
    assert p.phase_times == pytest.approx((0.8, 0.4, 0.4, 0.4))
    q = StrikeParams(return_to_stance=False)
    assert q.phase_times[3] == 0.0


def test_blow_type_defaults_for_alpha_and_k() -> None:
    for kind in STRIKE_TYPES:
        p = StrikeParams(strike_type=kind)
        assert p.alpha == TYPE_DEFAULTS[kind]["swing_angle"]
        assert p.k == TYPE_DEFAULTS[kind]["height_coef"]
    assert StrikeParams(swing_angle=10.0, height_coef=-1.0).alpha == 10.0
    assert StrikeParams(swing_angle=10.0, height_coef=-1.0).k == -1.0


def test_replace_revalidates() -> None:
    with pytest.raises(ValueError, match="quality"):
        dataclasses.replace(StrikeParams(), quality=-0.1)


_NUMERIC = [s for s in describe_fields(StrikeParams) if s.unit not in ("choice", "bool") and s.min is not None]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(_NUMERIC), st.floats(allow_nan=True, allow_infinity=True, width=32))
def test_any_value_is_accepted_iff_in_range(spec, value: float) -> None:
    if spec.name in ("front_min_angle", "front_max_angle", "left_max_angle", "right_min_angle"):
        return  # cross-field ordering, covered above
    candidate = (value, *spec.default[1:]) if isinstance(spec.default, tuple) else value
    ok = math.isfinite(value) and spec.min <= value <= spec.max
    if spec.name == "twist_shares":
        ok = ok and value + sum(spec.default[1:]) > 0
    if ok:
        StrikeParams(**{spec.name: candidate})
    else:
        with pytest.raises(ValueError, match=spec.name):
            StrikeParams(**{spec.name: candidate})
