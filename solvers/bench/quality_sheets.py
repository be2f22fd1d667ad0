"""The motion-quality grid drawn: a contact sheet (top and side view of every case) and a sheet of speed
and joint-angle profiles, with the grid's tables, for ``scripts/quality.py``. Drawn with matplotlib's
object API (no pyplot, no backend to choose), each file written whole."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from .quality_grid import CaseResult, as_json, as_markdown


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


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


def _draw_panel(ax_top: Axes, ax_side: Axes, result: CaseResult) -> None:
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
    circle = Circle(_top(target_xy), c.target.radius, color="0.6", fill=False, lw=1)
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
    ax_side.add_patch(Rectangle((t_along - r, 0.0), 2 * r, 2 * h, color="0.6", fill=False, lw=1))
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


def _save(fig: Figure, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=110)
    os.replace(tmp, path)


def _case_axes(count: int, width: float, height: float) -> tuple[Figure, list[tuple[Axes, Axes]]]:
    """A sheet of ``count`` cases, two axes side by side for each (``width`` x ``height`` inches an axis),
    the spare cells blank: both sheets lay their cases out so."""
    rows, cols = _sheet_shape(max(count, 1), 2)
    fig = Figure(figsize=(width * cols, height * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    pairs = []
    for i in range(count):
        r, c = divmod(i, cols // 2)
        pairs.append((axes[r, 2 * c], axes[r, 2 * c + 1]))
        for ax in pairs[-1]:
            ax.axis("on")
    return fig, pairs


def contact_sheet(results: list[CaseResult], path: Path) -> Path:
    """One PNG: per case a top view (forward up) and a side view (toward the target, right)."""
    fig, pairs = _case_axes(len(results), 1.5, 1.75)
    for (ax_top, ax_side), result in zip(pairs, results, strict=True):
        _draw_panel(ax_top, ax_side, result)
    fig.suptitle(
        "Per case: top view (forward up) | side view (target right). Blue hand, red flail head (solid: the blow),\n"
        "orange chain and black body at impact (arm orange), grey body at strike start and follow-through end,\n"
        "x the aimed point, grey the target; red frame: a threshold fails (title: the worst metric, value/threshold)",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0, 1, 1.0 - 0.45 / fig.get_figheight()), pad=0.3, h_pad=0.6, w_pad=0.2)
    _save(fig, path)
    return path


def profile_sheet(results: list[CaseResult], path: Path) -> Path:
    """One PNG: per struck case the hand/head speed and the main joint angles against time from the impact."""
    struck = [r for r in results if r.struck]
    fig, pairs = _case_axes(len(struck), 1.9, 1.5)
    for i, ((ax_v, ax_a), result) in enumerate(zip(pairs, struck, strict=True)):
        ms = result.series
        t = ms.time
        side = 0 if result.sample.strike_side == "l" else 1
        for ax in (ax_v, ax_a):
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
    return path


def write_outputs(results: list[CaseResult], out: Path) -> dict[str, Path]:
    """The tables (JSON, Markdown) and the two sheets in ``out``, each written whole."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "quality.json", "markdown": out / "quality.md"}
    _atomic_write(paths["json"], json.dumps(as_json(results), indent=1, default=float).encode())
    _atomic_write(paths["markdown"], as_markdown(results).encode())
    paths["contact_sheet"] = contact_sheet(results, out / "contact_sheet.png")
    paths["profiles"] = profile_sheet(results, out / "profiles.png")
    return paths
