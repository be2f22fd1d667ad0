"""Render a baked strike: an MP4 of the whole strike and one onion-skin still of its poses.

    blender -b FILE.blend -P scripts/render_preview.py -- [--action NAME] [--out DIR] [options]
    python scripts/render_preview.py --blend FILE.blend [--action NAME] [--out DIR] [options]

The strike is the one named ``--action`` (an NLA track from bake.py, or an action's name), else the first
on the timeline. Only its fighter and target are shown; the camera frames the fighter, the flail's whole
sweep and the target, from in front of and beside the line between them.

Output in ``--out`` (default: the .blend's folder): ``STRIKE.mp4`` (H.264, every frame of the strike)
and ``STRIKE_onion.png``: ``--onion N`` poses from the stance to the end of the follow-through, the
impact solid and the others fading with their distance in time from it (like the thesis's figure 4.2).
The ghosts are separate transparent renders of the fighter alone, laid over one render of the empty
ground and target (solvers/onion.py), because Blender's own onion skinning (Grease Pencil, armature
ghosts) does not render meshes. Workbench by default, ``--engine EEVEE`` optional. Files are written to
temporary names and moved into place when complete.

Exit status: 0 done, 1 a render failed, 2 bad usage (one line on stderr).
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bootstrap  # noqa: E402
from bake import UsageError, addon, atomic_path, exit_with  # noqa: E402

DEFAULT_RESOLUTION = (960, 540)
DEFAULT_ONION = 7
FIGHTER_ROLES = {"armature", "body", "handle", "link", "head"}
TARGET_ROLES = {"target", "target_body"}


@dataclass(frozen=True)
class StrikeInfo:
    """A baked strike as found in a scene."""

    name: str
    armature: object
    action: object
    track: str | None  # NLA track name, or None for the armature's active action
    first: int
    last: int
    impact: int
    follow_end: int
    target: object | None


def find_strikes(scene, export) -> list[StrikeInfo]:
    """Every baked strike in ``scene`` (NLA tracks first, active actions too), by start frame."""
    import bpy

    found = []
    for armature in (o for o in scene.objects if o.type == "ARMATURE"):
        candidates = []
        for track in export.strike_tracks(armature):
            strip = next(s for s in track.strips if export.is_strike_action(s.action))
            candidates.append((track.name, strip.action, track.name))
        active = armature.animation_data.action if armature.animation_data else None
        if export.is_strike_action(active) and all(active != c[1] for c in candidates):
            candidates.append((active.name, active, None))
        for name, action, track in candidates:
            first = int(action.get("flail_frame_start", action.frame_range[0]))
            count = int(action.get("flail_frame_count", action.frame_range[1] - action.frame_range[0] + 1))
            last = first + count - 1
            impact = int(action.get("flail_impact_frame", (first + last) // 2))
            phases = action.get("flail_phase_frames")
            follow_end = int(phases["follow_end"]) if phases and "follow_end" in phases else last
            target = bpy.data.objects.get(action.get("flail_target", ""))
            if target is None and hasattr(armature, "flail_strike"):
                target = armature.flail_strike.target
            found.append(StrikeInfo(name, armature, action, track, first, last, impact, follow_end, target))
    return sorted(found, key=lambda s: (s.first, s.name))


def pick_strike(strikes: list[StrikeInfo], name: str | None) -> StrikeInfo:
    if not strikes:
        raise UsageError("the file holds no baked strike (bake one with scripts/bake.py or the Flail panel)")
    if name is None:
        return strikes[0]
    for strike in strikes:
        if name in (strike.name, strike.action.name):
            return strike
    raise UsageError(f"no strike named '{name}' (there are: {', '.join(s.name for s in strikes)})")


def fighter_objects(strike: StrikeInfo) -> list:
    """The fighter's meshes: body and anything else on the armature, and its flail."""

    armature = strike.armature
    ours = {o for o in armature.children_recursive if o.type == "MESH"}
    ours |= {o for o in addon(_bootstrap.load_package(), "ownership").owned_objects(armature) if o.type == "MESH"}
    return sorted(ours, key=lambda o: o.name)


