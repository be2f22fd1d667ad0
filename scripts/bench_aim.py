"""Benchmark head-aimed blows: ``solvers.head_first.plan_head_first_strike`` on the built-in fighter.

Times one aimed strike (median, min, max over repeats after a warm-up) against Blender's Bake Action of an
IK-constraint rig over the same frames, measured in the same run; then aims at a grid of targets —
shares of the striking zone (0 at the too-close radius, 1 at the striking distance), angles off the
fighter's front (left positive) and heights (target half height, and k of formula 3.2) — and prints a
table: the miss (head surface to the target point at the impact frame), the evaluations used, the
impact frame against the hand's, the head's speed there and its speed into the target as it first touches
it ("into": along the surface's normal; "-" where it does not touch it), the time, and how far the head at
the impact moves when the target moves 1 mm along x or along y (the larger; issue 14 asks at most 3 mm);
then the miss's median and max, the speed into the target's, and how many targets are that smooth.

    python scripts/bench_aim.py [--kinds side_swing overhead] [--shares 0.1 0.5 0.9] [--angles 0 55 -50]
                                [--heights 0.9:-0.889 0.9:0.111 0.9: 0.9:1.667] [--repeats 5]
                                [--fps 30] [--no-smooth] [--no-blender] [--json out.json]
    blender -b -P scripts/bench_aim.py -- [same arguments]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from flail_strike.solvers.bench.aim_targets import zone_target  # noqa: E402
from flail_strike.solvers.bench.into_target import into_target_summary, into_target_text  # noqa: E402
from flail_strike.solvers.chain.simulate import warm_up  # noqa: E402
from flail_strike.solvers.head_first import plan_head_first_strike  # noqa: E402
from flail_strike.solvers.params import StrikeParams, Target, Weapon  # noqa: E402
from flail_strike.solvers.request import StrikeRequest  # noqa: E402
from flail_strike.solvers.scene.fighter_rig import fighter_rig  # noqa: E402

SMOOTH_MOVE = 0.001  # m the target is moved along x and along y to measure how smoothly the head follows
SMOOTH_LIMIT = 3.0  # the head may move at most this many times as far (issue 14)
HIT_LIMIT = 0.02  # m: issue 14's miss for every struck target (the quality report fails a miss over 5 cm)


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kinds", nargs="+", default=["side_swing", "overhead"], choices=["side_swing", "overhead"])
    p.add_argument("--shares", type=float, nargs="+", default=[0.1, 0.5, 0.9], help="of the striking zone")
    p.add_argument("--angles", type=float, nargs="+", default=[0.0, 55.0, -50.0], help="deg off the front")
    p.add_argument(
        "--heights",
        nargs="+",
        default=["0.9:-0.889", "0.9:0.111", "0.9:", "0.9:1.667"],  # knee 0.5 m, hip 0.95 m, the blow's own, head 1.65 m
        help="HALF_HEIGHT:K (K empty: the blow's own)",
    )
    p.add_argument("--repeats", type=int, default=5, help="repeats of the timed strike")
    p.add_argument("--tolerance", type=float, default=0.05, help="m")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--no-smooth", action="store_true", help="skip the 1 mm moves of each target (a third of the time)")
    p.add_argument("--no-blender", action="store_true", help="skip Blender's Bake Action of the same frames (no bpy)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    return p.parse_args(argv)


def main(argv: list[str]) -> dict:
    args = parse_args(argv)
    warm_up()  # every chain kernel compiled before any timing (a first close target took 0.3 s compiling one)
    rig, weapon = fighter_rig(), Weapon()
    world = np.eye(4)

    def aim(params: StrikeParams, target: Target):
        t0 = time.perf_counter()
        strike = plan_head_first_strike(StrikeRequest(rig, weapon, target, world, params), tolerance=args.tolerance)
        return strike, time.perf_counter() - t0

    def moved_per_mm(strike, params: StrikeParams, target: Target) -> float | None:
        """How far the head at the impact moves per mm the target moves (the larger of x and y); None for
        a strike without a chain (out of reach) or whose moved target is out of reach."""
        if strike.chain is None:
            return None
        head = strike.chain.positions[strike.impact_frame, -1]
        moves = []
        for axis in (0, 1):
            position = list(target.position)
            position[axis] += SMOOTH_MOVE
            moved, _ = aim(params, replace(target, position=tuple(position)))
            if moved.chain is None:
                return None
            moves.append(float(np.linalg.norm(moved.chain.positions[moved.impact_frame, -1] - head)) / SMOOTH_MOVE)
        return max(moves)

    # one aimed strike, timed
    params = StrikeParams(fps=args.fps)
    target = zone_target(rig, weapon, params, 0.5, 0.0, 0.9)
    aim(params, target)  # warm-up
    times = [aim(params, target)[1] for _ in range(max(1, args.repeats))]
    single = {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times), "repeats": len(times)}
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, Python {platform.python_version()}; {args.fps:g} fps")
    print(
        f"one aimed strike (side swing, middle of the zone, front): median {single['median_s'] * 1000:.0f} ms, "
        f"min {single['min_s'] * 1000:.0f} ms, max {single['max_s'] * 1000:.0f} ms over {single['repeats']}"
    )
    if not args.no_blender:  # the yardstick: Blender's own Bake Action of the same frames, this run
        from flail_strike.flail_addon.native_rig import native_ik_bake  # bpy: only for this figure

        strike, _ = aim(params, target)
        with _bootstrap.addon_registered():  # unregistered after: Blender 4.2 crashes at exit with it registered
            native = native_ik_bake(strike, max(1, args.repeats))
        single["bake_action_s"] = native["bake_action_ms"]["median"] / 1000.0
        single["over_bake_action"] = single["median_s"] / single["bake_action_s"]
        single["native_hand_off_path_m"] = native["hand_off_path_m"]
        print(
            f"Blender's Bake Action of an IK-constraint rig over the same {native['frames']} frames (its wrist off "
            f"the strike's by {native['hand_off_path_m']['median'] * 100:.1f} cm median, "
            f"{native['hand_off_path_m']['max'] * 100:.1f} cm at most: no footwork, a spine that hardly turns): median "
            f"{native['bake_action_ms']['median']:.0f} ms; the aimed strike takes "
            f"{single['over_bake_action']:.2f}x that"
        )

    rows = []
    header = f"{'blow':10s} {'share':>5s} {'angle':>6s} {'h':>4s} {'k':>5s} {'decision':9s} {'miss cm':>7s} "
    header += f"{'evals':>5s} {'frame':>5s} {'hand':>4s} {'speed':>6s} {'into':>5s} {'time s':>6s} {'mm/mm':>6s}"
    print(header)
    print("-" * len(header))
    for kind in args.kinds:
        for height in args.heights:
            half_s, _, k_s = height.partition(":")
            half, k = float(half_s), (float(k_s) if k_s else None)
            params = StrikeParams(strike_type=kind, height_coef=k, fps=args.fps)
            for share in args.shares:
                for angle in args.angles:
                    target = zone_target(rig, weapon, params, share, angle, half)
                    strike, dt = aim(params, target)
                    row = dict(
                        kind=kind,
                        share=share,
                        angle=angle,
                        half_height=half,
                        k=params.k,
                        decision=strike.plan.decision,
                        miss_m=strike.miss_m,
                        evaluations=strike.aim_evaluations,
                        impact_frame=strike.impact_frame,
                        hand_impact_frame=strike.hand_impact_frame,
                        head_speed=strike.head_speed,
                        speed_into_target=strike.speed_into_target,
                        time_s=dt,
                        moved_per_mm=None if args.no_smooth else moved_per_mm(strike, params, target),
                    )
                    rows.append(row)
                    if strike.miss_m is None:
                        print(f"{kind:10s} {share:5.2f} {angle:6.0f} {half:4.1f} {params.k:5.2f} {row['decision']}")
                        continue
                    print(
                        f"{kind:10s} {share:5.2f} {angle:6.0f} {half:4.1f} {params.k:5.2f} {row['decision']:9s} "
                        f"{strike.miss_m * 100:7.2f} {strike.aim_evaluations:5d} {strike.impact_frame:5d} "
                        f"{strike.hand_impact_frame:4d} {strike.head_speed:6.1f} "
                        + ("    -" if strike.speed_into_target is None else f"{strike.speed_into_target:5.1f}")
                        + f" {dt:6.3f}"
                        + ("" if row["moved_per_mm"] is None else f" {row['moved_per_mm']:6.1f}")
                    )
    misses = [r["miss_m"] for r in rows if r["miss_m"] is not None]
    summary = {
        "strikes": len(misses),
        "within_tolerance": sum(m <= args.tolerance for m in misses),
        "within_hit_limit": sum(m <= HIT_LIMIT for m in misses),
        "miss_median_m": statistics.median(misses) if misses else None,
        "miss_max_m": max(misses) if misses else None,
        "evaluations_median": statistics.median(r["evaluations"] for r in rows),
        "time_median_s": statistics.median(r["time_s"] for r in rows),
        "time_max_s": max(r["time_s"] for r in rows),
    }
    struck = [r for r in rows if r["miss_m"] is not None]
    summary["into_target"] = into_target_summary([r["speed_into_target"] for r in struck], [r["kind"] for r in struck])
    moved = [r["moved_per_mm"] for r in rows if r["moved_per_mm"] is not None]
    if moved:
        summary["moved_per_mm_median"] = statistics.median(moved)
        summary["smooth"] = sum(m <= SMOOTH_LIMIT for m in moved)
    if misses:
        print(
            f"grid: {summary['within_tolerance']}/{summary['strikes']} within {args.tolerance * 100:.0f} cm, "
            f"{summary['within_hit_limit']} within {HIT_LIMIT * 100:.0f} cm; miss "
            f"median {summary['miss_median_m'] * 100:.2f} cm, max {summary['miss_max_m'] * 100:.2f} cm; evaluations "
            f"median {summary['evaluations_median']:.0f}; time median {summary['time_median_s'] * 1000:.0f} ms, max "
            f"{summary['time_max_s'] * 1000:.0f} ms"
        )
    if struck:
        print(f"into the target, as the head first touches it in the blow: {into_target_text(summary['into_target'])}")
    if moved:
        print(
            f"smooth: {summary['smooth']}/{len(moved)} targets move the head at most {SMOOTH_LIMIT:g} mm per mm the "
            f"target moves (median {summary['moved_per_mm_median']:.2f} mm per mm)"
        )
    result = {
        "single": single,
        "grid": rows,
        "summary": summary,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
    }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return result


if __name__ == "__main__":
    main(_bootstrap.script_args())
    _bootstrap.exit_with(0)  # past Blender 4.2's crash at exit once its exporters' modules were imported
