"""Motion-quality grid: solve a grid of targets, judge every strike, write a table and contact sheets.

The grid spans the decision's distance bands (out of reach, lunge, in place, step back), the four
zones (front, left, right, behind), target heights from knee to head, and both strike types. Each case
is solved like the Bake operator solves it (the head-aimed strike with footwork when ``solvers.aim`` is
there, else ``plan_strike`` with footwork) and judged by ``solvers.quality.report``. Outputs, each
written atomically into ``--out``:

- ``quality.md`` and ``quality.json``: every metric per case with pass/fail against its threshold;
- ``contact_sheet.png``: per case a top and a side view of the hand and head paths, the stick figure
  at the impact and faint at the strike's start and end, the target;
- ``profiles.png``: per case the hand and head speeds and the main joint angles over time.

    python scripts/quality.py [--out DIR] [--reduced]
    blender -b -P scripts/quality.py -- [--out DIR] [--reduced]
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bootstrap  # noqa: E402

PKG = _bootstrap.load_package().__name__


def _mod(name: str) -> Any:
    return importlib.import_module(f"{PKG}.solvers.{name}")


report_mod = _mod("quality.report")
params_mod = _mod("params")
decision_mod = _mod("decision")
fighter_mod = _mod("fighter_rig")
footwork_mod = _mod("footwork")
strike_mod = _mod("strike")
trajectory_mod = _mod("trajectory")

TARGET_HALF_HEIGHT = 0.9  # m: the built-in target's
TARGET_RADIUS = 0.3
HEIGHTS: dict[str, float] = {"knee": 0.5, "hip": 0.95, "chest": 1.3, "head": 1.65}  # aimed z, m
ZONES: dict[str, tuple[float, ...]] = {
    "front": (0.0, 20.0),
    "left": (60.0,),
    "right": (-50.0,),
    "behind": (180.0, 135.0),
}
# Where in each band a case sits: a share of the way from the band's near edge to its far edge.
BANDS: dict[str, tuple[float, ...]] = {
    "step_back": (0.5,),
    "in_place": (0.3, 0.8),
    "lunge": (0.5,),
    "out_of_reach": (0.3,),
}
STRIKE_TYPES = ("side_swing", "overhead")
OUT_OF_REACH_MARGIN = 0.3  # m past the lunge radius, at the share above
REDUCED: tuple[
    tuple[str, str, str, str], ...
] = (  # band, zone, height, type: each band, zone, height, type at least once
    ("in_place", "front", "chest", "side_swing"),
    ("in_place", "left", "hip", "overhead"),
    ("in_place", "right", "head", "side_swing"),
    ("in_place", "behind", "chest", "overhead"),
    ("lunge", "front", "chest", "overhead"),
    ("lunge", "left", "knee", "side_swing"),
    ("step_back", "front", "hip", "side_swing"),
    ("step_back", "right", "chest", "overhead"),
    ("out_of_reach", "front", "chest", "side_swing"),
)


@dataclass(frozen=True)
class Case:
    """One grid point: where the target stands and how the blow is struck."""

    name: str
    band: str
    zone: str
    angle: float  # deg, left positive, from the fighter's forward (−Y)
    height: str
    strike_type: str
    distance: float  # m, fighter centre to the target's surface
    target: Any  # params.Target
    params: Any  # params.StrikeParams


@dataclass
class CaseResult:
    case: Case
    decision: str
    zone: str
    strike: Any = None
    sample: Any = None
    series: Any = None
    report: Any = None
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def struck(self) -> bool:
        return self.report is not None

    @property
    def decision_ok(self) -> bool:
        return self.decision == self.case.band and (self.case.band == "out_of_reach" or self.zone == self.case.zone)

    @property
    def passed(self) -> bool:
        return self.decision_ok and (self.report is None or self.report.passed)


MIN_BAND = 0.05  # m: a band narrower than this for a blow (a knee-height target has no step-back band) is left out


def _band_distance(band: str, share: float, rig: Any, weapon: Any, params: Any, aim_z: float) -> float | None:
    """A surface distance ``share`` of the way through ``band`` for this blow (radii from the decision),
    or None when the band is (nearly) empty for it."""
    radii = decision_mod.derive_radii(rig, weapon, params, aim_z)
    body = decision_mod.body_radius(rig)
    edges = {
        "step_back": (body, radii.too_close),
        "in_place": (radii.too_close, radii.strike),
        "lunge": (radii.strike, radii.lunge),
        "out_of_reach": (radii.lunge, radii.lunge + 2 * OUT_OF_REACH_MARGIN),
    }
    lo, hi = edges[band]
    return lo + share * (hi - lo) if hi - lo >= MIN_BAND else None


def grid(reduced: bool = False) -> list[Case]:
    """The cases: every band × zone angle × height × strike type, or the REDUCED selection."""
    rig = fighter_mod.fighter_rig()
    weapon = params_mod.Weapon()
    combos = []
    if reduced:
        for band, zone, height, kind in REDUCED:
            combos.append(
                (band, BANDS[band][-1] if band == "in_place" else BANDS[band][0], zone, ZONES[zone][0], height, kind)
            )
    else:
        for kind in STRIKE_TYPES:
            for height in HEIGHTS:
                for zone, angles in ZONES.items():
                    for angle in angles:
                        for band, shares in BANDS.items():
                            for share in shares:
                                combos.append((band, share, zone, angle, height, kind))
    centre = decision_mod.centre_of(rig)
    cases = []
    for band, share, zone, angle, height, kind in combos:
        k = (HEIGHTS[height] - TARGET_HALF_HEIGHT) / (0.5 * TARGET_HALF_HEIGHT)  # formula 3.2: z = h + h·k/2
        params = params_mod.StrikeParams(strike_type=kind, height_coef=k)
        distance = _band_distance(band, share, rig, weapon, params, HEIGHTS[height])
        if distance is None:
            continue
        a = math.radians(angle)
        along = distance + TARGET_RADIUS
        position = (centre[0] + along * math.sin(a), centre[1] - along * math.cos(a), 0.0)
        target = params_mod.Target(position=position, half_height=TARGET_HALF_HEIGHT, radius=TARGET_RADIUS)
        name = f"{band}/{zone}{angle:+.0f}/{height}/{kind}/{distance:.2f}m"
        cases.append(Case(name, band, zone, angle, height, kind, distance, target, params))
    return cases


PLANNERS = ("search", "head-first")  # solvers.aim's search (the Bake operator's) and solvers.head_first


def solve(rig: Any, weapon: Any, target: Any, params: Any, planner: str = "search") -> Any:
    """The Strike the Bake operator would make (``planner`` "search"), or the head-first planner's."""
    world = np.eye(4)
    if planner == "head-first":
        return _mod("head_first").plan_head_first_strike(
            rig, weapon, target, world, params, footwork=footwork_mod.strike_footwork
        )
    return _mod("aim").best_aimed_strike(rig, weapon, target, world, params, footwork=footwork_mod.strike_footwork)


