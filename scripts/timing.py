"""Per-frame cost of a procedural strike, side by side with doing it the way a Blender user would.

Measured in one run on this machine (medians over repeats, with min and max):
1. the procedural solve (decision, trajectory, torso, IK, footwork, chain) for 1, 36 and 1000
   characters: the pose solve per character, the chain batched over all of them; and the aimed solve the
   Bake operator runs (``plan_head_first_strikes``: the head planned first, up to 6 candidates, the
   chain of each simulated), all characters in one call whose candidates share batched chain runs (1000 of
   them solved once, without repeats), and below 100 characters the same ones one call each, timed in
   turn with it;
2. the native Blender path on the same rig and frame range: an IK constraint with a pole on the arm
   driven along the same hand path, evaluated frame by frame, baked with Bake Action
   (``nla.bake``), and the flail as a rigid-body chain at Blender's default quality and at 100 × 100,
   with its stretch next to its cost;
3. our whole bake inside Blender (``flail.bake_strike``: solve + keys for the bones and the chain),
   and the bare keyframe write of as many keys (``foreach_set``), the floor any bake stands on; the
   ratios printed last say how far above Bake Action and that floor our bake is.

    python scripts/timing.py [--characters 1,36,1000] [--repeats 5] [--json out/timing.json] [--no-blender]
    blender -b -P scripts/timing.py -- [same arguments]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import numpy as np  # noqa: E402
from flail_strike.solvers.bench.clock import per_frame_ms, timed, timed_side_by_side  # noqa: E402
from flail_strike.solvers.chain.simulate import simulate_chain, warm_up  # noqa: E402
from flail_strike.solvers.chain.spec import ChainSpec  # noqa: E402
from flail_strike.solvers.footwork import strike_footwork  # noqa: E402
from flail_strike.solvers.geometry import rot_z  # noqa: E402
from flail_strike.solvers.head_first import plan_head_first_strike, plan_head_first_strikes  # noqa: E402
from flail_strike.solvers.params import StrikeParams, Target, Weapon  # noqa: E402
from flail_strike.solvers.quality.chain import chain_length_error  # noqa: E402
from flail_strike.solvers.request import StrikeRequest  # noqa: E402
from flail_strike.solvers.scene.fighter_rig import fighter_rig  # noqa: E402
from flail_strike.solvers.strike import plan_strike  # noqa: E402


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="timing.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--characters", default="1,36,1000", help="comma-separated character counts")
    p.add_argument("--repeats", type=int, default=5, help="repeats per measurement (median reported)")
    p.add_argument("--json", type=Path, help="write the figures as JSON to this file")
    p.add_argument("--no-blender", action="store_true", help="only the solver figures (no bpy needed)")
    args = p.parse_args(argv)
    try:
        args.characters = [int(c) for c in args.characters.split(",")]
    except ValueError:
        p.error("--characters takes whole numbers separated by commas, e.g. 1,36,1000")
    if args.repeats < 1 or any(c < 1 for c in args.characters):
        p.error("--repeats and --characters must be at least 1")
    return args


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


# ---------------------------------------------------------------------------------------------- solver


def solver_cases(count: int):
    """``count`` fighters, each its own placement and a target inside its striking distance."""
    rig = fighter_rig()
    weapon = Weapon()
    params = StrikeParams()
    cases = []
    for k in range(count):
        yaw = np.radians((k * 37) % 360)
        world = np.eye(4)
        world[:3, :3] = rot_z(yaw)
        world[:3, 3] = [3.0 * (k % 10), 3.0 * (k // 10), 0.0]
        angle = np.radians(-15 + (k * 11) % 40)
        distance = 1.25 + 0.25 * ((k * 7) % 5) / 4
        ahead = world[:3, :3] @ np.array([np.sin(angle) * distance, -np.cos(angle) * distance, 0.0])
        target = Target(position=tuple(world[:3, 3] + ahead))
        cases.append((rig, weapon, target, world, params))
    return cases


def solver_figures(counts: list[int], repeats: int) -> dict:
    warm_up()  # the chain's compiled kernels, before any timing (the 1000-character row has no warm-up call)
    results = {}
    for count in counts:
        cases = solver_cases(count)
        reps = max(1, repeats if count < 100 else repeats // 3)

        def solve_poses(cases=cases):
            return [plan_strike(*c, footwork=strike_footwork) for c in cases]

        strikes = solve_poses()
        frames = strikes[0].frame_count
        anchors = np.stack([s.handle_tip for s in strikes])
        weapon = cases[0][1]
        spec = ChainSpec(
            link_count=weapon.link_count,
            chain_length=weapon.chain_length,
            link_mass=weapon.link_mass,
            head_mass=weapon.head_mass,
            head_radius=weapon.head_radius,
        )
        fps = strikes[0].fps

        def simulate(anchors=anchors, spec=spec, fps=fps):
            return simulate_chain(anchors, spec, fps)

        requests = [StrikeRequest(*c, footwork=strike_footwork) for c in cases]

        def solve_aimed(requests=requests):
            return plan_head_first_strikes(requests)

        def solve_aimed_alone(requests=requests):
            return [plan_head_first_strike(r) for r in requests]

        pose_t = timed(solve_poses, reps)
        chain_t = timed(simulate, reps)
        # in one call and one call each, in turn in every repeat, so their ratio survives a slow spell; a
        # thousand cost some 40 s a pass: solved once in one call, after the smaller counts
        if count < 100:
            aimed_t, alone_t = timed_side_by_side([solve_aimed, solve_aimed_alone], reps)
        else:
            aimed_t, alone_t = timed(solve_aimed, 1, warm_up=False), None
        aimed_frames = plan_head_first_strike(StrikeRequest(*cases[0], footwork=strike_footwork)).frame_count
        motion = simulate()
        stretch = chain_length_error(motion.positions, spec)["max_per_link"]
        total = {k: pose_t[k] + chain_t[k] for k in ("median", "min", "max")} | {"repeats": reps}
        results[str(count)] = {
            "characters": count,
            "frames": frames,
            "pose_ms_per_frame": per_frame_ms(pose_t, frames),
            "chain_ms_per_frame": per_frame_ms(chain_t, frames),
            "total_ms_per_frame": per_frame_ms(total, frames),
            "chain_stretch_max": float(np.max(stretch)),
            "aimed_ms_per_frame": per_frame_ms(aimed_t, aimed_frames),
            "aimed_ms_per_character": {k: (v * 1000.0 / count if k != "repeats" else v) for k, v in aimed_t.items()},
            "aimed_alone_ms_per_frame": None if alone_t is None else per_frame_ms(alone_t, aimed_frames),
        }
        print(f"timing: solver, {count} characters done", file=sys.stderr)
    return results


# ---------------------------------------------------------------------------------------------- blender


def fresh_fighter():
    """``native_rig.fresh_fighter``, imported here: bpy is needed only for the Blender figures."""
    from flail_strike.flail_addon.native_rig import fresh_fighter as fresh

    return fresh()


def bare_key_write(bpy, bones: int, frames: int, repeats: int) -> dict:
    """The floor for any bake: writing as many keys (quaternion + location per bone) with foreach_set."""
    from flail_strike.flail_addon import keys  # bpy: only for the Blender figures (see --no-blender)

    armature = fresh_fighter()
    names = [b.name for b in armature.pose.bones][:bones]
    frame_numbers = np.arange(1, frames + 1, dtype=float)
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (frames, len(names), 1))
    locs = np.zeros((frames, len(names), 3))

    def write():
        action = keys.assign_new_action(armature, "BareKeys")
        keys.write_channels(action, armature, keys.pose_bone_channels(names, frame_numbers, quats, locs))

    t = timed(write, repeats)
    return {"keys": len(names) * 7 * frames, "ms": {k: v * 1000 for k, v in t.items() if k != "repeats"}}


def our_bake(bpy, repeats: int) -> dict:
    from flail_strike.flail_addon.bake import SOLVED  # bpy: only for the Blender figures
    from flail_strike.flail_addon.ownership import read_record

    armature = fresh_fighter()

    def bake():
        SOLVED.clear()  # every repeat solves: the same inputs would otherwise take the strike solved before
        assert bpy.ops.flail.bake_strike() == {"FINISHED"}

    t = timed(bake, repeats)
    frames = int(read_record(armature.animation_data.action).frame_count)
    return {
        "frames": frames,
        "ms": {k: v * 1000 for k, v in t.items() if k != "repeats"},
        "ms_per_frame": per_frame_ms(t, frames),
    }


def rigid_chain(bpy, frames: int, quality: str) -> dict:
    """Blender's rigid-body chain following a keyed arm swing, baked; its cost and its stretch."""
    from flail_strike.flail_addon import rigid_chain as rigid  # bpy: only for the Blender figures
    from flail_strike.flail_addon.ownership import read_record

    armature = fresh_fighter()
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    start = int(read_record(armature.animation_data.action).frame_start)
    end = start + frames - 1
    rigid.build_rigid_chain(bpy.context, armature, quality=quality, frame_start=start, frame_end=end)
    result = rigid.bake_rigid_chain(bpy.context, armature)
    seg = armature.flail_strike.chain_length / armature.flail_strike.link_count
    return {
        "quality": quality,
        "substeps_x_iterations": list(rigid.QUALITY[quality]),
        "ms_per_frame": result["ms_per_frame"],
        "max_joint_gap_m": result["max_gap"],
        "stretch_max": result["max_gap"] / seg,
    }


