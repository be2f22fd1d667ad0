"""Rendering one baked strike, for scripts/render_preview.py and scripts/demo.py: the MP4 of the whole
strike and the onion-skin still of its poses, with only its fighter and target in the picture (see
render_preview.py's docstring for what they show and why the still is composited)."""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path

import numpy as np
from _bootstrap import UsageError
from _files import atomic_path
from flail_strike.flail_addon import export, preview
from flail_strike.flail_addon.ownership import ROLE, BakedStrike, owned_objects
from flail_strike.solvers.scene import onion as onion_mod

DEFAULT_RESOLUTION = (960, 540)
DEFAULT_ONION = 7
FIGHTER_ROLES = {"armature", "body", "handle", "link", "head"}
TARGET_ROLES = {"target", "target_body"}


def fighter_objects(strike: BakedStrike) -> list:
    """The fighter's meshes: body and anything else on the armature, and its flail."""

    armature = strike.armature
    ours = {o for o in armature.children_recursive if o.type == "MESH"}
    ours |= {o for o in owned_objects(armature) if o.type == "MESH"}
    return sorted(ours, key=lambda o: o.name)


def target_objects(strike: BakedStrike) -> list:
    if strike.target is None:
        return []
    return [strike.target, *strike.target.children_recursive]


def others_to_hide(scene, strike: BakedStrike, keep: list) -> list:
    """Other fighters, their flails and other strikes' targets: not part of this strike's picture."""
    kept = set(keep) | {strike.armature}
    others = []
    for obj in scene.objects:
        role = obj.get(ROLE)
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
    strike: BakedStrike,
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
    scene = context.scene
    fighter = fighter_objects(strike)
    targets = target_objects(strike)
    owners = [strike.armature, *(o for o in fighter if o.get(ROLE) in ("link", "head"))]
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
            still = onion_still(context, fighter, [ground, *targets], frames, strike.impact)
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


def onion_still(context, fighter: list, backdrop: list, frames: list[int], key: int):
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
