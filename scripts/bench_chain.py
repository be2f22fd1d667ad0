"""Benchmark the flail chain model: per-frame cost of ``solvers.chain.simulate_chain`` and the length
error measured on the same runs.

A 12-link chain over 120 frames, 1, 36 and 1000 characters in one batched call, the handle tip on a
horizontal circle (radius 0.5 m) at 2 and 8 m/s, each character at its own phase. Prints median, min
and max over repeats of the wall time per frame (after one warm-up run), the time per character, and
the worst per-link and total length error.

    python scripts/bench_chain.py [--repeats 5] [--capsules 10] [--json out.json]
    blender -b -P scripts/bench_chain.py -- [same arguments]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from flail_strike.solvers.chain.simulate import simulate_chain  # noqa: E402
from flail_strike.solvers.chain.spec import Capsules, ChainSpec  # noqa: E402
from flail_strike.solvers.quality.chain import chain_length_error  # noqa: E402


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--characters", type=int, nargs="+", default=[1, 36, 1000])
    p.add_argument("--speeds", type=float, nargs="+", default=[2.0, 8.0], help="anchor speed, m/s")
    p.add_argument("--frames", type=int, default=120)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--substeps", type=int, default=8)
    p.add_argument("--links", type=int, default=12)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--capsules", type=int, default=0, help="also time with this many body capsules")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    return p.parse_args(argv)


def anchors(characters: int, speed: float, frames: int, fps: float) -> np.ndarray:
    """(C, F, 3): a horizontal circle of radius 0.5 m at 1.5 m height, one phase per character."""
    t = np.arange(frames) / fps
    phase = 2 * np.pi * np.arange(characters) / max(characters, 1)
    ang = speed / 0.5 * t[None, :] + phase[:, None]
    return np.stack([0.5 * np.cos(ang), 0.5 * np.sin(ang), np.full_like(ang, 1.5)], axis=-1)


def body(count: int, frames: int) -> Capsules:
    """``count`` static capsules around the swing (torso, limbs and clutter), fixed seed."""
    rng = np.random.default_rng(0)
    a = rng.uniform([-0.9, -0.9, 0.2], [0.9, 0.9, 1.8], size=(count, 3))
    b = a + rng.normal(scale=0.25, size=(count, 3))
    rad = rng.uniform(0.04, 0.12, size=count)
    tile = np.zeros((frames, 1, 1))
    return Capsules(a=a[None] + tile, b=b[None] + tile, radius=rad, is_target=np.arange(count) == 0)


def run(args: argparse.Namespace) -> list[dict]:
    spec = ChainSpec(link_count=args.links)
    rows = []
    for caps_count in [0] + ([args.capsules] if args.capsules else []):
        caps = body(caps_count, args.frames) if caps_count else None
        for c in args.characters:
            for v in args.speeds:
                anc = anchors(c, v, args.frames, args.fps)
                motion = simulate_chain(anc, spec, args.fps, substeps=args.substeps, capsules=caps)  # warm-up
                times = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    motion = simulate_chain(anc, spec, args.fps, substeps=args.substeps, capsules=caps)
                    times.append((time.perf_counter() - t0) / args.frames)
                err = chain_length_error(motion, spec)
                med = statistics.median(times)
                rows.append(
                    {
                        "characters": c,
                        "speed_m_s": v,
                        "capsules": caps_count,
                        "ms_per_frame_median": med * 1e3,
                        "ms_per_frame_min": min(times) * 1e3,
                        "ms_per_frame_max": max(times) * 1e3,
                        "us_per_character_frame": med * 1e6 / c,
                        "max_link_error": err["max_per_link"],
                        "max_total_error": err["max_total"],
                        "peak_head_speed_m_s": float(motion.head_speed.max()),
                    }
                )
                print_row(rows[-1])
    return rows


HEADER = (
    f"{'chars':>6} {'m/s':>5} {'caps':>4} {'median ms/f':>11} {'min':>8} {'max':>8} {'us/char/f':>10} "
    f"{'link err':>9} {'total err':>9} {'head m/s':>8}"
)


def print_row(r: dict) -> None:
    print(
        f"{r['characters']:>6d} {r['speed_m_s']:>5.1f} {r['capsules']:>4d} {r['ms_per_frame_median']:>11.3f} "
        f"{r['ms_per_frame_min']:>8.3f} {r['ms_per_frame_max']:>8.3f} {r['us_per_character_frame']:>10.2f} "
        f"{r['max_link_error']:>9.1e} {r['max_total_error']:>9.1e} {r['peak_head_speed_m_s']:>8.1f}",
        flush=True,
    )


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    if args.repeats < 1 or args.frames < 2 or min(args.characters) < 1:
        raise SystemExit("--repeats >= 1, --frames >= 2 and --characters >= 1 are required")
    print(
        f"chain bench: {args.links} links, {args.frames} frames at {args.fps:g} fps, {args.substeps} substeps, "
        f"{args.repeats} repeats; numpy {np.__version__}, scipy {scipy.__version__}, {platform.python_version()}"
    )
    print(HEADER)
    rows = run(args)
    if args.json:
        meta = {
            "links": args.links,
            "frames": args.frames,
            "fps": args.fps,
            "substeps": args.substeps,
            "repeats": args.repeats,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
        }
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=2)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
