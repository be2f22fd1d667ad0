"""The main job: build the built-in fighter, bake the default strike, write the .blend and a preview.

python scripts/demo.py [--out DIR]
blender -b -P scripts/demo.py -- [--out DIR]
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bootstrap  # noqa: E402


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="demo.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=_bootstrap.ROOT / "out", help="output folder (default: out/)")
    args = parser.parse_args(argv)
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    package = _bootstrap.register_addon()
    preview = importlib.import_module(f"{package.__name__}.flail_addon.preview")
    args.out.mkdir(parents=True, exist_ok=True)
    scene = bpy.context.scene
    result = bpy.ops.flail.add_fighter()
    if result != {"FINISHED"}:
        print("demo: could not add the fighter", file=sys.stderr)
        return 1
    blend = args.out / "flail_demo.blend"
    still = args.out / "flail_demo.png"
    preview.setup_render(scene)
    preview.add_ground(scene)
    objects = [o for o in scene.objects if o.get("flail_role")]
    preview.colour_by_role(objects)
    preview.setup_camera_and_light(scene, preview.world_points(objects, [scene.frame_current]))
    preview.render_still(scene, str(still))
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    print(f"demo: wrote {blend}")
    print(f"demo: wrote {still}")
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