def blender_figures(repeats: int, strike) -> dict:
    import bpy

    _bootstrap.register_addon()
    out = {"blender": bpy.app.version_string}
    from flail_strike.flail_addon.native_rig import native_ik_bake  # bpy: only for the Blender figures

    out["native_ik_bake"] = native_ik_bake(strike, repeats)
    out["bare_key_write"] = bare_key_write(bpy, out["native_ik_bake"]["bones"], strike.frame_count, repeats)
    out["our_bake"] = our_bake(bpy, repeats)
    print("timing: Blender bakes done", file=sys.stderr)
    out["rigid_chain"] = [rigid_chain(bpy, strike.frame_count, q) for q in ("LOW", "HIGH")]
    return out


def table(figures: dict) -> str:
    rows = ["| measurement | median | min | max |", "|---|---|---|---|"]
    for count, s in figures["solver"].items():
        t = s["total_ms_per_frame"]
        rows.append(
            f"| procedural solve, {count} characters, ms/frame | {t['median']:.3f} | {t['min']:.3f} | {t['max']:.3f} |"
        )
        c = s["chain_ms_per_frame"]
        rows.append(
            f"| of which chain ({count}), ms/frame, stretch {s['chain_stretch_max']:.1e} | {c['median']:.3f} | "
            f"{c['min']:.3f} | {c['max']:.3f} |"
        )
        a = s["aimed_ms_per_frame"]
        rows.append(
            f"| aimed solve (head first), {count} characters in one call, ms/frame of all of them | "
            f"{a['median']:.3f} | {a['min']:.3f} | {a['max']:.3f} |"
        )
        alone = s.get("aimed_alone_ms_per_frame")
        if alone is not None and s["characters"] > 1:
            rows.append(
                f"| the same, one call per character, ms/frame of all of them | {alone['median']:.3f} | "
                f"{alone['min']:.3f} | {alone['max']:.3f} |"
            )
    b = figures.get("blender")
    if b:
        n = b["native_ik_bake"]
        for label, t in (
            ("native IK constraint rig, evaluate, ms/frame", n["evaluate_ms_per_frame"]),
            ("native Bake Action, ms/frame", n["bake_action_ms_per_frame"]),
            ("our bake in Blender (solve + keys), ms/frame", b["our_bake"]["ms_per_frame"]),
        ):
            rows.append(f"| {label} | {t['median']:.3f} | {t['min']:.3f} | {t['max']:.3f} |")
        k = b["bare_key_write"]
        rows.append(
            f"| bare key write of {k['keys']} keys, ms | {k['ms']['median']:.2f} | "
            f"{k['ms']['min']:.2f} | {k['ms']['max']:.2f} |"
        )
        for r in b["rigid_chain"]:
            rows.append(
                f"| rigid-body chain {r['quality']} {r['substeps_x_iterations'][0]}×{r['substeps_x_iterations'][1]}, "
                f"ms/frame, stretch {100 * r['stretch_max']:.1f}% | {r['ms_per_frame']:.3f} | | |"
            )
    return "\n".join(rows)


