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
    assert (fps.unit, fps.default, fps.min, fps.max) == ("1/s", 30.0, 23.976, 240.0)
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
        ("fps", 10.0, "23.976 to 240.0"),
        ("fps", 23.9, "23.976 to 240.0"),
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
    at_bound = value in (np.float32(spec.min), np.float32(spec.max))  # a bound as float32 stores it
    ok = math.isfinite(value) and (spec.min <= value <= spec.max or at_bound)
    if spec.name == "twist_shares":
        ok = ok and value + sum(spec.default[1:]) > 0
    if ok:
        StrikeParams(**{spec.name: candidate})
    else:
        with pytest.raises(ValueError, match=spec.name):
            StrikeParams(**{spec.name: candidate})


# --------------------------------------------------------------------------------------------------
# the bounds as the Blender panel stores them: float32


def _bounded_fields() -> list[tuple[type, str, str, float]]:
    """(class, field, "min" or "max", bound) for every numeric field of Weapon, Target and StrikeParams."""
    out = []
    for cls in (Weapon, Target, StrikeParams):
        for spec in describe_fields(cls):
            if spec.unit in ("choice", "bool"):
                continue
            for side in ("min", "max"):
                bound = getattr(spec, side)
                if bound is not None:
                    out.append((cls, spec.name, side, bound))
    return out


BOUNDED = _bounded_fields()
# What the zone angles' ordering (right_min < front_min <= 0 <= front_max < left_max) needs next to a bound.
ZONE_COMPANIONS = {
    ("front_min_angle", "min"): {"right_min_angle": -180.0},
    ("front_max_angle", "max"): {"left_max_angle": 180.0},
}
# Bounds the ordering itself excludes: left_max_angle > front_max_angle >= 0, right_min_angle < front_min_angle <= 0.
ORDERING_EXCLUDES = {("left_max_angle", "min"), ("right_min_angle", "max")}


def _make(cls: type, name: str, side: str, value: float):
    default = next(s.default for s in describe_fields(cls) if s.name == name)
    candidate = (value, *default[1:]) if isinstance(default, tuple) else value
    return cls(**{name: candidate, **ZONE_COMPANIONS.get((name, side), {})})


def _stored(obj, name: str) -> float:
    value = getattr(obj, name)
    return value[0] if isinstance(value, tuple) else value


def test_every_numeric_field_is_covered() -> None:
    names = {(cls.__name__, name) for cls, name, _, _ in BOUNDED}
    assert {("Weapon", "head_radius"), ("StrikeParams", "crouch"), ("StrikeParams", "fps")} <= names
    assert ("Target", "half_height") in names and ("StrikeParams", "twist_shares") in names
    assert len(BOUNDED) == 2 * len(names)  # every bounded field has both bounds


@pytest.mark.parametrize(
    ("cls", "name", "side", "bound"), BOUNDED, ids=[f"{c.__name__}.{n}-{s}" for c, n, s, _ in BOUNDED]
)
@settings(max_examples=15, deadline=None)
@given(offset=st.floats(-0.5, 0.5), excess=st.floats(1.0, 1000.0))
def test_a_bound_rounded_to_float32_is_the_bound_and_beyond_it_is_refused(
    cls: type, name: str, side: str, bound: float, offset: float, excess: float
) -> None:
    """A bound typed into (or dragged to in) the Blender panel is stored as float32: within that rounding
    it is accepted and stored as the bound itself (or as the float32 value where that is inside the range);
    a value clearly beyond is refused with a message naming the field and its range."""
    spec = next(s for s in describe_fields(cls) if s.name == name)
    inside = (spec.min, spec.max)
    as_float32 = float(np.float32(bound))
    # any float64 that float32 cannot tell from the bound, as a panel (or a script reading one) may pass
    near = as_float32 + offset * float(np.spacing(np.float32(abs(bound))))
    whole = isinstance(spec.default, int)  # link_count: a whole number (an IntProperty in the panel), exact
    for value in (as_float32,) if whole else (as_float32, near):
        if np.float32(value) != np.float32(bound):
            continue
        if (name, side) in ORDERING_EXCLUDES:
            with pytest.raises(ValueError, match="must be ordered") as err:
                _make(cls, name, side, value)
            assert "out of range" not in str(err.value)
            continue
        obj = _make(cls, name, side, value)
        expected = min(max(value, inside[0]), inside[1])  # the bound exactly when float32 put it outside
        assert _stored(obj, name) == expected, (value, _stored(obj, name))
        assert inside[0] <= _stored(obj, name) <= inside[1]
    step = 1e-3 * max(1.0, abs(bound)) * excess
    beyond = bound - step if side == "min" else bound + step
    with pytest.raises(ValueError) as err:
        _make(cls, name, side, beyond)
    text = str(err.value)
    assert f"{cls.__name__}.{name}" in text, text
    assert f"allowed range: {spec.min} to {spec.max}" in text, text


@pytest.mark.parametrize(
    ("make", "field", "bound"),
    [
        (lambda v: StrikeParams(crouch=v), "crouch", 0.3),
        (lambda v: StrikeParams(strike_time=v), "strike_time", 0.08),
        (lambda v: Weapon(head_radius=v), "head_radius", 0.01),
        (lambda v: Weapon(head_radius=v), "head_radius", 0.3),
    ],
)
def test_the_panel_values_of_the_issue_are_the_bounds(make, field: str, bound: float) -> None:
    stored = float(np.float32(bound))  # e.g. 0.30000001192092896 for 0.3
    assert stored != bound
    assert getattr(make(stored), field) == bound
    with pytest.raises(ValueError, match=rf"{field} = .* is out of range; allowed range: "):
        make(bound + 1e-6 if stored > bound else bound - 1e-6)  # beyond float32 rounding: still refused
