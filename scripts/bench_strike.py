"""Benchmark the strike solver: wall time of ``solvers.strike.plan_strike`` for a 120-frame strike.

One character (the built-in fighter, a side swing and an overhead), then 36 characters solved one
after another, each its own height, placement and target (the solver is vectorised over frames, not
over characters). Prints the median, min and max over repeats after one warm-up run.

    python scripts/bench_strike.py [--frames 120] [--repeats 15] [--characters 36] [--json out.json]
    blender -b -P scripts/bench_strike.py -- [same arguments]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from flail_strike.solvers.frame import transform_rig  # noqa: E402
from flail_strike.solvers.geometry import rot_z  # noqa: E402
from flail_strike.solvers.params import StrikeParams, Target, Weapon  # noqa: E402
from flail_strike.solvers.scene.fighter_rig import fighter_rig  # noqa: E402
from flail_strike.solvers.strike import plan_strike  # noqa: E402


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=120, help="frames per strike")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--characters", type=int, default=36)
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    return p.parse_args(argv)


def case(k: int, frames: int, fps: float, kind: str = "side_swing") -> tuple:
    """Character k: its own height, world placement (yaw, centimetre scale for odd k) and target."""
    height = 1.6 + 0.4 * ((k * 7) % 10) / 10.0
    rig = fighter_rig(height)
    yaw = (k * 37.0) % 360.0 - 180.0
    scale = 0.01 if k % 2 else 1.0
    m = np.eye(4)
    m[:3, :3] = scale * rot_z(math.radians(yaw))
    m[:3, 3] = [2.0 * (k % 6), 2.0 * (k // 6), 0.0]
    armature = transform_rig(rig, np.eye(3), 1.0 / scale, np.zeros(3))  # armature units: cm when scale is 0.01
    angle = math.radians((k * 23.0) % 100.0 - 40.0 + yaw)
    d = 1.5 + 0.1 * (k % 3)
    target = Target(position=(m[0, 3] + d * math.sin(angle), m[1, 3] - d * math.cos(angle), 0.0))
    params = StrikeParams(strike_type=kind, fps=fps, total_time=(frames - 1) / fps)
    return armature, Weapon(), target, m, params


def timed(fn, repeats: int) -> list[float]:
    fn()  # warm-up: imports, caches
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summary(times: list[float]) -> dict:
    return {"median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times), "max_ms": 1e3 * max(times)}


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    results: dict = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "machine": platform.processor() or platform.machine(),
        "frames": args.frames,
        "fps": args.fps,
    }
    print(f"plan_strike, {args.frames} frames at {args.fps:g} fps; numpy {np.__version__}, scipy {scipy.__version__}")
    for kind in ("side_swing", "overhead"):
        inputs = case(0, args.frames, args.fps, kind)
        strike = plan_strike(*inputs)
        assert strike.frame_count == args.frames, strike.frame_count
        stats = summary(timed(lambda inputs=inputs: plan_strike(*inputs), args.repeats))
        results[f"one_{kind}"] = stats
        print(
            f"  1 character, {kind:10s}: median {stats['median_ms']:6.2f} ms "
            f"(min {stats['min_ms']:.2f}, max {stats['max_ms']:.2f}) over {args.repeats} runs; {strike.decision}"
        )
    cases = [case(k, args.frames, args.fps, ("side_swing", "overhead")[k % 2]) for k in range(args.characters)]

    def all_characters() -> None:
        for c in cases:
            plan_strike(*c)

    stats = summary(timed(all_characters, max(3, args.repeats // 5)))
    per = stats["median_ms"] / max(args.characters, 1)
    results["many"] = {**stats, "characters": args.characters, "per_character_ms": per}
    print(
        f"  {args.characters} characters, one after another: median {stats['median_ms']:.1f} ms "
        f"({per:.2f} ms per character)"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