def ratios(figures: dict) -> dict:
    out = {}
    b = figures.get("blender")
    one = figures["solver"].get("1")
    if b and one:
        bake_action = b["native_ik_bake"]["bake_action_ms"]["median"]
        ours = b["our_bake"]["ms"]["median"]
        out["our_bake_over_bake_action"] = ours / bake_action
        out["our_bake_over_bare_key_write"] = ours / b["bare_key_write"]["ms"]["median"]  # issue 18's floor
        best = max(b["rigid_chain"], key=lambda r: r["substeps_x_iterations"][0])
        native_total = bake_action + best["ms_per_frame"] * b["our_bake"]["frames"]
        out["native_with_best_chain_over_our_bake"] = native_total / ours
        out["rigid_best_chain_over_our_chain_cost"] = best["ms_per_frame"] / one["chain_ms_per_frame"]["median"]
        out["rigid_best_stretch_over_ours"] = best["stretch_max"] / max(one["chain_stretch_max"], 1e-12)
    return out


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    figures = {"machine": machine(), "date": time.strftime("%Y-%m-%d")}
    figures["solver"] = solver_figures(args.characters, args.repeats)
    if not args.no_blender:
        reference = plan_strike(*solver_cases(1)[0], footwork=strike_footwork)
        figures["blender"] = blender_figures(args.repeats, reference)
    figures["ratios"] = ratios(figures)
    if args.json:  # first: minutes of measuring are kept even if the table below fails
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_suffix(".tmp")
        tmp.write_text(json.dumps(figures, indent=2))
        os.replace(tmp, args.json)
    print(table(figures))
    for name, value in figures["ratios"].items():
        print(f"{name}: {value:.2f}")
    sys.stdout.flush()
    # Blender can crash at exit after a rigid-body bake; the figures are out, so leave at once.
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
