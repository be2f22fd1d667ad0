"""A bake batch as plain data: the TOML file's schema (see scripts/bake.py's docstring), read and checked
without Blender.

Every value a strike may set is checked here against the solver's own ranges, before Blender sees it:
Blender's properties clamp a value out of their range without a word, so the solver would never refuse it.
A mistake in the file as a whole raises ``BatchFileError``; a bad strike becomes a ``StrikeSpec`` with a
``problem``, which the bake reports and skips.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from .params import STRIKE_TYPES, FieldSpec, StrikeParams, Target, Weapon, describe_fields
from .scene.fighter_rig import FIGHTER_HEIGHT, HEIGHT_RANGE
from .validation import Range, check_count, check_number

DEFAULT_GAP = 10
GAP_FRAMES = Range(0, 1000, integer=True)  # frames between one strike and the next
FIGHTER_HEIGHTS = Range(*HEIGHT_RANGE, "m")  # a new fighter's
STRIKE_KEYS = {
    "name",
    "target",
    "target_radius",
    "target_half_height",
    "strike_type",
    "fighter",
    "origin",
    "height",
    "parameters",
}
DEFAULT_KEYS = STRIKE_KEYS - {"name", "target"}
TOP_KEYS = {"gap_frames", "defaults", "strike"}
SIZE_PARAMETERS = ("handle_length", "chain_length", "link_count", "head_radius")
NEW_FIGHTER_OPERATOR = (*SIZE_PARAMETERS, "head_mass")
EXTRA_PARAMETERS = ("bone_map", "chain_mode", "chain_quality")
NAME_MAX = 60
POSITION_LIMIT = 10000.0  # m: farther out Blender's single-precision locations are coarser than 1 mm


class BatchFileError(ValueError):
    """The batch file as a whole is unusable (nothing is baked); the message says where and why."""


@dataclass(frozen=True)
class StrikeSpec:
    """One strike to bake; ``problem`` is set when the batch entry itself is unusable."""

    name: str
    given_name: str
    target: tuple[float, float, float] | str | None = None
    target_radius: float | None = None
    target_half_height: float | None = None
    strike_type: str = "side_swing"
    fighter: str = "shared"
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    height: float = FIGHTER_HEIGHT
    parameters: dict = field(default_factory=dict)
    problem: str | None = None


@dataclass(frozen=True)
class Batch:
    strikes: list[StrikeSpec]
    gap_frames: int = DEFAULT_GAP


def sanitize_name(text: str) -> str:
    """A name safe as a file name, an action and an NLA track: [A-Za-z0-9_.-], no leading dot."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", str(text)).lstrip(".")
    return name[:NAME_MAX] or "strike"


def world_position(value, what: str) -> tuple[float, float, float]:
    """A world position: three numbers within ±POSITION_LIMIT (Blender would clamp a bigger one to
    3.4e38 without a word, and is coarse long before)."""
    if (
        not isinstance(value, list | tuple)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) and abs(v) <= POSITION_LIMIT for v in value)
    ):
        raise ValueError(
            f"{what} must be three numbers [x, y, z] from -{POSITION_LIMIT:g} to {POSITION_LIMIT:g} m, got {value!r}"
        )
    return (float(value[0]), float(value[1]), float(value[2]))


def _target_range(name: str) -> Range:
    """The allowed range of a target capsule's field (``radius``, ``half_height``), as the solver has it."""
    return next(f for f in describe_fields(Target) if f.name == name).allowed


def parameter_fields() -> dict[str, FieldSpec]:
    """The solver fields a batch file may set under ``parameters``, by name (``FieldSpec``: unit, range,
    choices); the Blender-only settings of EXTRA_PARAMETERS come on top."""
    specs = [f for f in describe_fields(StrikeParams) if f.name != "fps"]
    specs += describe_fields(Weapon)
    return {f.name: f for f in specs}


def check_parameter(name: str, value, spec) -> None:
    """Refuse, by name and allowed range, a value the solver would refuse, before Blender sees it:
    Blender's properties clamp without a word (the add-fighter operator ``chain_length = inf`` to 3 m and
    ``link_count = 100`` to 64, the strike settings to ±3.4e38), so the solver would never see it."""
    if spec.choices:
        if not isinstance(value, str) or value.lower() not in spec.choices:
            raise ValueError(f"{name} = {value!r}; allowed: {', '.join(spec.choices)}")
    elif spec.unit == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
    elif isinstance(spec.default, tuple):
        if not isinstance(value, list) or len(value) != len(spec.default):
            raise ValueError(f"{name} must be a list of {len(spec.default)} numbers, got {value!r}")
        for i, item in enumerate(value):
            check_number(f"{name}[{i}]", item, spec.allowed)
    else:
        check_number(name, value, spec.allowed)