def run_case(case: Case, planner: str = "search") -> CaseResult:
    rig = fighter_mod.fighter_rig()
    weapon = params_mod.Weapon()
    t0 = time.perf_counter()
    strike = solve(rig, weapon, case.target, case.params, planner)
    result = CaseResult(case, strike.plan.decision, strike.plan.zone, strike=strike, warnings=list(strike.warnings))
    if strike.frame_count:
        result.sample = report_mod.sample_from_strike(strike, rig, weapon)
        result.series = report_mod.motion_series(result.sample)
        result.report = report_mod.report_from_series(result.series)
    result.seconds = time.perf_counter() - t0
    return result


def run_grid(cases: list[Case], log: Any = None, planner: str = "search") -> list[CaseResult]:
    results = []
    for i, case in enumerate(cases):
        r = run_case(case, planner)
        results.append(r)
        if log is not None:
            verdict = "pass" if r.passed else "FAIL"
            worst = r.report.worst if r.report else None
            extra = f" worst {worst.name} {worst.ratio:.2f}" if worst else ""
            print(f"[{i + 1}/{len(cases)}] {case.name}: {r.decision} {verdict}{extra} ({r.seconds:.2f} s)", file=log)
    return results


# --------------------------------------------------------------------------------------------------
# tables


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def summary(results: list[CaseResult]) -> dict[str, Any]:
    """Counts and, per metric, the worst case (largest value/threshold ratio)."""
    worst: dict[str, dict[str, Any]] = {}
    for r in results:
        for m in r.report.metrics if r.report else ():
            if m.name not in worst or m.ratio > worst[m.name]["ratio"]:
                worst[m.name] = {"case": r.case.name, "value": m.value, "threshold": m.threshold, "ratio": m.ratio}
    return {
        "cases": len(results),
        "passed": sum(r.passed for r in results),
        "struck": sum(r.struck for r in results),
        "failed": [r.case.name for r in results if not r.passed],
        "worst_per_metric": worst,
    }