def target_objects(strike: StrikeInfo) -> list:
    if strike.target is None:
        return []
    return [strike.target, *strike.target.children_recursive]


def others_to_hide(scene, strike: StrikeInfo, keep: list) -> list:
    """Other fighters, their flails and other strikes' targets: not part of this strike's picture."""
    kept = set(keep) | {strike.armature}
    others = []
    for obj in scene.objects:
        role = obj.get("flail_role")
        foreign_fighter = obj.type == "ARMATURE" or (role in FIGHTER_ROLES)
        if obj not in kept and (foreign_fighter or role in TARGET_ROLES):
            others.append(obj)
            others.extend(c for c in obj.children_recursive if c not in kept)
    return others


def parse_resolution(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not match:
        raise UsageError(f"--resolution takes WIDTHxHEIGHT, e.g. 960x540; got {text!r}")
    width, height = int(match[1]), int(match[2])
    if not (16 <= width <= 7680 and 16 <= height <= 4320) or width % 2 or height % 2:
        raise UsageError(f"--resolution must be even, 16x16 to 7680x4320 (H.264 needs even sizes); got {text}")
    return width, height


def render_strike(
    context,
    package,
    strike: StrikeInfo,
    out: Path,
    engine: str = "WORKBENCH",
    resolution: tuple[int, int] = DEFAULT_RESOLUTION,
    onion: int = DEFAULT_ONION,
    onion_frames: list[int] | None = None,
    video: bool = True,
    log=print,
) -> dict[str, Path]:
    """Render ``strike``'s MP4 and onion-skin still into ``out``; returns the files by kind. The scene
    gets a preview camera, sun and ground; the strike's solo and hidden objects are undone after."""
    import numpy as np

    onion_mod = importlib.import_module(f"{package.__name__}.solvers.onion")
    preview = addon(package, "preview")
    export = addon(package, "export")
    scene = context.scene
    fighter = fighter_objects(strike)
    targets = target_objects(strike)
    owners = [strike.armature, *(o for o in fighter if o.get("flail_role") in ("link", "head"))]
    saved = export.solo_track(owners, strike.track)
    hidden = others_to_hide(scene, strike, fighter + targets)
    written: dict[str, Path] = {}
    try:
        with preview.hidden_in_render(hidden):
            preview.setup_render(scene, engine, resolution)
            preview.colour_by_role(fighter + targets)
            sweep = list(range(strike.first, strike.last + 1))
            points = preview.world_points(fighter + targets, sweep)
            centre, size = onion_mod.ground_square(points)
            ground = preview.add_ground(scene, size, centre)
            origin = np.array(strike.armature.matrix_world.translation)
            aim = np.array(strike.target.matrix_world.translation) if strike.target is not None else origin
            preview.setup_camera_and_light(scene, points, onion_mod.view_direction(origin, aim))
            if video:
                path = out / f"{strike.name}.mp4"
                began = time.perf_counter()
                with atomic_path(path) as temp:
                    preview.render_movie(scene, str(temp), strike.first, strike.last)
                written["mp4"] = path
                log(
                    f"render_preview: wrote {path} ({strike.last - strike.first + 1} frames, "
                    f"{time.perf_counter() - began:.1f} s)"
                )
            frames = onion_frames or onion_mod.onion_frames(strike.first, strike.follow_end, strike.impact, onion)
            path = out / f"{strike.name}_onion.png"
            began = time.perf_counter()
            still = onion_still(context, preview, onion_mod, fighter, [ground, *targets], frames, strike.impact)
            with atomic_path(path) as temp:
                preview.write_png(str(temp), still)
            written["onion"] = path
            log(
                f"render_preview: wrote {path} (frames {', '.join(map(str, frames))}; "
                f"{time.perf_counter() - began:.1f} s)"
            )
    finally:
        export.unsolo(saved)
        scene.render.film_transparent = False
    return written


def onion_still(context, preview, onion_mod, fighter: list, backdrop: list, frames: list[int], key: int):
    """Ghosts of ``fighter`` at ``frames`` over one render of ``backdrop`` (ground, target) without it."""
    scene = context.scene
    with tempfile.TemporaryDirectory(prefix="flail-onion-") as folder:
        scene.frame_set(key)
        scene.render.film_transparent = False
        with preview.hidden_in_render(fighter):
            preview.render_still(scene, f"{folder}/background.png")
        background = preview.read_image(f"{folder}/background.png")
        layers = []
        scene.render.film_transparent = True
        with preview.hidden_in_render(backdrop):
            for frame in frames:
                scene.frame_set(frame)
                preview.render_still(scene, f"{folder}/pose_{frame:05d}.png", rgba=True)
                layers.append(preview.read_image(f"{folder}/pose_{frame:05d}.png"))
        scene.render.film_transparent = False
    alphas = onion_mod.ghost_alphas(frames, key)
    return onion_mod.composite(background, layers, alphas)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="render_preview.py", description=__doc__.splitlines()[0])
    parser.add_argument("--blend", type=Path, help="the baked .blend (default: the file Blender opened)")
    parser.add_argument("--action", help="the strike to render (default: the first on the timeline)")
    parser.add_argument("--out", type=Path, help="output folder (default: the .blend's folder)")
    parser.add_argument("--engine", choices=("WORKBENCH", "EEVEE"), default="WORKBENCH")
    parser.add_argument("--resolution", default="x".join(map(str, DEFAULT_RESOLUTION)), help="WIDTHxHEIGHT")
    parser.add_argument("--onion", type=int, default=DEFAULT_ONION, help="poses in the onion-skin still")
    parser.add_argument("--onion-frames", help="comma-separated frames for the still instead of --onion")
    parser.add_argument("--no-video", action="store_true", help="only the onion-skin still")
    return parser


