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
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import bpy  # noqa: E402
from _bootstrap import UsageError, exit_with  # noqa: E402
from _render import DEFAULT_ONION, DEFAULT_RESOLUTION, parse_resolution, render_strike  # noqa: E402
from flail_strike.flail_addon.ownership import BakedStrike, scene_strikes  # noqa: E402


def pick_strike(strikes: list[BakedStrike], name: str | None) -> BakedStrike:
    if not strikes:
        raise UsageError("the file holds no baked strike (bake one with scripts/bake.py or the Flail panel)")
    if name is None:
        return strikes[0]
    for strike in strikes:
        if name in (strike.name, strike.action.name):
            return strike
    raise UsageError(f"no strike named '{name}' (there are: {', '.join(s.name for s in strikes)})")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="render_preview.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--blend", type=Path, help="the baked .blend (default: the file Blender opened)")
    parser.add_argument("--action", help="the strike to render (default: the first on the timeline)")
    parser.add_argument("--out", type=Path, help="output folder (default: the .blend's folder)")
    parser.add_argument("--engine", choices=("WORKBENCH", "EEVEE"), default="WORKBENCH")
    parser.add_argument(
        "--resolution",
        default="x".join(map(str, DEFAULT_RESOLUTION)),
        help=f"WIDTHxHEIGHT (default: {DEFAULT_RESOLUTION[0]}x{DEFAULT_RESOLUTION[1]})",
    )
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
    if args.blend is not None:
        bpy.ops.wm.open_mainfile(filepath=str(args.blend.resolve()))
    elif not bpy.data.filepath:
        print(
            "render_preview.py: error: give a baked .blend (--blend FILE, or blender -b FILE -P ...)", file=sys.stderr
        )
        return 2
    with _bootstrap.addon_registered():
        try:
            strikes = scene_strikes(bpy.context.scene)
            strike = pick_strike(strikes, args.action)
            if frames and not all(strike.first <= f <= strike.last for f in frames):
                raise UsageError(f"--onion-frames must lie within the strike's frames {strike.first}-{strike.last}")
            out = args.out or Path(bpy.data.filepath).parent
            out.mkdir(parents=True, exist_ok=True)
            render_strike(bpy.context, strike, out, args.engine, resolution, args.onion, frames, not args.no_video)
            return 0
        except UsageError as error:
            print(f"render_preview.py: error: {error}", file=sys.stderr)
            return 2
        except RuntimeError as error:
            print(f"render_preview.py: render failed: {error}", file=sys.stderr)
            return 1


if __name__ == "__main__":
    exit_with(main(_bootstrap.script_args()))