def _strike_spec(entry: dict, index: int, defaults: dict, fields: dict) -> StrikeSpec:
    given = entry.get("name", f"strike_{index}")
    spec = StrikeSpec(name=sanitize_name(given), given_name=str(given))
    try:
        unknown = sorted(set(entry) - STRIKE_KEYS)
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(STRIKE_KEYS))})")
        if not isinstance(entry.get("parameters", {}), dict):
            raise ValueError("parameters must be a table")
        merged = {**defaults, **entry}
        parameters = {**defaults.get("parameters", {}), **entry.get("parameters", {})}
        bad = sorted(set(parameters) - set(fields) - set(EXTRA_PARAMETERS))
        if bad:
            raise ValueError(f"unknown parameter(s) {', '.join(bad)}")
        for name, value in parameters.items():
            if name in fields:
                check_parameter(name, value, fields[name])
            elif not isinstance(value, str):
                raise ValueError(f"{name} must be the name of a choice, got {value!r}")
        target = merged.get("target")
        if target is not None and not isinstance(target, str):
            target = world_position(target, "target")
        strike_type = str(merged.get("strike_type", "side_swing")).lower()
        if strike_type not in STRIKE_TYPES:
            raise ValueError(f"strike_type must be one of {', '.join(STRIKE_TYPES)}, got {strike_type!r}")
        fighter = merged.get("fighter", "shared")
        if not isinstance(fighter, str) or not fighter:
            raise ValueError(f"fighter must be 'shared', 'new' or an armature's name, got {fighter!r}")
        sizes = [p for p in SIZE_PARAMETERS if p in parameters]
        if sizes and fighter != "new":
            raise ValueError(f'{", ".join(sizes)} change the flail\'s size: only with fighter = "new"')
        radius, half = merged.get("target_radius"), merged.get("target_half_height")
        return replace(
            spec,
            target=target,
            target_radius=None if radius is None else check_number("target_radius", radius, _target_range("radius")),
            target_half_height=None
            if half is None
            else check_number("target_half_height", half, _target_range("half_height")),
            strike_type=strike_type,
            fighter=fighter,
            origin=world_position(merged.get("origin", [0.0, 0.0, 0.0]), "origin"),
            height=check_number("height", merged.get("height", FIGHTER_HEIGHT), FIGHTER_HEIGHTS),
            parameters=parameters,
        )
    except ValueError as error:
        return replace(spec, problem=str(error))


def parse_batch(data: dict, source: str = "batch") -> Batch:
    """The strikes of a parsed batch file. File-level mistakes raise BatchFileError; a bad entry becomes a
    strike with a ``problem`` (reported and skipped; the others are baked)."""
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise BatchFileError(
            f"{source}: unknown top-level key(s) {', '.join(unknown)} (allowed: gap_frames, defaults, strike)"
        )
    entries = data.get("strike")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise BatchFileError(f"{source}: needs at least one [[strike]] table")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict) or set(defaults) - DEFAULT_KEYS:
        raise BatchFileError(f"{source}: [defaults] takes only {', '.join(sorted(DEFAULT_KEYS))}")
    if not isinstance(defaults.get("parameters", {}), dict):
        raise BatchFileError(f"{source}: [defaults.parameters] must be a table")
    try:
        gap = check_count("gap_frames", data.get("gap_frames", DEFAULT_GAP), GAP_FRAMES)
    except ValueError as error:
        raise BatchFileError(f"{source}: {error}") from None
    fields = parameter_fields()
    strikes = [_strike_spec(entry, i + 1, defaults, fields) for i, entry in enumerate(entries)]
    seen: dict[str, str] = {}
    for spec in strikes:
        if spec.name.lower() in seen:
            raise BatchFileError(
                f"{source}: two strikes are named '{spec.name}' ('{seen[spec.name.lower()]}' and "
                f"'{spec.given_name}'): names must differ (files and animations are named after them)"
            )
        seen[spec.name.lower()] = spec.given_name
    return Batch(strikes, gap)


def load_batch(path: Path) -> Batch:
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise BatchFileError(f"batch file not found: {path}") from None
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise BatchFileError(f"cannot read batch file {path}: {error}") from None
    return parse_batch(data, str(path))


def batch_from_targets(targets: list[list[float]], strike_type: str, gap: int) -> Batch:
    strikes = [
        StrikeSpec(
            name=f"strike_{i + 1:02d}", given_name=f"strike_{i + 1:02d}", target=tuple(t), strike_type=strike_type
        )
        for i, t in enumerate(targets)
    ]
    return Batch(strikes, gap)


def renumber(batch: Batch, taken: set[str]) -> Batch:
    """``--target`` strikes are numbered on from the strikes already in the file."""
    strikes, n = [], 0
    for spec in batch.strikes:
        n += 1
        while f"strike_{n:02d}" in taken:
            n += 1
        strikes.append(replace(spec, name=f"strike_{n:02d}", given_name=f"strike_{n:02d}"))
    return replace(batch, strikes=strikes)
