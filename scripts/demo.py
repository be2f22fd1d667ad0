"""The main job, end to end: build the built-in fighter, bake the default strike at its target, and
write the .blend, an MP4 of the strike, an onion-skin still of its poses and the JSON report.

    python scripts/demo.py [--out DIR] [--resolution WxH] [--engine WORKBENCH|EEVEE]
    blender -b -P scripts/demo.py -- [--out DIR] [...]

Writes DIR/flail_demo.blend (with the preview camera, so F12 renders what the MP4 shows),
DIR/flail_demo.mp4, DIR/flail_demo_onion.png and DIR/flail_demo_report.json (default DIR: out/).
scripts/bake.py and scripts/render_preview.py do the same for batches and for any baked .blend.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import bpy  # noqa: E402
from _bootstrap import UsageError, exit_with  # noqa: E402
from _files import atomic_path, write_json  # noqa: E402
from _render import parse_resolution, render_strike  # noqa: E402
from flail_strike.flail_addon.batch import add_fighter, bake_batch, save_blend_copy  # noqa: E402
from flail_strike.flail_addon.ownership import scene_strikes  # noqa: E402
from flail_strike.solvers.batch_file import Batch, StrikeSpec  # noqa: E402

NAME = "flail_demo"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=_bootstrap.ROOT / "out", help="output folder (default: out/)")
    parser.add_argument(
        "--resolution", default="640x360", help="WIDTHxHEIGHT of the MP4 and the still (default: 640x360)"
    )
    parser.add_argument(
        "--engine", choices=("WORKBENCH", "EEVEE"), default="WORKBENCH", help="render engine (default: WORKBENCH)"
    )
    args = parser.parse_args(argv)
    try:
        resolution = parse_resolution(args.resolution)
    except UsageError as error:
        parser.error(str(error))
    began = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with _bootstrap.addon_registered():
        context = bpy.context
        fighter = add_fighter(context)
        batch = Batch([StrikeSpec(name=NAME, given_name=NAME)])
        entries = bake_batch(context, batch, fighter, log=lambda line: print(f"demo: {line}"))
        if "error" in entries[0]:
            print(f"demo: the default strike did not bake: {entries[0]['error']}", file=sys.stderr)
            return 1
        args.out.mkdir(parents=True, exist_ok=True)
        strikes = scene_strikes(context.scene)
        log = lambda line: print(f"demo: {line}")  # noqa: E731
        files = render_strike(context, strikes[0], args.out, args.engine, resolution, log=log)
        blend = args.out / f"{NAME}.blend"
        with atomic_path(blend) as temp:  # written whole, or not at all
            save_blend_copy(temp)
        report = args.out / f"{NAME}_report.json"
        write_json(report, entries)
    entry = entries[0]
    print(
        f"demo: {entry['decision']} strike in the {entry['zone']} zone, frames {entry['frames'][0]}-"
        f"{entry['frames'][1]}, impact at frame {entry['impact_frame']} ({time.perf_counter() - began:.1f} s)"
    )
    for path in (blend, files["mp4"], files["onion"], report):
        print(f"demo: wrote {path}")
    return 0


if __name__ == "__main__":
    exit_with(main(_bootstrap.script_args()))