def as_json(results: list[CaseResult]) -> dict[str, Any]:
    rows = []
    for r in results:
        c = r.case
        rows.append(
            {
                "case": c.name,
                "band": c.band,
                "zone": c.zone,
                "angle": c.angle,
                "height": c.height,
                "strike_type": c.strike_type,
                "distance_m": c.distance,
                "target": list(c.target.position),
                "decision": r.decision,
                "planned_zone": r.zone,
                "decision_ok": r.decision_ok,
                "passed": r.passed,
                "seconds": r.seconds,
                "warnings": r.warnings,
                "report": r.report.as_dict() if r.report else None,
            }
        )
    thresholds = {m.name: {"threshold": m.threshold, "unit": m.unit, "what": m.description} for m in report_mod.METRICS}
    return {"summary": summary(results), "thresholds": thresholds, "cases": rows}


def as_markdown(results: list[CaseResult]) -> str:
    names = [m.name for m in report_mod.METRICS]
    s = summary(results)
    lines = [
        "# Motion-quality grid",
        "",
        f"{s['passed']} of {s['cases']} cases pass ({s['struck']} struck; out-of-reach cases pass when the "
        "decision says so). A value in **bold** fails its threshold.",
        "",
        "## Thresholds and the worst case per metric",
        "",
        "| metric | threshold | unit | what | worst value | ratio | case |",
        "|---|---:|---|---|---:|---:|---|",
    ]
    for m in report_mod.METRICS:
        w = s["worst_per_metric"].get(m.name)
        tail = f"{w['value']:.4g} | {w['ratio']:.2f} | {w['case']}" if w else "- | - | -"
        limit = f"≥ {m.threshold:g}" if m.at_least else f"{m.threshold:g}"
        lines.append(f"| {m.name} | {limit} | {m.unit} | {m.description} | {tail} |")
    lines += ["", "## Cases", "", "| case | decision | result | worst | " + " | ".join(names) + " |"]
    lines.append("|---|---|---|---|" + "---:|" * len(names))
    for r in results:
        cells = []
        for n in names:
            if r.report is None or n not in r.report:
                cells.append("-")
                continue
            m = r.report[n]
            cells.append(f"{m.value:.3g}" if m.passed else f"**{m.value:.3g}**")
        worst = r.report.worst if r.report else None
        worst_text = f"{worst.name} {worst.ratio:.2f}" if worst else "-"
        decision = r.decision if r.decision_ok else f"**{r.decision}** (want {r.case.band})"
        verdict = "pass" if r.passed else "**FAIL**"
        lines.append(f"| {r.case.name} | {decision} | {verdict} | {worst_text} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------
# contact sheets


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


SKIP_BONES = ("weapon_l", "weapon_r")


def _segments(result: CaseResult, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Bone segments (S, 2, 3) at a frame in the solve frame, and a bool (S,) for the striking arm."""
    sample = result.sample
    sf = sample.solve_frame()
    pose = sample.solve_pose(sf)
    rig = sf.rig
    skip = {rig.index(r) for r in SKIP_BONES if rig.has_role(r)}
    keep = [i for i in range(rig.bone_count) if i not in skip]
    side = sample.strike_side
    arm = {rig.index(f"{b}_{side}") for b in ("upperarm", "lowerarm", "hand")}
    segs = np.stack([pose.heads[frame, keep], pose.tails[frame, keep]], axis=1)
    return segs, np.array([i in arm for i in keep])


def _views(result: CaseResult) -> dict[str, Any]:
    """Everything a panel draws, in the solve frame: paths, stick figures, target, and the side-view axis."""
    sample = result.sample
    sf = sample.solve_frame()
    target = sf.to_solve(np.asarray(result.case.target.position, float))
    toward = target[:2] / max(float(np.linalg.norm(target[:2])), 1e-9)
    out = {"target": target, "toward": toward, "sf": sf}
    pose = sample.solve_pose(sf)
    out["hand"] = pose.heads[:, sf.rig.index(f"hand_{sample.strike_side}")]
    out["head"] = sf.to_solve(sample.chain[:, -1]) if sample.chain is not None else None
    out["chain_impact"] = sf.to_solve(sample.chain[sample.impact]) if sample.chain is not None else None
    phases = result.strike.phases
    blow = (phases.get("strike_start", 0), phases.get("follow_end", sample.frame_count - 1))
    out["frames"] = {"faint": list(blow), "impact": sample.impact, "blow": blow}
    out["aim"] = None if sample.aim_point is None else sf.to_solve(sample.aim_point)
    return out


def _top(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top view, turned half a turn so the fighter's forward (−Y) points up (a rotation, not a mirror)."""
    p = np.asarray(p)
    return -p[..., 0], -p[..., 1]


def _draw_panel(ax_top: Any, ax_side: Any, result: CaseResult) -> None:
    c = result.case
    for ax in (ax_top, ax_side):
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect("equal")
    colour = "#2a7d2a" if result.passed else "#c0392b"
    for ax in (ax_top, ax_side):
        for spine in ax.spines.values():
            spine.set_edgecolor(colour)
            spine.set_linewidth(1.5 if result.passed else 2.5)
    worst = result.report.worst if result.report else None
    verdict = "pass" if result.passed else "FAIL"
    title = f"{c.band} {c.zone}{c.angle:+.0f} {c.height} {c.strike_type}"
    sub = f"{verdict}: {worst.name} {worst.ratio:.2f}" if worst else f"{verdict}: {result.decision}"
    ax_top.set_title(f"{title}\n{sub}", fontsize=6, color=colour, loc="left")
    target_xy = np.array(c.target.position[:2])
    circle = _pyplot().Circle(_top(target_xy), c.target.radius, color="0.6", fill=False, lw=1)
    ax_top.add_patch(circle)
    if not result.struck:
        for ax in (ax_top, ax_side):
            ax.text(0.5, 0.5, result.decision.replace("_", " "), transform=ax.transAxes, ha="center", fontsize=7)
        ax_top.plot(*_top(np.zeros(2)), "ko", ms=3)
        ax_top.set_xlim(-3, 3)
        ax_top.set_ylim(-3, 3)
        ax_side.set_xlim(-0.5, 3.5)
        ax_side.set_ylim(-0.1, 2.2)
        return
    v = _views(result)
    toward = v["toward"]

    def side(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(p)
        return p[..., 0] * toward[0] + p[..., 1] * toward[1], p[..., 2]

    from matplotlib.collections import LineCollection

    for frame, tone, lw in [(f, "0.75", 0.6) for f in v["frames"]["faint"]] + [(v["frames"]["impact"], "k", 0.9)]:
        segs, arm = _segments(result, frame)
        colours = np.where(arm, "#d35400", tone) if tone == "k" else np.full(len(arm), tone)
        ax_top.add_collection(LineCollection(np.stack(_top(segs), axis=-1), colors=colours, linewidths=lw))
        ax_side.add_collection(LineCollection(np.stack(side(segs), axis=-1), colors=colours, linewidths=lw))
    lo, hi = v["frames"]["blow"]
    paths = [("hand", "#2471a3")] + ([("head", "#c0392b")] if v["head"] is not None else [])
    for key, col in paths:  # the whole clip faint, the blow (strike start to follow-through end) solid
        for ax, view in ((ax_top, _top), (ax_side, side)):
            ax.plot(*view(v[key]), color=col, lw=0.5, alpha=0.3)
            ax.plot(*view(v[key][lo : hi + 1]), color=col, lw=0.8)
    if v["head"] is not None:
        impact = v["frames"]["impact"]
        for ax, view in ((ax_top, _top), (ax_side, side)):
            ax.plot(*view(v["chain_impact"]), color="#e67e22", lw=0.8)
            ax.plot(*view(v["head"][impact]), "o", color="#c0392b", ms=2.5)
    if v["aim"] is not None:
        for ax, view in ((ax_top, _top), (ax_side, side)):
            ax.plot(*view(v["aim"]), "x", color="0.2", ms=3.5, mew=0.8)
    t_along = float(v["target"][:2] @ toward)
    r, h = c.target.radius, c.target.half_height
    ax_side.add_patch(_pyplot().Rectangle((t_along - r, 0.0), 2 * r, 2 * h, color="0.6", fill=False, lw=1))
    ax_side.axhline(0.0, color="0.5", lw=0.5)
    pts = np.concatenate([v["hand"], v["head"] if v["head"] is not None else v["hand"], v["target"][None]])
    u, w = _top(pts[:, :2])
    pad = 0.35
    ax_top.set_xlim(min(u.min(), -0.5) - pad, max(u.max(), 0.5) + pad)
    ax_top.set_ylim(min(w.min(), -0.5) - pad, max(w.max(), 0.5) + pad)
    a, z = side(pts)
    ax_side.set_xlim(min(a.min(), -0.5) - 0.1, max(a.max(), t_along + r) + 0.1)
    ax_side.set_ylim(-0.05, max(2.0, z.max() + 0.1))


def _sheet_shape(n: int, per_case: int) -> tuple[int, int]:
    cols = max(1, min(n, int(math.ceil(math.sqrt(n * 1.6)))))
    return int(math.ceil(n / cols)), cols * per_case


def _save(fig: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=110)
    os.replace(tmp, path)


def contact_sheet(results: list[CaseResult], path: Path) -> Path:
    """One PNG: per case a top view (forward up) and a side view (toward the target, right)."""
    plt = _pyplot()
    rows, cols = _sheet_shape(len(results), 2)
    fig, axes = plt.subplots(rows, cols, figsize=(1.5 * cols, 1.75 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for i, result in enumerate(results):
        r, c = divmod(i, cols // 2)
        ax_top, ax_side = axes[r, 2 * c], axes[r, 2 * c + 1]
        ax_top.axis("on")
        ax_side.axis("on")
        _draw_panel(ax_top, ax_side, result)
    fig.suptitle(
        "Per case: top view (forward up) | side view (target right). Blue hand, red flail head (solid: the blow),\n"
        "orange chain and black body at impact (arm orange), grey body at strike start and follow-through end,\n"
        "x the aimed point, grey the target; red frame: a threshold fails (title: the worst metric, value/threshold)",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0, 1, 1.0 - 0.45 / fig.get_figheight()), pad=0.3, h_pad=0.6, w_pad=0.2)
    _save(fig, path)
    plt.close(fig)
    return path


def profile_sheet(results: list[CaseResult], path: Path) -> Path:
    """One PNG: per struck case the hand/head speed and the main joint angles against time from the impact."""
    plt = _pyplot()
    struck = [r for r in results if r.struck]
    rows, cols = _sheet_shape(max(len(struck), 1), 2)
    fig, axes = plt.subplots(rows, cols, figsize=(1.9 * cols, 1.5 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for i, result in enumerate(struck):
        r, c = divmod(i, cols // 2)
        ax_v, ax_a = axes[r, 2 * c], axes[r, 2 * c + 1]
        ms = result.series
        t = ms.time
        side = 0 if result.sample.strike_side == "l" else 1
        for ax in (ax_v, ax_a):
            ax.axis("on")
            ax.tick_params(labelsize=4, length=2, pad=1)
            ax.axvline(0.0, color="0.5", lw=0.5, ls="--")
        ax_v.plot(t, ms.series["hand_speed"], color="#2471a3", lw=0.8, label="hand")
        if "head_speed" in ms.series:
            ax_v.plot(t, ms.series["head_speed"], color="#c0392b", lw=0.8, label="head")
        ax_v.set_title(f"{result.case.name}\nspeed m/s", fontsize=5, loc="left")
        curves = (
            ("elbow", ms.series["elbow_flexion"][:, side], "#d35400"),
            ("knee L", ms.series["knee_flexion"][:, 0], "#7d3c98"),
            ("knee R", ms.series["knee_flexion"][:, 1], "#a569bd"),
            ("spine", ms.series["spine_twist"], "#117a65"),
            ("shoulder", ms.series["shoulder_cone"][:, side], "#b7950b"),
        )
        for label, values, col in curves:
            ax_a.plot(t, values, color=col, lw=0.7, label=label)
        ax_a.set_title("angles deg", fontsize=5, loc="left")
        if i == 0:
            ax_v.legend(fontsize=4, frameon=False)
            ax_a.legend(fontsize=4, frameon=False, ncol=2)
    fig.suptitle("Speeds and joint angles against time from the impact (s); dashed line = impact", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.985), pad=0.3, h_pad=0.5, w_pad=0.3)
    _save(fig, path)
    plt.close(fig)
    return path


def write_outputs(results: list[CaseResult], out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "quality.json", "markdown": out / "quality.md"}
    _atomic_write(paths["json"], json.dumps(as_json(results), indent=1, default=float).encode())
    _atomic_write(paths["markdown"], as_markdown(results).encode())
    paths["contact_sheet"] = contact_sheet(results, out / "contact_sheet.png")
    paths["profiles"] = profile_sheet(results, out / "profiles.png")
    return paths


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="quality.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=_bootstrap.ROOT / "out" / "quality", help="output folder")
    parser.add_argument("--reduced", action="store_true", help="the small grid the tests run")
    parser.add_argument("--planner", choices=PLANNERS, default="search", help="how the head is aimed")
    args = parser.parse_args(argv)
    cases = grid(reduced=args.reduced)
    results = run_grid(cases, log=sys.stdout, planner=args.planner)
    paths = write_outputs(results, args.out)
    s = summary(results)
    print(f"quality: {s['passed']}/{s['cases']} cases pass ({args.planner} planner)")
    for name in s["failed"]:
        print(f"  FAIL {name}")
    for p in paths.values():
        print(f"quality: wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
