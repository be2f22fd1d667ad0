"""Bake flail strikes headless: targets on the command line or a batch file; a .blend, game-engine files
and a JSON report out.

    blender -b [FILE.blend] -P scripts/bake.py -- (--target X Y Z ... | --batch FILE.toml) --out DIR [options]
    python scripts/bake.py [--blend FILE.blend] (--target X Y Z ... | --batch FILE.toml) --out DIR [options]

Without a .blend the built-in fighter is built (as Add ▸ Armature ▸ Flail Fighter does). In a .blend the
fighter is the armature named by ``--armature``, else the only armature, else the active one.

Output, in ``--out DIR`` (``--name`` sets the base name, default ``strikes``):

- ``NAME.blend``: one action per strike, each on an NLA track (and strip) named after the strike, on
  the fighter and on each flail link and head; the strike's impact marker; the targets it made.
- with ``--export glb,fbx``: ``NAME.glb`` / ``NAME.fbx`` holding every strike as an animation (glTF
  animation and FBX take named after the strike), or with ``--split`` one ``STRIKE.glb``/``.fbx`` each.
  For export the flail's links and head become bones of the fighter's skeleton, with their motion baked
  on (see flail_addon/export.py for why); the .blend keeps the add-on's own layout.
- ``--report FILE.json`` (default ``DIR/NAME_report.json``): a list with, per strike, ``name, decision,
  zone, impact_frame, miss_m, head_speed_mps, chain_stretch_max, frames`` ([first, last] on the
  timeline) and a few more (``frame_count, fps, action, fighter, target, strike_type, flail_keyed,
  warnings``, ``bone_map``: the map used, e.g. "AUTO: found Mixamo (prefix 'mixamorig1:')"), or
  ``name, error`` for a strike that could not be baked. ``null`` where the solver gave no value.
- ``NAME_manifest.json``, written last: the run's files as one set (below).

Published as a set. A run replaces the files of the one before it one by one, so a folder can hold a new
.blend beside an older run's .glb, .fbx and report, for a moment or, if the run is killed, for good. The
manifest says which files belong together: ``{"format", "name", "strikes", "strikes_failed", "files":
[{"path", "bytes", "sha256"}, ...], "lost": [{"path", "error"}, ...]}``, paths relative to the manifest's
folder (the report may be elsewhere). The previous manifest is removed just before the first file is
replaced and the new one is written, atomically, after every other file; so a manifest, when there is
one, lists files that are all there as listed, and a folder without one holds no complete set. Read the
manifest first (and check sizes or hashes) rather than taking the files that happen to be there. Every
file is written to a hidden temporary name (``.NAME.part-PID.EXT``) and moved into place when complete;
temporary files that a killed run left behind (their process gone) are removed when the next run starts
in that folder. Two runs writing into one folder at once are not supported.

Timeline: the strikes follow one another, each in its own frame range (``gap_frames`` apart), all NLA
tracks live, every strip with extrapolation Nothing. Why not each at frame 1 in its own muted track:
Blender's FBX exporter skips muted tracks and strips, while both exporters take every strip over its own
range (and start each animation at time 0), so this layout exports every strike with nothing to
toggle; in Blender pressing Play shows each strike in turn, and frame numbers (impact markers, the
report) name one strike only.

A bad strike (bad parameter, unreachable target, missing bone, a frame beyond Blender's last,
1048574, ...) is reported and skipped, and leaves nothing behind; the others are baked. A value Blender
would clamp (``link_count = 100`` for a new fighter's 64 links at most, ``chain_length = inf``, an angle
of 1e40) is refused by name with its allowed range, never baked changed. The outputs are checked before
anything is baked: a folder that cannot be written in (no permission, /proc, a read-only mount), ``--out``
naming a file, ``--report`` naming a folder, a ``--blend`` that is not one, all stop the run at once. A
file that still cannot be written after the baking (a full disk, a failing exporter) is named on stderr
as lost (``bake.py: lost: PATH: why``, and in the manifest) and the others are written all the same;
the traceback Blender prints for an exporter that raises goes to the log on stdout.
Ctrl-C stops the run, in an exporter too; a file being written then is not moved into place, and no
manifest is written.

Exit status: 0 when every strike baked and every file was written, 1 when a strike failed or a file was
lost, 2 for bad usage or an output that cannot be written (one line on stderr, nothing baked), 130 when
interrupted (one line on stderr).

Batch file (TOML), see scripts/example_batch.toml::

    gap_frames = 10                 # optional: frames between one strike's last frame and the next's first

    [defaults]                      # optional: what each strike starts from (its own keys win)
    fighter = "shared"              # "shared", "new" or the name of an armature in the .blend
    strike_type = "side_swing"      # or "overhead"
    [defaults.parameters]           # any strike setting of the Flail panel, by its Python name
    quality = 0.9

    [[strike]]                      # one table per strike, baked in this order
    name = "front_chest"            # letters, digits, _ - . (anything else becomes _); default strike_N
    target = [0.0, -1.5, 0.0]       # world position (m) of the target's base, or an object's name;
                                    # left out: the fighter's own target (Flail panel ▸ Target)
    target_radius = 0.3             # optional, for a position target: its capsule (m)
    target_half_height = 0.9
    strike_type = "overhead"
    fighter = "new"                 # a new built-in fighter for this strike only, standing at origin,
    origin = [3.0, 0.0, 0.0]        #   sized by height and the weapon parameters
    height = 1.8
    [strike.parameters]
    swing_angle = 20.0              # optional settings switch themselves on when given
    link_count = 12                 # weapon sizes (handle_length, chain_length, link_count, head_radius)
                                    #   only for fighter = "new": a built flail keeps its size

``parameters`` takes the strike and weapon fields (solvers/params.py: StrikeParams, Weapon) plus
``bone_map`` (AUTO, FIGHTER, RIGIFY, MIXAMO, CUSTOM), ``chain_mode`` and ``chain_quality``. A strike's
``bone_map`` (its own, else [defaults.parameters]') wins over ``--bone-map`` (default AUTO: the rig's naming
found from its bone names and hierarchy), which is used for every other strike, also on a fighter whose
saved setting differs (give ``--bone-map CUSTOM`` for a map edited in the panel).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib
import json
import math
import os
import re
import signal
import struct
import sys
import time
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bootstrap  # noqa: E402

STRIKE_TYPES = ("side_swing", "overhead")
DEFAULT_GAP = 10
EXPORT_FORMATS = ("glb", "fbx")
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
TARGETS_COLLECTION = "Flail Targets"
NAME_MAX = 60
POSITION_LIMIT = 10000.0  # m: farther out Blender's single-precision locations are coarser than 1 mm


class UsageError(Exception):
    """Bad command line or batch file: nothing is baked, exit status 2."""


class StrikeError(Exception):
    """One strike cannot be baked; it is reported and skipped."""


# --------------------------------------------------------------------------------------------------
# the batch, as plain data (no Blender)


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
    height: float = 1.8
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


def _vector(value, what: str) -> tuple[float, float, float]:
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


def _number(value, what: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
        raise ValueError(f"{what} must be a number from {lo} to {hi}, got {value!r}")
    return float(value)


def _solver(name: str):
    """A module of the solvers, as the batch reads them before Blender is loaded."""
    return importlib.import_module(f"{_bootstrap.load_package().__name__}.solvers.{name}")


def _target_range(name: str) -> tuple[float, float]:
    """The allowed range of a target capsule's field (``radius``, ``half_height``), as the solver has it."""
    params = _solver("params")
    spec = next(f for f in params.describe_fields(params.Target) if f.name == name)
    return spec.min, spec.max


