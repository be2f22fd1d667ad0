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
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import bpy  # noqa: E402
from _bootstrap import UsageError, exit_with  # noqa: E402
from _files import (  # noqa: E402
    Outputs,
    check_blend_file,
    check_folder_writable,
    check_output_file,
    one_line,
    remove_stale_parts,
)
from flail_strike.flail_addon import batch as batch_bake  # noqa: E402
from flail_strike.flail_addon import export  # noqa: E402
from flail_strike.flail_addon.batch import (  # noqa: E402
    INTERRUPTS,
    bake_batch,
    existing_strikes,
    progress,
    save_blend_copy,
    stderr_into_stdout,
)
from flail_strike.flail_addon.ownership import scene_armature  # noqa: E402
from flail_strike.solvers.batch_file import (  # noqa: E402
    DEFAULT_GAP,
    Batch,
    BatchFileError,
    batch_from_targets,
    load_batch,
    renumber,
    sanitize_name,
    world_position,
)
from flail_strike.solvers.params import STRIKE_TYPES  # noqa: E402
from flail_strike.solvers.scene.bone_maps import CHOICES as BONE_MAPS  # noqa: E402

EXPORT_FORMATS = ("glb", "fbx")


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


def export_scene_file(fmt: str, temp: Path, export) -> None:
    """Export the prepared scene as ``fmt`` (glb or fbx) to ``temp`` with ``export``'s settings."""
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
    outputs: Outputs,
    blend: Path,
    out: Path,
    base: str,
    formats: list[str],
    split: bool,
    entries: list[dict],
    log=progress,
) -> None:
    """Export from fresh copies of the saved .blend: every strike in one file per format, or one file
    per strike and format. A file that cannot be made is listed as lost and the others are still made."""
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
    parser = _Parser(prog="bake.py", description=__doc__.split("\n\n")[0])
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
        choices=BONE_MAPS,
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
            world_position(target, "--target")
        except ValueError as error:
            raise UsageError(str(error)) from None
    if not 0 <= args.gap <= 1000:
        raise UsageError("--gap must be from 0 to 1000 frames")
    if args.batch:
        try:
            batch = load_batch(args.batch)
        except BatchFileError as error:
            raise UsageError(str(error)) from None
    else:
        batch = batch_from_targets(args.target, args.strike_type, args.gap)
    # --bone-map for every strike; a batch entry's own bone_map (or its [defaults.parameters]') wins
    strikes = [replace(s, parameters={"bone_map": args.bone_map, **s.parameters}) for s in batch.strikes]
    return args, replace(batch, strikes=strikes), list(dict.fromkeys(formats))


def open_scene(blend: Path | None) -> None:
    """Open ``blend``, keep the file Blender opened, or start empty."""
    if blend is not None:
        bpy.ops.wm.open_mainfile(filepath=str(blend.resolve()))
    elif not bpy.data.filepath:
        bpy.ops.wm.read_factory_settings(use_empty=True)


def run(args: argparse.Namespace, batch: Batch, formats: list[str]) -> int:
    context = bpy.context
    scene = context.scene
    if args.armature and not bpy.data.filepath:
        raise UsageError("--armature names a fighter in a .blend: give the .blend too")
    taken, last = existing_strikes(scene)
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
        if bpy.data.filepath:
            try:
                shared = scene_armature(scene, context.view_layer.objects.active, args.armature)
            except LookupError as error:
                raise UsageError(str(error)) from None
        if shared is None:
            shared = batch_bake.add_fighter(context)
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
        entries = bake_batch(context, batch, shared, first_frame=first)
        INTERRUPTS.check()
        write_outputs(outputs, args, formats, entries, report)
    except KeyboardInterrupt:
        print(f"bake.py: interrupted (Ctrl-C): {outputs.state()}", file=sys.stderr, flush=True)
        return 130
    failed = [e for e in entries if "error" in e]
    progress(f"bake: {len(entries) - len(failed)} of {len(entries)} strike(s) baked")
    return 1 if failed or outputs.lost else 0


def write_outputs(outputs: Outputs, args, formats: list[str], entries: list[dict], report: Path) -> None:
    """The .blend, the exports and the report, each written whatever became of the others, then the
    manifest that publishes them as one set."""
    baked_any = any("error" not in e for e in entries)
    blend = args.out / f"{args.name}.blend"
    saved = baked_any and outputs.write(blend, save_blend_copy)  # with nothing baked no .blend is worth writing
    if formats and baked_any:
        if saved:
            export_files(outputs, blend, args.out, args.name, formats, args.split, entries)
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
        check_outputs(args, batch, formats)  # before Blender opens anything
        open_scene(args.blend)
        with _bootstrap.addon_registered():
            return run(args, batch, formats)
    except UsageError as error:
        print(f"bake.py: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bake.py: interrupted (Ctrl-C): nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    exit_with(main(_bootstrap.script_args()))
