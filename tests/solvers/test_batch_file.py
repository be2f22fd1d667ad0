"""The batch file's schema (solvers.batch_file), read and checked without Blender."""

from __future__ import annotations

from pathlib import Path

import pytest

from solvers.batch_file import (
    DEFAULT_GAP,
    BatchFileError,
    StrikeSpec,
    batch_from_targets,
    check_parameter,
    load_batch,
    parameter_fields,
    parse_batch,
    renumber,
    sanitize_name,
)
from solvers.scene.fighter_rig import FIGHTER_HEIGHT

ROOT = Path(__file__).resolve().parents[2]


def one(entry: dict, **top) -> StrikeSpec:
    (spec,) = parse_batch({"strike": [entry], **top}).strikes
    return spec


def test_the_example_batch_reads_as_its_comments_say():
    batch = load_batch(ROOT / "scripts" / "example_batch.toml")
    assert [s.name for s in batch.strikes] == ["side_front", "side_right", "overhead_front", "long_flail"]
    assert batch.gap_frames == 10 and not any(s.problem for s in batch.strikes)
    front, right, overhead, long_flail = batch.strikes
    assert front.target is None and front.parameters == {"quality": 1.0} and front.height == FIGHTER_HEIGHT
    assert right.target == (-0.6, -1.4, 0.0) and right.parameters["swing_angle"] == 25.0
    assert overhead.strike_type == "overhead"
    assert long_flail.fighter == "new" and long_flail.origin == (3.0, 0.0, 0.0) and long_flail.height == 1.9


def test_defaults_are_what_an_entry_leaves_out():
    spec = one({"name": "a"}, defaults={"strike_type": "OVERHEAD", "parameters": {"quality": 0.5}})
    assert spec.strike_type == "overhead" and spec.parameters == {"quality": 0.5} and spec.fighter == "shared"
    assert parse_batch({"strike": [{}]}).gap_frames == DEFAULT_GAP


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ({"colour": "red"}, "unknown key(s) colour"),
        ({"parameters": {"swing_angle": 1e40}}, "swing_angle = 1e+40 is out of range"),
        ({"parameters": {"link_count": 12}}, 'only with fighter = "new"'),
        ({"parameters": {"no_such": 1}}, "unknown parameter(s) no_such"),
        ({"target": [0, 1]}, "target must be three numbers"),
        ({"target": [0, 1e6, 0]}, "target must be three numbers"),
        ({"strike_type": "uppercut"}, "strike_type must be one of side_swing, overhead"),
        ({"height": 9.0}, "height = 9.0 is out of range; allowed range: 1.0 to 2.5 m"),
        ({"target_radius": -1.0}, "target_radius = -1.0 is out of range; allowed range: 0.05 to 2.0 m"),
    ],
)
def test_a_bad_entry_is_a_strike_with_a_problem_not_an_error(entry, problem):
    spec = one({"name": "x", **entry})
    assert spec.problem is not None and problem in spec.problem, spec.problem


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"strike": []}, "needs at least one [[strike]] table"),
        ({"strike": [{}], "colour": 1}, "unknown top-level key(s) colour"),
        ({"strike": [{}], "gap_frames": -1}, "gap_frames = -1 is out of range; allowed range: 0 to 1000"),
        ({"strike": [{}], "defaults": {"name": "a"}}, "[defaults] takes only"),
        ({"strike": [{"name": "A b"}, {"name": "a_B"}]}, "two strikes are named 'a_B' ('A b' and 'a_B')"),
    ],
)
def test_a_bad_file_is_refused_as_a_whole(data, message):
    with pytest.raises(BatchFileError) as error:
        parse_batch(data, "my.toml")
    assert str(error.value).startswith("my.toml: ") and message in str(error.value)


def test_names_are_safe_for_files_actions_and_tracks():
    assert sanitize_name("../front chest!") == "_front_chest_"
    assert sanitize_name("...") == "strike" and len(sanitize_name("x" * 100)) == 60


def test_a_value_a_float32_bound_rounds_to_is_the_bound():
    spec = parameter_fields()["swing_angle"]
    check_parameter("swing_angle", float(spec.max) + 1e-12, spec)  # what Blender stores for it
    with pytest.raises(ValueError, match="allowed range"):
        check_parameter("swing_angle", float(spec.max) + 1.0, spec)


def test_target_strikes_are_numbered_on_from_the_file():
    batch = batch_from_targets([[0, -1.5, 0], [1, -1.5, 0]], "overhead", 5)
    assert [s.name for s in batch.strikes] == ["strike_01", "strike_02"] and batch.gap_frames == 5
    assert [s.name for s in renumber(batch, {"strike_01", "strike_03"}).strikes] == ["strike_02", "strike_04"]


def test_a_missing_or_broken_file_says_so(tmp_path):
    with pytest.raises(BatchFileError, match="batch file not found"):
        load_batch(tmp_path / "none.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[[strike]\n")
    with pytest.raises(BatchFileError, match="cannot read batch file"):
        load_batch(broken)