def _height_range() -> tuple[float, float]:
    return _solver("fighter_rig").HEIGHT_RANGE


def parameter_fields() -> dict:
    """The solver fields a batch file may set under ``parameters``, by name (``FieldSpec``: unit, range,
    choices); the Blender-only settings of EXTRA_PARAMETERS come on top."""
    package = _bootstrap.load_package()
    params = importlib.import_module(f"{package.__name__}.solvers.params")
    specs = [f for f in params.describe_fields(params.StrikeParams) if f.name != "fps"]
    specs += params.describe_fields(params.Weapon)
    return {f.name: f for f in specs}


def _same_float32(a: float, b: float) -> bool:
    """True when ``a`` and ``b`` round to the same float32, which is all a Blender float property keeps."""
    with contextlib.suppress(OverflowError):
        return struct.pack("<f", a) == struct.pack("<f", b)
    return False


def _range_text(spec) -> str:
    unit = f" {spec.unit}" if spec.unit and spec.unit != "-" else ""
    if spec.min is not None and spec.max is not None:
        return f"{spec.min} to {spec.max}{unit}"
    if spec.min is not None:
        return f">= {spec.min}{unit}"
    return f"<= {spec.max}{unit}" if spec.max is not None else "any finite value"


def _check_number(label: str, value, spec) -> None:
    """ValueError naming ``label`` and the field's range unless ``value`` is a number in it. A value
    beyond a bound by float32 rounding only is the bound (what Blender stores for it), as the solver has it."""
    allowed = _range_text(spec)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{label} must be a number; allowed range: {allowed}; got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{label} must be finite; allowed range: {allowed}; got {value!r}")
    if isinstance(spec.default, int) and value != int(value):
        raise ValueError(f"{label} must be a whole number; allowed range: {allowed}; got {value!r}")
    below = spec.min is not None and value < spec.min and not _same_float32(value, spec.min)
    above = spec.max is not None and value > spec.max and not _same_float32(value, spec.max)
    if below or above:
        raise ValueError(f"{label} = {value!r} is out of range; allowed range: {allowed}")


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
            _check_number(f"{name}[{i}]", item, spec)
    else:
        _check_number(name, value, spec)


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
            target = _vector(target, "target")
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
            target_radius=None if radius is None else _number(radius, "target_radius", *_target_range("radius")),
            target_half_height=None
            if half is None
            else _number(half, "target_half_height", *_target_range("half_height")),
            strike_type=strike_type,
            fighter=fighter,
            origin=_vector(merged.get("origin", [0.0, 0.0, 0.0]), "origin"),
            height=_number(merged.get("height", _solver("fighter_rig").FIGHTER_HEIGHT), "height", *_height_range()),
            parameters=parameters,
        )
    except ValueError as error:
        return replace(spec, problem=str(error))


def parse_batch(data: dict, source: str = "batch") -> Batch:
    """The strikes of a parsed batch file. File-level mistakes raise UsageError; a bad entry becomes a
    strike with a ``problem`` (reported and skipped; the others are baked)."""
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise UsageError(
            f"{source}: unknown top-level key(s) {', '.join(unknown)} (allowed: gap_frames, defaults, strike)"
        )
    entries = data.get("strike")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise UsageError(f"{source}: needs at least one [[strike]] table")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict) or set(defaults) - DEFAULT_KEYS:
        raise UsageError(f"{source}: [defaults] takes only {', '.join(sorted(DEFAULT_KEYS))}")
    if not isinstance(defaults.get("parameters", {}), dict):
        raise UsageError(f"{source}: [defaults.parameters] must be a table")
    gap = data.get("gap_frames", DEFAULT_GAP)
    if isinstance(gap, bool) or not isinstance(gap, int) or not 0 <= gap <= 1000:
        raise UsageError(f"{source}: gap_frames must be a whole number from 0 to 1000, got {gap!r}")
    fields = parameter_fields()
    strikes = [_strike_spec(entry, i + 1, defaults, fields) for i, entry in enumerate(entries)]
    seen: dict[str, str] = {}
    for spec in strikes:
        if spec.name.lower() in seen:
            raise UsageError(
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
        raise UsageError(f"batch file not found: {path}") from None
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise UsageError(f"cannot read batch file {path}: {error}") from None
    return parse_batch(data, str(path))


def batch_from_targets(targets: list[list[float]], strike_type: str, gap: int) -> Batch:
    strikes = [
        StrikeSpec(
            name=f"strike_{i + 1:02d}", given_name=f"strike_{i + 1:02d}", target=tuple(t), strike_type=strike_type
        )
        for i, t in enumerate(targets)
    ]
    return Batch(strikes, gap)


# --------------------------------------------------------------------------------------------------
# Ctrl-C


class Interrupts:
    """Ctrl-C (SIGINT) stops the run. Outside Blender's operators it raises KeyboardInterrupt at once,
    as Python's own handler does; inside one (``held``) it is only noted and raised when the operator
    returns, because an operator turns an exception into a printed traceback, and the glTF exporter's
    bare ``except:`` clauses swallow it and export on."""

    def __init__(self) -> None:
        self.requested = False
        self._holding = 0

    def install(self) -> None:
        signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, signum, frame) -> None:
        self.requested = True
        if not self._holding:
            raise KeyboardInterrupt

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed since the run began."""
        if self.requested:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Run a Blender operator with Ctrl-C held back until it returns, then act on it."""
        self._holding += 1
        try:
            yield
        finally:
            self._holding -= 1
        self.check()