def parse_arguments(argv: list[str]):
    args = build_parser().parse_args(argv)
    resolution = parse_resolution(args.resolution)
    if not 1 <= args.onion <= 64:
        raise UsageError("--onion takes 1 to 64 poses")
    frames = None
    if args.onion_frames:
        try:
            frames = sorted({int(f) for f in args.onion_frames.split(",") if f.strip()})
        except ValueError:
            raise UsageError(f"--onion-frames takes whole frame numbers, got {args.onion_frames!r}") from None
    if args.blend is not None and not args.blend.is_file():
        raise UsageError(f".blend not found: {args.blend}")
    return args, resolution, frames


def main(argv: list[str]) -> int:
    try:
        args, resolution, frames = parse_arguments(argv)
    except UsageError as error:
        print(f"render_preview.py: error: {error}", file=sys.stderr)
        return 2
    import bpy

    if args.blend is not None:
        bpy.ops.wm.open_mainfile(filepath=str(args.blend.resolve()))
    elif not bpy.data.filepath:
        print(
            "render_preview.py: error: give a baked .blend (--blend FILE, or blender -b FILE -P ...)", file=sys.stderr
        )
        return 2
    registered_here = not hasattr(bpy.types, "FLAIL_PT_main")
    package = _bootstrap.register_addon()
    try:
        strikes = find_strikes(bpy.context.scene, addon(package, "export"))
        strike = pick_strike(strikes, args.action)
        if frames and not all(strike.first <= f <= strike.last for f in frames):
            raise UsageError(f"--onion-frames must lie within the strike's frames {strike.first}-{strike.last}")
        out = args.out or Path(bpy.data.filepath).parent
        out.mkdir(parents=True, exist_ok=True)
        render_strike(bpy.context, package, strike, out, args.engine, resolution, args.onion, frames, not args.no_video)
        return 0
    except UsageError as error:
        print(f"render_preview.py: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:
        print(f"render_preview.py: render failed: {error}", file=sys.stderr)
        return 1
    finally:
        if registered_here:
            package.unregister()  # Blender 4.2 crashes at exit with add-on classes registered


if __name__ == "__main__":
    exit_with(main(_bootstrap.script_args()))
