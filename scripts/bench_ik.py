"""Benchmark the IK solvers on the Aristidou & Lasenby (2011) problem the thesis quotes (section 1.3).

One problem for every solver: a chain of 10 unit bones (11 joints, root at the origin) starting as a
gentle arc (each joint bent 0.1 rad about z, so the Jacobian methods do not start singular), and
``--targets`` random reachable targets, uniform in the ball of radius 10 about the root, fixed seed.
Tolerances 1e-2 and 1e-3 (the end effector's distance to the target).

- mean iterations: every solver run batched over all targets (per-item convergence, so each item's
  count is what it would be alone);
- time per solve: a single-target loop over a subset (``--subset`` targets for FABRIK,
  ``--slow-subset`` for the rest), median of ``--repeats`` repeats;
- FABRIK batched: all targets in one call, time divided by the number of targets;
- ikpy (if installed): the same chain as 30 revolute joints (x, y, z per ball), same start pose, its
  ``tol`` set to ours, over ``--ikpy-subset`` targets; its accuracy is measured, not assumed.

Run: ``python scripts/bench_ik.py [--targets 1000] [--seed N] [--json FILE]`` or
``blender -b -P scripts/bench_ik.py -- ARGS``. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from flail_strike.solvers.bench import ik_reference as ik  # noqa: E402

N_BONES = 10
TOLERANCES = (1e-2, 1e-3)
# Aristidou & Lasenby 2011 as quoted by the thesis: (mean iterations, seconds per solve)
THESIS = {
    "FABRIK": (15, 0.01328),
    "CCD": (26, 0.12359),
    "Jacobian transpose": (1311, 12.98947),
    "DLS": (998, 10.48501),
    "SVD-DLS": (808, 9.29652),
}
AIMS = {"fabrik_single_s": 1e-4, "speedup_vs_ikpy_1e-3": 1000.0, "fabrik_batched_s": 5e-6}


def parse_args(argv: list[str]) -> argparse.Namespace:
    if "--" in argv:  # under blender -b -P, everything after "--" is ours
        argv = argv[argv.index("--") + 1 :]
    elif "bpy" in sys.modules:  # inside Blender without "--": its own arguments are not ours
        argv = []
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--targets", type=int, default=1000, help="random reachable targets (default 1000)")
    parser.add_argument("--seed", type=int, default=2011, help="random seed for the targets")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats, median reported")
    parser.add_argument(
        "--subset", type=int, default=1000, help="targets in FABRIK's single-solve loop (default: all, up to 1000)"
    )
    parser.add_argument("--slow-subset", type=int, default=20, help="targets in the other single-solve loops")
    parser.add_argument("--ikpy-subset", type=int, default=20, help="targets solved with ikpy")
    parser.add_argument("--cap", type=int, default=1000, help="max iterations for CCD and the Jacobian methods")
    parser.add_argument("--fabrik-cap", type=int, default=100, help="max iterations for FABRIK (its default)")
    parser.add_argument("--json", type=Path, default=None, help="write the figures to this file")
    args = parser.parse_args(argv)
    for name in ("targets", "repeats", "subset", "slow_subset", "ikpy_subset", "cap", "fabrik_cap"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    return args


def start_chain() -> np.ndarray:
    a = 0.1 * np.arange(N_BONES)
    bones = np.stack([np.cos(a), np.sin(a), np.zeros(N_BONES)], axis=1)
    return np.vstack([np.zeros(3), np.cumsum(bones, axis=0)])


def random_targets(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v * (N_BONES * rng.random(count) ** (1.0 / 3.0))[:, None]


def median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def per_solve_loop(solve: Callable, chain: np.ndarray, targets: np.ndarray, repeats: int) -> float:
    def loop() -> None:
        for t in targets:
            solve(chain, t)

    return median_time(loop, repeats) / len(targets)


def machine() -> dict:
    info = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def ikpy_solver() -> tuple[Callable[[np.ndarray, float], np.ndarray], str] | None:
    """The benchmark chain in ikpy: 3 revolute links (x, y, z) per ball joint, tip link fixed."""
    try:
        import ikpy
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        return None
    links = [OriginLink()]
    for i in range(N_BONES):
        for k, axis in enumerate(np.eye(3)):
            offset = [1.0, 0.0, 0.0] if (i > 0 and k == 0) else [0.0, 0.0, 0.0]
            links.append(URDFLink(f"j{i}{'xyz'[k]}", offset, [0.0, 0.0, 0.0], rotation=axis))
    links.append(URDFLink("tip", [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], joint_type="fixed"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=[False] + [True] * (3 * N_BONES) + [False])
    q0 = np.zeros(len(links))
    q0[1 + 3 * np.arange(1, N_BONES) + 2] = 0.1  # z of balls 1..9: the same arc as start_chain()
    fk0 = chain.forward_kinematics(q0, full_kinematics=True)
    joints0 = np.array([f[:3, 3] for f in fk0[3::3]] + [fk0[-1][:3, 3]])  # each ball's last frame, tip
    if not np.allclose(joints0, start_chain(), atol=1e-9):
        raise RuntimeError("ikpy chain does not reproduce the benchmark's start pose")

    def solve(target: np.ndarray, tol: float | None) -> np.ndarray:
        extra = {} if tol is None else {"tol": tol}
        q = chain.inverse_kinematics(target, initial_position=q0, **extra)
        return chain.forward_kinematics(q)[:3, 3]

    return solve, getattr(ikpy, "__version__", "?")


def ikpy_row(solve: Callable, targets: np.ndarray, ikpy_tol: float | None, tol: float) -> dict:
    """ikpy on ``targets`` with its ``tol`` argument (None: its defaults); accuracy judged against ``tol``."""
    t0 = time.perf_counter()
    ends = np.array([solve(t, ikpy_tol) for t in targets])
    elapsed = (time.perf_counter() - t0) / len(targets)
    err = np.linalg.norm(ends - targets, axis=1)
    print(f"  measured ikpy tol={ikpy_tol}", file=sys.stderr, flush=True)
    return {
        "method": "ikpy",
        "ikpy_tol": ikpy_tol,
        "tol": tol,
        "mean_error": float(err.mean()),
        "max_error": float(err.max()),
        "converged": float(np.mean(err <= tol)),
        "single_s": elapsed,
        "single_targets": len(targets),
    }


def run(args: argparse.Namespace) -> dict:
    chain = start_chain()
    targets = random_targets(args.targets, args.seed)
    fast = targets[: args.subset]
    slow = targets[: args.slow_subset]
    solvers = {
        "FABRIK": (lambda j, t, tol, cap: ik.fabrik(j, t, tol=tol, max_iter=cap), args.fabrik_cap, fast),
        "CCD": (lambda j, t, tol, cap: ik.ccd(j, t, tol=tol, max_iter=cap), args.cap, slow),
        "Jacobian transpose": (
            lambda j, t, tol, cap: ik.jacobian_transpose(j, t, tol=tol, max_iter=cap),
            args.cap,
            slow,
        ),
        "DLS": (lambda j, t, tol, cap: ik.dls(j, t, tol=tol, max_iter=cap, damping=1.0), args.cap, slow),
        "SVD-DLS": (lambda j, t, tol, cap: ik.svd_dls(j, t, tol=tol, max_iter=cap), args.cap, slow),
    }
    ikpy_entry = ikpy_solver()
    rows = []
    for tol in TOLERANCES:
        for name, (solve, cap, subset) in solvers.items():
            res = solve(chain, targets, tol, cap)
            single = per_solve_loop(lambda j, t, s=solve, c=cap, e=tol: s(j, t, e, c), chain, subset, args.repeats)
            subset_iterations = float(res.iterations[: len(subset)].mean())
            row = {
                "method": name,
                "tol": tol,
                "max_iter": cap,
                "mean_iterations": float(res.iterations.mean()),
                "median_iterations": float(np.median(res.iterations)),
                "converged": float(res.converged.mean()),
                "max_error": float(res.error.max()),
                "single_s": single,
                "single_targets": len(subset),
                "single_mean_iterations": subset_iterations,
                "thesis_iterations": THESIS[name][0],
                "thesis_s": THESIS[name][1],
            }
            if name == "FABRIK":
                row["batched_s"] = median_time(
                    lambda s=solve, c=cap, e=tol: s(chain, targets, e, c), args.repeats
                ) / len(targets)
            rows.append(row)
            print(f"  measured {name} tol={tol:g}", file=sys.stderr, flush=True)
        if ikpy_entry is not None:
            rows.append(ikpy_row(ikpy_entry[0], targets[: args.ikpy_subset], tol, tol))
    if ikpy_entry is not None:
        rows.append(ikpy_row(ikpy_entry[0], targets[: args.ikpy_subset], None, 1e-3))
    return {
        "machine": machine(),
        "problem": {
            "bones": N_BONES,
            "bone_length": 1.0,
            "targets": args.targets,
            "seed": args.seed,
            "start_pose": "arc, 0.1 rad about z per joint",
            "target_distribution": "uniform in the ball of radius 10 about the root",
            "repeats": args.repeats,
        },
        "ikpy": None if ikpy_entry is None else ikpy_entry[1],
        "rows": rows,
        "aims": AIMS,
    }


def fmt_time(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def report(data: dict) -> str:
    m = data["machine"]
    p = data["problem"]
    lines = [
        f"Machine: {m.get('cpu', m['processor'])}, {m['cpu_count']} CPUs, {m['platform']}",
        f"Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, ikpy {data['ikpy'] or 'not installed'}",
        f"Problem: {p['bones']} unit bones, {p['targets']} targets {p['target_distribution']}, seed {p['seed']}, "
        f"start pose {p['start_pose']}; times are medians of {p['repeats']} repeats.",
        "Mean iterations and convergence over all targets; single-solve time over the first n targets "
        "(their mean iterations in brackets).",
        "",
    ]
    ikpy_at = {r["tol"]: r for r in data["rows"] if r["method"] == "ikpy" and r["ikpy_tol"] is not None}
    ikpy_default = next((r for r in data["rows"] if r["method"] == "ikpy" and r["ikpy_tol"] is None), None)
    for tol in TOLERANCES:
        ref = ikpy_at.get(tol)
        lines += [
            f"### tolerance {tol:g}",
            "",
            "| method | cap | mean iter | converged | time/solve, single | per iteration | batched/solve "
            "| thesis iter | thesis time | thesis/ours | ikpy/ours |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in (r for r in data["rows"] if r["tol"] == tol and r["method"] != "ikpy"):
            batched = fmt_time(r["batched_s"]) if "batched_s" in r else "–"
            per_it = fmt_time(r["single_s"] / max(r["single_mean_iterations"], 1.0))
            vs_ikpy = f"{ref['single_s'] / r['single_s']:.0f}×" if ref else "–"
            lines.append(
                f"| {r['method']} | {r['max_iter']} | {r['mean_iterations']:.1f} | {100 * r['converged']:.1f}% "
                f"| {fmt_time(r['single_s'])} (n={r['single_targets']}, {r['single_mean_iterations']:.0f} it) "
                f"| {per_it} | {batched} | {r['thesis_iterations']} | {fmt_time(r['thesis_s'])} "
                f"| {r['thesis_s'] / r['single_s']:.0f}× | {vs_ikpy} |"
            )
        if ref:
            lines.append(
                f"| ikpy, tol={tol:g} | – | – | {100 * ref['converged']:.1f}% | {fmt_time(ref['single_s'])} "
                f"(n={ref['single_targets']}) | – | – | – | – | – | 1× |"
            )
            lines.append(
                f"\nikpy (its least-squares tol set to {tol:g}) end-effector error: mean {ref['mean_error']:.2e}, "
                f"max {ref['max_error']:.2e}"
            )
        lines.append("")
    if ikpy_default:
        lines.append(
            f"ikpy at its default tolerance: {fmt_time(ikpy_default['single_s'])} per solve, error mean "
            f"{ikpy_default['mean_error']:.2e}, max {ikpy_default['max_error']:.2e} "
            f"({100 * ikpy_default['converged']:.0f}% within 1e-3)\n"
        )
    lines.append("Aims (printed, not asserted):")
    fab = {r["tol"]: r for r in data["rows"] if r["method"] == "FABRIK"}
    for tol in TOLERANCES:
        r = fab[tol]
        for key, value, label in (
            ("fabrik_single_s", r["single_s"], "single solve <= 0.1 ms"),
            ("fabrik_batched_s", r["batched_s"], "batched <= 5 µs/solve"),
        ):
            verdict = "met" if value <= AIMS[key] else "NOT met"
            lines.append(f"- FABRIK {label} at {tol:g}: {fmt_time(value)} -> {verdict}")
    if 1e-3 in ikpy_at:
        speedup = ikpy_at[1e-3]["single_s"] / fab[1e-3]["single_s"]
        verdict = "met" if speedup >= AIMS["speedup_vs_ikpy_1e-3"] else "NOT met"
        lines.append(f"- FABRIK >= 1000x faster than ikpy at 1e-3: {speedup:.0f}x -> {verdict}")
        if ikpy_default:
            lines.append(
                f"  (vs ikpy at its default tolerance: {ikpy_default['single_s'] / fab[1e-3]['single_s']:.0f}x)"
            )
    else:
        lines.append("- FABRIK vs ikpy: skipped, ikpy is not installed (pip install ikpy)")
    lines.append(
        "\nThesis figures are Aristidou & Lasenby's (2011): their implementation and hardware, tolerance "
        "not restated in the thesis. The ratios compare runs, not implementations."
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(_bootstrap.script_args() if argv is None else argv)
    data = run(args)
    print(report(data))
    if data["ikpy"] is None:
        print("\nikpy: skipped (not installed)")
    if args.json is not None:
        args.json.write_text(json.dumps(data, indent=2), encoding="utf-8")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