INTERRUPTS = Interrupts()


@contextlib.contextmanager
def stderr_into_stdout() -> Iterator[None]:
    """Send what the block writes to the process's stderr to stdout instead. When an operator's Python
    raises, Blender prints the traceback on stderr before raising its RuntimeError; the run keeps stderr
    for its own one-line messages, and the detail stays in the log on stdout."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        os.dup2(1, 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


# --------------------------------------------------------------------------------------------------
# output files

PART_FILE = re.compile(r"\..+\.part-(\d+)(\..*)?")  # a temporary file: .NAME.part-PID[.SUFFIX[@]]
BLEND_MAGIC = (b"BLENDER", b"\x28\xb5\x2f\xfd", b"\x1f\x8b")  # a .blend: plain, zstd or gzip compressed
MANIFEST_FORMAT = "flail-strike batch manifest 1"


def temp_path(final: Path) -> Path:
    """The hidden temporary name a file is written under before it is moved into place."""
    return final.with_name(f".{final.stem}.part-{os.getpid()}{final.suffix}")


def _discard(temp: Path) -> str | None:
    """Remove a temporary file (and Blender's own ``@`` file beside it); a problem doing so is returned,
    never raised, so that it cannot replace the error that made the write fail."""
    problems = []
    for path in (temp, temp.with_name(temp.name + "@")):
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as error:
            problems.append(f"its temporary file {path} could not be removed ({error.strerror or error})")
    return "; ".join(problems) or None


@contextlib.contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """A temporary path beside ``final`` (same suffix) that replaces ``final`` when the block succeeds
    and is removed when it fails, so a reader never sees a half-written file."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    temp = temp_path(final)
    try:
        yield temp
        if not temp.exists():
            raise RuntimeError(f"nothing was written to {temp}")
        os.replace(temp, final)
    except BaseException as error:
        problem = _discard(temp)
        if problem:
            error.add_note(problem)
        raise


def write_json(path: Path, data) -> None:
    with atomic_path(path) as temp:
        temp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def one_line(error: BaseException) -> str:
    """An error as one line: an operator's RuntimeError carries "Error: " and, when the operator's Python
    raised, its whole traceback and a "Location:" line; the traceback's last line says what went wrong."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith("Location: ")] or lines
    text = lines[-1] if lines else type(error).__name__
    text = text.removeprefix("Error: ").strip()
    if isinstance(error, OSError) and error.strerror:
        text = f"{error.strerror}" + (f": {error.filename}" if error.filename else "")
    elif not isinstance(error, RuntimeError | ValueError):
        text = f"{type(error).__name__}: {text}"
    notes = getattr(error, "__notes__", [])
    return "; ".join([text, *notes])


class Outputs:
    """The files of one run, published as a set by a manifest written last.

    ``NAME_manifest.json`` lists every file of the run with its size and SHA-256. The previous run's
    manifest is withdrawn just before this run replaces its first file, and the new one is written
    (atomically) after every other file, so a manifest is never beside a mixed set: a run that is killed
    or interrupted on the way leaves either the previous complete set or no manifest at all. A file that
    cannot be written is reported, listed as lost, and the others are still written."""

    def __init__(self, manifest: Path, log=None) -> None:
        self.manifest = manifest
        self.written: list[Path] = []
        self.lost: list[tuple[Path, str]] = []
        self.withdrawn = False
        self.log = log or _progress

    def _withdraw(self) -> None:
        """Take the previous run's manifest away before the set it describes changes."""
        if not self.withdrawn:
            with contextlib.suppress(FileNotFoundError):
                self.manifest.unlink()
            self.withdrawn = True

    def write(self, path: Path, writer) -> bool:
        """Write ``path`` through ``writer(temp)`` and move it into place; False (and the file listed as
        lost, with why) when that fails."""
        try:
            self._withdraw()
            with atomic_path(path) as temp:
                writer(temp)
                INTERRUPTS.check()  # an interrupted write is never moved into place
        except Exception as error:  # whatever the cause, the other files are still written
            self.lose(path, one_line(error))
            return False
        self.written.append(path)
        self.log(f"bake: wrote {path}")
        return True

    def lose(self, path: Path, why: str) -> None:
        self.lost.append((path, why))
        print(f"bake.py: lost: {path}: {why}", file=sys.stderr, flush=True)

    def _entry(self, path: Path) -> dict:
        relative = os.path.relpath(path.resolve(), self.manifest.parent.resolve())
        return {"path": Path(relative).as_posix(), "bytes": path.stat().st_size, "sha256": file_digest(path)}

    def publish(self, summary: dict) -> bool:
        """Write the manifest, last; False (reported) when it cannot be written."""
        INTERRUPTS.check()
        try:
            self._withdraw()
            data = {
                "format": MANIFEST_FORMAT,
                **summary,
                "files": [self._entry(p) for p in self.written],
                "lost": [{"path": str(p), "error": why} for p, why in self.lost],
            }
            write_json(self.manifest, data)
        except Exception as error:
            self.lose(self.manifest, one_line(error))
            return False
        self.log(f"bake: wrote {self.manifest} ({len(self.written)} file(s) of this run)")
        return True

    def state(self) -> str:
        """What an interrupted run leaves, in words."""
        if not self.withdrawn:
            return f"nothing written; the previous set in {self.manifest.parent} is as it was"
        return f"no manifest written ({self.manifest}): the files in {self.manifest.parent} are not a complete set"


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs; on Windows, where signal 0 would be a Ctrl-C event, every
    process is taken to be alive (its stale files are then kept, never a live run's removed)."""
    if os.name == "nt":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_parts(folders, log=None) -> list[Path]:
    """Remove the temporary files that runs killed on the way left in ``folders`` (their process is
    gone); those of running processes are left alone."""
    log = log or _progress
    removed = []
    for folder in folders:
        try:
            names = sorted(p for p in Path(folder).iterdir() if p.is_file())
        except OSError:
            continue
        for path in names:
            match = PART_FILE.fullmatch(path.name)
            if match is None or process_alive(int(match.group(1))):
                continue
            try:
                path.unlink()
            except OSError as error:
                log(f"bake: could not remove stale temporary file {path} ({error.strerror or error})")
                continue
            removed.append(path)
            log(f"bake: removed stale temporary file {path} (its process {match.group(1)} is gone)")
    return removed


# --------------------------------------------------------------------------------------------------
# checks before anything is baked


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (where missing folders would be made)."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path.parent != path:
        path = path.parent
    return path


def check_folder_writable(folder: Path, what: str, named: Path | None = None) -> None:
    """UsageError unless files can be created in ``folder`` (or, if it is missing, in the folder it would
    be made in); the message names ``what`` and ``named`` (default: the folder). Tried by creating and
    removing a probe file, since os.access answers yes to root for places no one can write in, such as
    /proc, /sys or a read-only mount."""
    named = folder if named is None else named
    try:
        if folder.exists() and not folder.is_dir():
            where = "" if folder == named else f": {folder}"
            raise UsageError(f"{what} {named}{where} is a file, not a folder")
        existing = _nearest_existing(folder)
        if not existing.is_dir():
            raise UsageError(f"{what} {named}: {existing} is a file, not a folder")
    except OSError as error:
        raise UsageError(f"{what} {named}: cannot look at {folder} ({error.strerror or error})") from None
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {named}: no permission to write in {existing}")
    probe = existing / f".flail-write-test.part-{os.getpid()}"
    try:
        probe.open("xb").close()
        probe.unlink()
    except OSError as error:
        raise UsageError(f"{what} {named}: cannot create a file in {existing} ({error.strerror or error})") from None


def check_output_file(path: Path, what: str) -> None:
    """UsageError when an output's own path is taken by a folder (it could never be replaced)."""
    if path.is_dir():
        raise UsageError(f"{what} {path} is a folder: it would be replaced by a file")


def check_blend_file(path: Path) -> None:
    """UsageError unless ``path`` is a readable .blend (plain or compressed), checked by its first bytes."""
    if not path.is_file():
        raise UsageError(f".blend not found: {path}")
    try:
        with open(path, "rb") as handle:
            head = handle.read(7)
    except OSError as error:
        raise UsageError(f"--blend {path}: cannot read it ({error.strerror or error})") from None
    if not head.startswith(BLEND_MAGIC):
        raise UsageError(f"--blend {path} is not a .blend file (it does not start as one)")


def output_paths(args: argparse.Namespace, batch: Batch, formats: list[str]) -> list[tuple[Path, str]]:
    """Every file the run may write, each with the option that names it (``--target`` strikes may be
    renumbered later; the split files of the batch's names are checked)."""
    out, name = args.out, args.name
    paths = [(out / f"{name}.blend", "--out"), (out / f"{name}_manifest.json", "--out")]
    paths.append((args.report or out / f"{name}_report.json", "--report"))
    bases = [s.name for s in batch.strikes] if args.split else [name]
    paths += [(out / f"{base}.{fmt}", "--out") for base in bases for fmt in formats]
    return paths


def check_outputs(args: argparse.Namespace, batch: Batch, formats: list[str]) -> None:
    """Refuse, before anything is baked, outputs that could never be written."""
    check_folder_writable(args.out, "--out")
    if args.report is not None:
        check_folder_writable(args.report.parent, "--report", args.report)
    paths = output_paths(args, batch, formats)
    for path, what in paths:
        check_output_file(path, what)
    if args.report is not None:
        report = os.path.abspath(args.report)
        clash = [p for p, what in paths if what != "--report" and os.path.abspath(p) == report]
        if clash:
            raise UsageError(f"--report {args.report} is also where the run writes {clash[0].name}")


# --------------------------------------------------------------------------------------------------
# Blender side


def addon(package, name: str):
    return importlib.import_module(f"{package.__name__}.flail_addon.{name}")


def find_armature(name: str | None):
    """The fighter of an opened .blend: the named armature, the only one, or the active one."""
    import bpy

    if name:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "ARMATURE":
            raise UsageError(f"no armature named '{name}' in the file")
        return obj
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(armatures) == 1:
        return armatures[0]
    active = bpy.context.view_layer.objects.active
    if active is not None and active.type == "ARMATURE":
        return active
    if not armatures:
        return None
    names = ", ".join(sorted(a.name for a in armatures))
    raise UsageError(f"the file has several armatures ({names}): choose one with --armature")


def add_fighter(context, origin=(0.0, 0.0, 0.0), height: float = 1.8, sizes: dict | None = None):
    """A new built-in fighter (with its flail and a target in front) standing at ``origin``."""
    import bpy

    cursor = context.scene.cursor
    previous = cursor.location.copy()
    cursor.location = origin
    try:
        with INTERRUPTS.held(), stderr_into_stdout():
            result = bpy.ops.flail.add_fighter(height=height, **(sizes or {}))
    finally:
        cursor.location = previous
    if result != {"FINISHED"}:
        raise StrikeError("could not build a new fighter")
    return context.view_layer.objects.active


def _same_value(given, stored) -> bool:
    """Whether Blender stored ``given`` as given (a float to float32 rounding, a choice in any case)."""
    if isinstance(given, str):
        return str(stored).upper() == given.upper()
    if isinstance(given, list | tuple):
        return len(given) == len(stored) and all(_same_value(a, b) for a, b in zip(given, stored, strict=True))
    if isinstance(given, float) and not isinstance(stored, bool):
        return _same_float32(given, float(stored))
    return given == stored


def changed_values(settings, wanted: dict) -> list[str]:
    """``name = wanted (stored as ...)`` for each setting Blender did not store as given (a property's
    hard limit clamps in silence)."""
    return [
        f"{name} = {value!r} (Blender stored {getattr(settings, name)!r})"
        for name, value in wanted.items()
        if not _same_value(value, getattr(settings, name))
    ]


def remove_fighter(armature) -> None:
    """Take a fighter made for a strike that failed out of the file again (its data has no users
    left, so it is not saved either)."""
    import bpy

    collections = list(armature.users_collection)
    doomed = {armature, *armature.children_recursive}
    doomed |= set(addon(_bootstrap.load_package(), "ownership").owned_objects(armature))
    for collection in collections:
        doomed |= set(collection.all_objects)
    for obj in doomed:
        bpy.data.objects.remove(obj)
    for collection in collections:
        bpy.data.collections.remove(collection)


def make_target(context, package, name: str, position, radius: float | None, half_height: float | None):
    """An empty on the ground at ``position`` with a wire capsule, as the built-in target has."""
    import bpy

    meshes = importlib.import_module(f"{package.__name__}.solvers.meshes")
    scene = context.scene
    collection = bpy.data.collections.get(TARGETS_COLLECTION)
    if collection is None:
        collection = bpy.data.collections.new(TARGETS_COLLECTION)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    radius = 0.3 if radius is None else radius
    half_height = 0.9 if half_height is None else half_height
    target = bpy.data.objects.new(f"{name}_Target", None)
    target.empty_display_type = "SINGLE_ARROW"
    target.empty_display_size = 0.3
    target.location = position
    target["flail_role"] = "target"
    target["flail_radius"] = radius
    target["flail_half_height"] = half_height
    collection.objects.link(target)
    shape = meshes.capsule([0.0, 0.0, radius], [0.0, 0.0, max(2 * half_height - radius, radius)], radius, segments=16)
    mesh = bpy.data.meshes.new(f"{name}_TargetBody")
    mesh.from_pydata(shape.vertices.tolist(), [], shape.faces)
    body = bpy.data.objects.new(f"{name}_TargetBody", mesh)
    body["flail_role"] = "target_body"
    body.parent = target
    body.display_type = "WIRE"
    body.hide_select = True
    collection.objects.link(body)
    return target


def remove_target(target) -> None:
    import bpy

    for obj in [*target.children, target]:
        data = obj.data
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


def snapshot_settings(settings) -> dict:
    """Every setting a batch may change, to start each strike from the fighter's own (the custom bone
    map, a collection, is never changed)."""
    names = [
        p.identifier
        for p in settings.bl_rna.properties
        if not p.is_readonly and p.identifier != "name" and p.type in ("BOOLEAN", "INT", "FLOAT", "ENUM", "POINTER")
    ]
    values = {}
    for name in names:
        value = getattr(settings, name)
        values[name] = tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
    return values


def restore_settings(settings, values: dict) -> None:
    for name, value in values.items():
        setattr(settings, name, value)


def apply_parameters(settings, parameters: dict, fields: dict) -> None:
    """Set the strike's parameters on the fighter's settings; optional ones switch themselves on."""
    for name, value in parameters.items():
        spec = fields.get(name)
        try:
            if spec is not None and spec.optional:
                setattr(settings, f"use_{name}", True)
            if (spec is not None and spec.choices) or name in EXTRA_PARAMETERS:
                value = str(value).upper()
            if isinstance(value, list):
                value = tuple(value)
            setattr(settings, name, value)
        except (TypeError, ValueError, AttributeError) as error:
            raise StrikeError(f"parameter {name} = {value!r}: {error}") from None
        changed = changed_values(settings, {name: value})
        if changed:
            raise StrikeError(f"parameter {changed[0]}: not baked with a value other than the one given")


def chain_stretch(package, strike) -> float | None:
    """The largest relative length error of any link over the strike (None without a solver chain)."""
    chain = getattr(strike, "chain", None)
    if chain is None or not hasattr(chain, "spec"):
        return None
    quality = importlib.import_module(f"{package.__name__}.solvers.quality.chain")
    return float(quality.chain_length_error(chain, chain.spec)["max_per_link"])


def push_to_track(obj, action, name: str, start: int) -> None:
    """Put ``action`` on a new NLA track of ``obj`` named ``name`` (one strike = one track), with
    nothing held outside its frames, so stacked strikes never cover each other."""
    animation = obj.animation_data or obj.animation_data_create()
    if animation.action == action:
        animation.action = None
    track = animation.nla_tracks.new()
    track.name = name
    strip = track.strips.new(name, start, action)
    strip.name = name
    strip.extrapolation = "NOTHING"
    track.select = False


def _progress(line: str) -> None:
    print(line, flush=True)


def _operator_message(error: Exception) -> str:
    """The message of an error, without the "Error: " a failed operator's RuntimeError starts with."""
    text = str(error).strip()
    return text.removeprefix("Error: ").strip() or type(error).__name__


def strike_message(error: Exception) -> str:
    """Why a strike failed: the message of the errors a bake is expected to raise, else with the error's
    type too (a bug's message alone rarely says much)."""
    if isinstance(error, StrikeError | ValueError | TypeError | RuntimeError):
        return str(error)
    return f"{type(error).__name__}: {error}"


def _optional(value) -> float | None:
    return None if value is None else float(value)


class Baker:
    """Bakes a batch's strikes one after another on the timeline."""

    def __init__(self, context, package, shared_armature, gap: int, first_frame: int) -> None:
        self.context = context
        self.package = package
        self.shared = shared_armature
        self.gap = gap
        self.next_frame = first_frame
        self.bake = addon(package, "bake")
        self.ownership = addon(package, "ownership")
        self.transaction = addon(package, "transaction")
        self.props = addon(package, "properties")
        self.trajectory = importlib.import_module(f"{package.__name__}.solvers.trajectory")
        self.fields = {s.name: s for s in self.props.STRIKE_FIELDS + self.props.WEAPON_FIELDS}
        self.snapshots: dict[str, dict] = {}
        self.baked_frames: list[tuple[int, int]] = []

    def _fighter(self, spec: StrikeSpec):
        """(armature, made_for_this_strike)."""
        import bpy

        if spec.fighter == "shared":
            return self.shared, False
        if spec.fighter == "new":
            sizes = {k: spec.parameters[k] for k in NEW_FIGHTER_OPERATOR if k in spec.parameters}
            try:
                armature = add_fighter(self.context, spec.origin, spec.height, sizes)
            except (TypeError, ValueError, RuntimeError) as error:  # an operator's error is a RuntimeError
                raise StrikeError(f"new fighter: {_operator_message(error)}") from None
            changed = changed_values(armature.flail_strike, sizes)
            if changed:  # the operator's own limits clamp in silence: never bake another size than asked
                remove_fighter(armature)
                raise StrikeError(f"new fighter: {', '.join(changed)}: not built with another size than given")
            return armature, True
        armature = bpy.data.objects.get(spec.fighter)
        if armature is None or armature.type != "ARMATURE":
            raise StrikeError(f"no armature named '{spec.fighter}' (fighter = \"{spec.fighter}\")")
        return armature, False

    def _target(self, spec: StrikeSpec, armature):
        """(target object, made_for_this_strike)."""
        import bpy

        if spec.target is None:
            target = armature.flail_strike.target
            if target is None:
                raise StrikeError(f"no target given and '{armature.name}' has none set")
            return target, False
        if isinstance(spec.target, str):
            target = bpy.data.objects.get(spec.target)
            if target is None:
                raise StrikeError(f"no object named '{spec.target}' to strike at")
            return target, False
        target = make_target(
            self.context, self.package, spec.name, spec.target, spec.target_radius, spec.target_half_height
        )
        return target, True

    def bake_one(self, spec: StrikeSpec) -> dict:
        """Bake one strike; on failure raise StrikeError with the scene as it was."""
        if spec.problem:
            raise StrikeError(spec.problem)
        armature, new_fighter = self._fighter(spec)
        settings = armature.flail_strike
        snapshot = self.snapshots.setdefault(armature.name, snapshot_settings(settings))
        target = made_target = None
        try:
            target, made = self._target(spec, armature)
            made_target = target if made else None
            restore_settings(settings, snapshot)
            settings.target = target
            settings.strike_type = spec.strike_type.upper()
            settings.use_current_frame = False
            settings.start_frame = self.next_frame
            settings.push_to_nla = False
            apply_parameters(
                settings,
                {k: v for k, v in spec.parameters.items() if k not in NEW_FIGHTER_OPERATOR or not new_fighter},
                self.fields,
            )
            self._check_frames(settings)
            self.context.view_layer.update()
            owners = [armature, *(o for parts in self.ownership.flail_parts(armature).values() for o in parts)]
            with self.transaction.all_or_nothing(self.context, owners):  # recorded, or not baked at all
                result = self.bake.bake_strike(self.context, armature)
                restore_settings(settings, snapshot)
                entry = self._record(spec, armature, target, result)
        except Exception as error:  # whatever the cause, this strike only fails (SceneError is a ValueError)
            message = strike_message(error)
            problem = self._undo(settings, snapshot, made_target, armature if new_fighter else None)
            if problem:
                message += f"; taking it back failed too ({problem}): the .blend may keep part of it"
            raise StrikeError(message) from None
        last = entry["frames"][1]
        self.baked_frames.append((entry["frames"][0], last))
        self.next_frame = last + 1 + self.gap
        return entry

    def _undo(self, settings, snapshot: dict, made_target, new_armature) -> str | None:
        """Take back what a failed strike made. A failure doing so is returned, not raised, so that it
        never hides why the strike failed, nor stops the batch."""
        try:
            restore_settings(settings, snapshot)
            if made_target is not None:
                remove_target(made_target)
            if new_armature is not None:
                remove_fighter(new_armature)
        except Exception as error:
            return strike_message(error)
        return None

    def _check_frames(self, settings) -> None:
        """StrikeError when the strike would run past Blender's last frame, where keys collapse and the
        marker is clamped: its length is known before solving (the phase times at the scene's rate)."""
        start = settings.start_frame
        if start > self.bake.LAST_FRAME:
            raise StrikeError(
                f"it would start at frame {start}, beyond Blender's last frame {self.bake.LAST_FRAME} "
                "(the strikes before it and gap_frames take the timeline that far)"
            )
        try:
            params = self.props.strike_params_from(settings, self.bake.scene_fps(self.context.scene))
        except ValueError:
            return  # a parameter the solver refuses: the bake says which
        last = start + self.trajectory.phase_frames(params).frame_count - 1
        if last > self.bake.LAST_FRAME:
            raise StrikeError(
                f"it would run from frame {start} to {last}, beyond Blender's last frame {self.bake.LAST_FRAME} "
                "(the strikes before it and gap_frames take the timeline that far)"
            )

    def _record(self, spec: StrikeSpec, armature, target, result) -> dict:
        """Name the action, marker and tracks after the strike, stack it on the NLA, report it."""
        action, strike, start = result.action, result.strike, result.frame_start
        old_name = action.name
        action.name = spec.name
        count = int(action["flail_frame_count"])
        action["flail_strike"] = spec.name
        action["flail_target"] = target.name
        action["flail_phase_frames"] = {k: int(start + v) for k, v in strike.phases.items()}
        for marker in self.context.scene.timeline_markers:
            if marker.name == f"{old_name} impact":
                marker.name = f"{spec.name} impact"
        push_to_track(armature, action, spec.name, start)
        for obj, chain_action in result.chain_actions:
            chain_action.name = f"{spec.name}_{obj.name}"
            push_to_track(obj, chain_action, spec.name, start)
        last = start + count - 1
        entry = {
            "name": spec.name,
            "decision": action["flail_decision"],
            "zone": action["flail_zone"],
            "impact_frame": int(action["flail_impact_frame"]),
            "miss_m": _optional(getattr(strike, "miss_m", None)),
            "head_speed_mps": _optional(getattr(strike, "head_speed", None)),
            "chain_stretch_max": chain_stretch(self.package, strike),
            "frames": [start, last],
            "frame_count": count,
            "fps": self.bake.scene_fps(self.context.scene),
            "action": action.name,
            "fighter": armature.name,
            "target": target.name,
            "strike_type": spec.strike_type,
            "flail_keyed": bool(result.chain_actions),
            "warnings": list(strike.warnings),
            "bone_map": action.get("flail_bone_map"),
        }
        if spec.given_name != spec.name:
            entry["given_name"] = spec.given_name
        return entry

    def finish(self, keep_start: bool) -> None:
        """The scene's frame range covers every strike (``keep_start``: strikes from before come first)."""
        if self.baked_frames:
            scene = self.context.scene
            if not keep_start:
                scene.frame_start = min(a for a, _ in self.baked_frames)
            scene.frame_end = max(b for _, b in self.baked_frames)
            scene.frame_set(scene.frame_start)


def bake_batch(
    context, package, batch: Batch, shared_armature, first_frame: int | None = None, log=_progress
) -> list[dict]:
    """Bake every strike of ``batch`` from ``first_frame`` on (default: the scene's start); a failed one
    gets an ``error`` entry and is skipped."""
    first = context.scene.frame_start if first_frame is None else first_frame
    baker = Baker(context, package, shared_armature, batch.gap_frames, first)
    keep_start = first_frame is not None and first_frame > context.scene.frame_start
    entries = []
    total = len(batch.strikes)
    for i, spec in enumerate(batch.strikes, start=1):
        began = time.perf_counter()
        try:
            entry = baker.bake_one(spec)
        except Exception as error:  # a StrikeError, or a bug of ours naming the strike: the others go on
            message = strike_message(error)
            entries.append({"name": spec.name, "error": message})
            log(f"bake: [{i}/{total}] {spec.name}: FAILED: {message}")
            INTERRUPTS.check()  # a Ctrl-C an operator swallowed fails a strike only; it stops the run here
            continue
        entries.append(entry)
        seconds = time.perf_counter() - began
        log(
            f"bake: [{i}/{total}] {spec.name}: {entry['decision']} ({entry['zone']}), frames "
            f"{entry['frames'][0]}-{entry['frames'][1]}, impact at {entry['impact_frame']} ({seconds:.2f} s); "
            f"{entry['bone_map']}"
        )
    baker.finish(keep_start)
    return entries


def save_blend_copy(temp: Path) -> None:
    """Save a copy of the session as ``temp`` (the session keeps its own file name)."""
    import bpy

    with INTERRUPTS.held():
        bpy.ops.wm.save_as_mainfile(filepath=str(temp), copy=True, check_existing=False)


def export_scene_file(fmt: str, temp: Path, export) -> None:
    """Export the prepared scene as ``fmt`` (glb or fbx) to ``temp``."""
    import bpy

    with INTERRUPTS.held(), stderr_into_stdout():
        if fmt == "glb":
            bpy.ops.export_scene.gltf(filepath=str(temp), **export.gltf_settings())
        else:
            bpy.ops.export_scene.fbx(filepath=str(temp), **export.fbx_settings())


def export_groups(entries: list[dict], base: str, split: bool) -> list[tuple[str, set[str]]]:
    """(file base name, strike names) per export file: every strike in one, or one file per strike."""
    baked = [e["name"] for e in entries if "error" not in e]
    return [(base, set(baked))] if not split else [(name, {name}) for name in baked]


def export_files(
    package,
    outputs: Outputs,
    blend: Path,
    out: Path,
    base: str,
    formats: list[str],
    split: bool,
    entries: list[dict],
    log=_progress,
) -> None:
    """Export from fresh copies of the saved .blend: every strike in one file per format, or one file
    per strike and format. A file that cannot be made is listed as lost and the others are still made."""
    import bpy

    export = addon(package, "export")
    fighter_of = {e["name"]: e["fighter"] for e in entries if "error" not in e}
    for file_base, names in export_groups(entries, base, split):
        paths = [out / f"{file_base}.{fmt}" for fmt in formats]
        try:
            with INTERRUPTS.held():
                bpy.ops.wm.open_mainfile(filepath=str(blend))
            context = bpy.context
            fighters = {fighter_of[name] for name in names}
            armatures = [a for a in export.strike_armatures(context.scene) if a.name in fighters]
            export.prepare_export(context, armatures, keep=names)
        except Exception as error:  # one file's preparation failing loses that file only
            for path in paths:
                outputs.lose(path, f"not exported: {one_line(error)}")
            continue
        for fmt, path in zip(formats, paths, strict=True):
            log(f"bake: exporting {path}")
            outputs.write(path, lambda temp, fmt=fmt: export_scene_file(fmt, temp, export))
    with INTERRUPTS.held():
        bpy.ops.wm.open_mainfile(filepath=str(blend))


# --------------------------------------------------------------------------------------------------
# command line


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bake.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--blend", type=Path, help="the .blend to bake in (default: the open file, or the built-in fighter)"
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--target",
        nargs=3,
        type=float,
        action="append",
        metavar=("X", "Y", "Z"),
        help="strike at this world position (m); repeat for more strikes",
    )
    source.add_argument(
        "--batch", type=Path, help="a TOML batch file (see the docstring and scripts/example_batch.toml)"
    )
    parser.add_argument("--strike-type", choices=STRIKE_TYPES, default="side_swing", help="for --target strikes")
    parser.add_argument("--armature", help="the fighter's armature in the .blend")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--name", default="strikes", help="base name of the output files (default: strikes)")
    parser.add_argument("--export", default="", help="comma-separated: glb, fbx")
    parser.add_argument("--split", action="store_true", help="one export file per strike")
    parser.add_argument("--report", type=Path, help="JSON report (default: OUT/NAME_report.json)")
    parser.add_argument("--gap", type=int, default=DEFAULT_GAP, help="frames between --target strikes")
    parser.add_argument(
        "--bone-map",
        type=str.upper,
        choices=_solver("bone_maps").CHOICES,
        default="AUTO",
        help="the fighter's bone map, for strikes whose batch entry sets none (default: AUTO, found from the "
        "bone names)",
    )
    return parser


def parse_arguments(argv: list[str]) -> tuple[argparse.Namespace, Batch, list[str]]:
    args = build_parser().parse_args(argv)
    if not args.target and not args.batch:
        raise UsageError("give --target X Y Z (repeatable) or --batch FILE.toml")
    formats = [f.strip().lower() for f in args.export.split(",") if f.strip()]
    bad = [f for f in formats if f not in EXPORT_FORMATS]
    if bad:
        raise UsageError(f"--export takes {', '.join(EXPORT_FORMATS)}; got {', '.join(bad)}")
    if args.split and not formats:
        raise UsageError("--split needs --export")
    if sanitize_name(args.name) != args.name:
        raise UsageError(f"--name must be a plain file name ([A-Za-z0-9_.-]), got {args.name!r}")
    if args.blend is not None:
        check_blend_file(args.blend)
    for target in args.target or []:
        try:
            _vector(target, "--target")
        except ValueError as error:
            raise UsageError(str(error)) from None
    if not 0 <= args.gap <= 1000:
        raise UsageError("--gap must be from 0 to 1000 frames")
    if args.batch:
        batch = load_batch(args.batch)
    else:
        batch = batch_from_targets(args.target, args.strike_type, args.gap)
    # --bone-map for every strike; a batch entry's own bone_map (or its [defaults.parameters]') wins
    strikes = [replace(s, parameters={"bone_map": args.bone_map, **s.parameters}) for s in batch.strikes]
    return args, replace(batch, strikes=strikes), list(dict.fromkeys(formats))


def open_scene(blend: Path | None):
    """Open ``blend``, keep the file Blender opened, or start empty; register the add-on. Returns
    (package, registered_here)."""
    import bpy

    if blend is not None:
        bpy.ops.wm.open_mainfile(filepath=str(blend.resolve()))
    elif not bpy.data.filepath:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    registered_here = not hasattr(bpy.types, "FLAIL_PT_main")
    return _bootstrap.register_addon(), registered_here


def existing_strikes(scene, package) -> tuple[set[str], int | None]:
    """Names of the strikes already on the fighters' NLA, and the last frame they use."""
    export = addon(package, "export")
    names, last = set(), None
    for armature in export.strike_armatures(scene):
        for track in export.strike_tracks(armature):
            names.add(track.name)
            end = int(math.ceil(max(s.frame_end for s in track.strips)))
            last = end if last is None else max(last, end)
    return names, last


def renumber(batch: Batch, taken: set[str]) -> Batch:
    """``--target`` strikes are numbered on from the strikes already in the file."""
    strikes, n = [], 0
    for spec in batch.strikes:
        n += 1
        while f"strike_{n:02d}" in taken:
            n += 1
        strikes.append(replace(spec, name=f"strike_{n:02d}", given_name=f"strike_{n:02d}"))
    return replace(batch, strikes=strikes)


def run(args: argparse.Namespace, batch: Batch, formats: list[str], package) -> int:
    import bpy

    context = bpy.context
    scene = context.scene
    if args.armature and not bpy.data.filepath:
        raise UsageError("--armature names a fighter in a .blend: give the .blend too")
    taken, last = existing_strikes(scene, package)
    if args.target:
        batch = renumber(batch, taken)
    else:
        clashes = {s.name for s in batch.strikes} & taken
        batch = replace(
            batch,
            strikes=[
                replace(s, problem=f"a strike named '{s.name}' is already in the file") if s.name in clashes else s
                for s in batch.strikes
            ],
        )
    shared = None
    if any(s.fighter == "shared" and not s.problem for s in batch.strikes):
        shared = find_armature(args.armature) if bpy.data.filepath else None
        if shared is None:
            shared = add_fighter(context)
    first = scene.frame_start if last is None else last + 1 + batch.gap_frames
    out = args.out
    report = args.report or out / f"{args.name}_report.json"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--out {out}: cannot make the folder ({error.strerror or error})") from None
    remove_stale_parts(dict.fromkeys([out, report.parent]))
    outputs = Outputs(out / f"{args.name}_manifest.json")
    try:
        entries = bake_batch(context, package, batch, shared, first_frame=first)
        INTERRUPTS.check()
        write_outputs(package, outputs, args, formats, entries, report)
    except KeyboardInterrupt:
        print(f"bake.py: interrupted (Ctrl-C): {outputs.state()}", file=sys.stderr, flush=True)
        return 130
    failed = [e for e in entries if "error" in e]
    _progress(f"bake: {len(entries) - len(failed)} of {len(entries)} strike(s) baked")
    return 1 if failed or outputs.lost else 0


def write_outputs(package, outputs: Outputs, args, formats: list[str], entries: list[dict], report: Path) -> None:
    """The .blend, the exports and the report, each written whatever became of the others, then the
    manifest that publishes them as one set."""
    baked_any = any("error" not in e for e in entries)
    blend = args.out / f"{args.name}.blend"
    saved = baked_any and outputs.write(blend, save_blend_copy)  # with nothing baked no .blend is worth writing
    if formats and baked_any:
        if saved:
            export_files(package, outputs, blend, args.out, args.name, formats, args.split, entries)
        else:
            for file_base, _names in export_groups(entries, args.name, args.split):
                for fmt in formats:
                    outputs.lose(args.out / f"{file_base}.{fmt}", f"not exported: {blend.name} was not written")
    outputs.write(report, lambda temp: temp.write_text(json.dumps(entries, indent=2) + "\n", encoding="utf-8"))
    failed = sum("error" in e for e in entries)
    outputs.publish({"name": args.name, "strikes": len(entries), "strikes_failed": failed})


def main(argv: list[str]) -> int:
    INTERRUPTS.install()
    try:
        args, batch, formats = parse_arguments(argv)
        check_outputs(args, batch, formats)
    except UsageError as error:
        print(f"bake.py: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bake.py: interrupted (Ctrl-C): nothing written", file=sys.stderr)
        return 130
    registered_here = False
    try:
        package, registered_here = open_scene(args.blend)
        return run(args, batch, formats, package)
    except UsageError as error:
        print(f"bake.py: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bake.py: interrupted (Ctrl-C): nothing written", file=sys.stderr)
        return 130
    finally:
        if registered_here:
            package.unregister()  # Blender 4.2 crashes at exit with add-on classes registered


def exit_with(code: int) -> None:
    """Exit with ``code``. Blender 4.2 as a Python module crashes after Python has shut down (a class
    registered by Python freed in a static destructor) once the glTF exporter's modules were imported,
    turning a finished run into a segfault; there the process ends at once, everything written and
    flushed. Blender itself, and the 5.0 module, exit normally."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and not bpy.app.binary_path and bpy.app.version < (5, 0, 0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    exit_with(main(_bootstrap.script_args()))
