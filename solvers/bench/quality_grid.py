"""The motion-quality grid: targets across the decision's distance bands, the four zones, heights from
knee to head and both blows, each solved as the Bake operator solves it and judged by the quality report.

``scripts/quality.py`` runs it and draws it (``solvers.bench.quality_sheets``); the tests run its reduced
grid in-process and under other CPU kernels (``tests/solvers/test_kernels.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from ..decision import body_radius, derive_radii, standing_centre
from ..footwork import strike_footwork
from ..head_first import plan_head_first_strike
from ..params import STRIKE_TYPES, StrikeParams, Target, Weapon
from ..quality.report import (
    METRICS,
    MotionSample,
    MotionSeries,
    QualityReport,
    motion_series,
    report_from_series,
    sample_from_strike,
)
from ..request import StrikeRequest
from ..rig import Rig
from ..scene.fighter_rig import fighter_rig
from ..strike import Strike
from .into_target import into_target_summary, into_target_text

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
    # the full grid's worst kinds (issue 16): turns behind into a lunge and a step back
    ("lunge", "behind", "knee", "side_swing"),
    ("lunge", "behind", "hip", "overhead"),
    ("step_back", "behind", "chest", "side_swing"),
    ("step_back", "behind", "knee", "overhead"),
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
    target: Target
    params: StrikeParams


@dataclass
class CaseResult:
    case: Case
    decision: str
    zone: str
    strike: Strike | None = None
    sample: MotionSample | None = None
    series: MotionSeries | None = None
    report: QualityReport | None = None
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


def _band_distance(
    band: str, share: float, rig: Rig, weapon: Weapon, params: StrikeParams, aim_z: float
) -> float | None:
    """A surface distance ``share`` of the way through ``band`` for this blow (radii from the decision),
    or None when the band is (nearly) empty for it."""
    radii = derive_radii(rig, weapon, params, aim_z)
    body = body_radius(rig)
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
    rig = fighter_rig()
    weapon = Weapon()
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
    cases = []
    for band, share, zone, angle, height, kind in combos:
        k = (HEIGHTS[height] - TARGET_HALF_HEIGHT) / (0.5 * TARGET_HALF_HEIGHT)  # formula 3.2: z = h + h·k/2
        params = StrikeParams(strike_type=kind, height_coef=k)
        distance = _band_distance(band, share, rig, weapon, params, HEIGHTS[height])
        if distance is None:
            continue
        a = math.radians(angle)
        along = distance + TARGET_RADIUS
        centre = standing_centre(rig, angle, params)  # behind: from where the pivot turn leaves the body
        position = (centre[0] + along * math.sin(a), centre[1] - along * math.cos(a), 0.0)
        target = Target(position=position, half_height=TARGET_HALF_HEIGHT, radius=TARGET_RADIUS)
        name = f"{band}/{zone}{angle:+.0f}/{height}/{kind}/{distance:.2f}m"
        cases.append(Case(name, band, zone, angle, height, kind, distance, target, params))
    return cases


def solve(rig: Rig, weapon: Weapon, target: Target, params: StrikeParams) -> Strike:
    """The Strike the Bake operator would make."""
    return plan_head_first_strike(StrikeRequest(rig, weapon, target, np.eye(4), params, strike_footwork))


def run_case(case: Case) -> CaseResult:
    rig = fighter_rig()
    weapon = Weapon()
    t0 = time.perf_counter()
    strike = solve(rig, weapon, case.target, case.params)
    result = CaseResult(case, strike.plan.decision, strike.plan.zone, strike=strike, warnings=list(strike.warnings))
    if strike.frame_count:
        result.sample = sample_from_strike(strike)
        result.series = motion_series(result.sample)
        result.report = report_from_series(result.series)
    result.seconds = time.perf_counter() - t0
    return result


def run_grid(cases: list[Case], log: TextIO | None = None) -> list[CaseResult]:
    results = []
    for i, case in enumerate(cases):
        r = run_case(case)
        results.append(r)
        if log is not None:
            verdict = "pass" if r.passed else "FAIL"
            worst = r.report.worst if r.report else None
            extra = f" worst {worst.name} {worst.ratio:.2f}" if worst else ""
            print(f"[{i + 1}/{len(cases)}] {case.name}: {r.decision} {verdict}{extra} ({r.seconds:.2f} s)", file=log)
    return results


# --------------------------------------------------------------------------------------------------
# tables


def summary(results: list[CaseResult]) -> dict[str, Any]:
    """Counts and, per metric, the worst case (largest value/threshold ratio)."""
    worst: dict[str, dict[str, Any]] = {}
    for r in results:
        for m in r.report.metrics if r.report else ():
            if m.name not in worst or m.ratio > worst[m.name]["ratio"]:
                worst[m.name] = {"case": r.case.name, "value": m.value, "threshold": m.threshold, "ratio": m.ratio}
    struck = [r for r in results if r.struck and r.strike is not None]
    speeds, kinds = [r.strike.speed_into_target for r in struck], [r.case.params.strike_type for r in struck]
    return {
        "cases": len(results),
        "passed": sum(r.passed for r in results),
        "struck": sum(r.struck for r in results),
        "failed": [r.case.name for r in results if not r.passed],
        "worst_per_metric": worst,
        "into_target": into_target_summary(speeds, kinds),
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
    thresholds = {m.name: {"threshold": m.threshold, "unit": m.unit, "what": m.description} for m in METRICS}
    return {"summary": summary(results), "thresholds": thresholds, "cases": rows}


def as_markdown(results: list[CaseResult]) -> str:
    names = [m.name for m in METRICS]
    s = summary(results)
    lines = [
        "# Motion-quality grid",
        "",
        f"{s['passed']} of {s['cases']} cases pass ({s['struck']} struck; out-of-reach cases pass when the "
        "decision says so). A value in **bold** fails its threshold.",
        "",
    ]
    if s["into_target"]["blows"]:
        lines += [
            "The head's speed into the target as it first touches it in the blow (`Strike.speed_into_target`, "
            f"not a metric yet), over the struck cases: {into_target_text(s['into_target'])}.",
            "",
        ]
    lines += [
        "## Thresholds and the worst case per metric",
        "",
        "| metric | threshold | unit | what | worst value | ratio | case |",
        "|---|---:|---|---|---:|---:|---|",
    ]
    for m in METRICS:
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
