"""scripts/bake.py, run as a user runs it (a fresh Blender process each time): batches with bad strikes,
the report, the .blend's NLA layout, split exports, usage errors, and baking on into a saved .blend.
What goes wrong on the way (outputs, clamps, lost files, SIGKILL, Ctrl-C) is in test_batch_failures.py."""

from __future__ import annotations

import hashlib
import json
import os
import re
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.slow  # every test here runs scripts/bake.py or a probe in a new Blender

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
MARK = "RESULT:"
REPORT_FIELDS = {
    "name": str,
    "decision": str,
    "zone": str,
    "impact_frame": int,
    "frames": list,
    "frame_count": int,
}
OPTIONAL_NUMBERS = ("miss_m", "head_speed_mps", "chain_stretch_max")
MANIFEST = "strikes_manifest.json"
MAXFRAME = 1048574
# Targets the aim settles on quickly (a few seconds a strike on this machine), to keep the runs short.
QUICK_TARGET = ["0", "-2.0", "0"]


def run_script(script: str, args: list[str], home: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    """Run scripts/<script> in a new Blender (the bpy module) with its own user folder."""
    home.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(home))
    return subprocess.run(
        [sys.executable, str(SCRIPTS / script), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=str(home),
    )


def run_probe(code: str, args: list[str], home: Path, timeout: float = 180) -> dict:
    """Run a Blender scenario in a new process; it prints its findings as JSON on a line starting MARK."""
    home.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(home))
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=str(ROOT),
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith(MARK)]
    assert lines, f"no result (exit {proc.returncode})\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(lines[-1][len(MARK) :])


def all_files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def part_files(folder: Path) -> set[str]:
    return {name for name in all_files(folder) if ".part-" in name}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def checked_manifest(folder: Path, name: str = MANIFEST) -> dict | None:
    """The run's manifest, after checking that every file it lists is there as listed (size and
    SHA-256); None when there is none."""
    path = folder / name
    if not path.exists():
        return None
    manifest = json.loads(path.read_text())
    for entry in manifest["files"]:
        listed = folder / entry["path"]
        assert listed.is_file(), (entry, sorted(all_files(folder)))
        assert listed.stat().st_size == entry["bytes"] and sha256(listed) == entry["sha256"], entry
    return manifest


def listed_files(manifest: dict) -> set[str]:
    return {entry["path"] for entry in manifest["files"]}


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The one line a failed run says on stderr (and no traceback anywhere)."""
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-3000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


BATCH = """
gap_frames = 6

[defaults]
strike_type = "side_swing"

[[strike]]
name = "good_front"

[[strike]]
name = "bad_parameter"
[strike.parameters]
swing_angle = 500.0

[[strike]]
name = "unreachable"
target = [0.0, -40.0, 0.0]

[[strike]]
name = "missing_bone"
[strike.parameters]
bone_map = "RIGIFY"

[[strike]]
name = "typo"
[strike.parameters]
swing_angel = 20.0

[[strike]]
name = "../side right"
target = [-0.5, -1.4, 0.0]
target_radius = 0.25

[[strike]]
name = "good_overhead"
strike_type = "overhead"
target = [0.2, -1.6, 0.0]

[[strike]]
name = "new_fighter"
fighter = "new"
origin = [4.0, 0.0, 0.0]
target = [4.0, -1.6, 0.0]
[strike.parameters]
link_count = 8

[[strike]]
name = "new_fighter_unreachable"
fighter = "new"
origin = [-4.0, 0.0, 0.0]
target = [-4.0, -40.0, 0.0]
"""
GOOD = ["good_front", "_side_right", "good_overhead", "new_fighter"]
BAD = {
    "bad_parameter": "swing_angle",
    "unreachable": "reach",
    "missing_bone": "cannot find",
    "typo": "unknown parameter",
    "new_fighter_unreachable": "reach",
}

INSPECT_BLEND = """
import json, sys
sys.path.insert(0, sys.argv[2])
import _bootstrap, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
package = _bootstrap.register_addon()
def tracks(obj):
    ad = obj.animation_data
    if ad is None:
        return []
    return [{"name": t.name, "mute": t.mute,
             "strips": [[s.name, s.action.name if s.action else None, s.frame_start, s.frame_end, s.extrapolation]
                        for s in t.strips]} for t in ad.nla_tracks]
result = {"armatures": {}, "objects": sorted(o.name for o in bpy.data.objects),
          "markers": sorted(m.name for m in bpy.context.scene.timeline_markers),
          "frame_range": [bpy.context.scene.frame_start, bpy.context.scene.frame_end]}
for arm in (o for o in bpy.data.objects if o.type == "ARMATURE"):
    flail = [o for o in bpy.data.objects
             if o.get("flail_owner") == arm.name and o.get("flail_role") in ("link", "head")]
    result["armatures"][arm.name] = {
        "tracks": tracks(arm),
        "active_action": arm.animation_data.action.name if arm.animation_data and arm.animation_data.action else None,
        "links": sum(1 for o in flail if o["flail_role"] == "link"),
        "flail_tracks": {o.name: [t["name"] for t in tracks(o)] for o in flail},
        "swing_angle_set": arm.flail_strike.use_swing_angle,
    }
result["actions"] = {a.name: {k: a[k] for k in ("flail_decision", "flail_strike", "flail_target") if k in a}
                     for a in bpy.data.actions}
print("RESULT:" + json.dumps(result))
package.unregister()
"""


def read_glb(path: Path) -> dict:
    """The JSON chunk of a binary glTF file."""
    data = path.read_bytes()
    magic, _version, _length = struct.unpack_from("<4sII", data, 0)
    chunk_length, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert magic == b"glTF" and chunk_type == b"JSON", path
    return json.loads(data[20 : 20 + chunk_length])


def glb_animations(path: Path) -> list[str]:
    return [a["name"] for a in read_glb(path).get("animations", [])]


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("batch")
    batch = work / "strikes.toml"
    batch.write_text(BATCH)
    out = work / "out"
    proc = run_script(
        "bake.py", ["--batch", str(batch), "--out", str(out), "--export", "glb", "--split"], work / "home"
    )
    report = json.loads((out / "strikes_report.json").read_text()) if (out / "strikes_report.json").exists() else None
    return {"proc": proc, "out": out, "work": work, "report": report}


def test_a_bad_strike_is_reported_and_the_others_are_baked(batch_run):
    proc, report = batch_run["proc"], batch_run["report"]
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert report is not None
    assert [e["name"] for e in report] == [
        "good_front",
        "bad_parameter",
        "unreachable",
        "missing_bone",
        "typo",
        "_side_right",
        "good_overhead",
        "new_fighter",
        "new_fighter_unreachable",
    ]
    by_name = {e["name"]: e for e in report}
    for name, words in BAD.items():
        assert set(by_name[name]) == {"name", "error"}, by_name[name]
        assert words in by_name[name]["error"], by_name[name]
    for name in GOOD:
        entry = by_name[name]
        assert "error" not in entry, entry
        for key, kind in REPORT_FIELDS.items():
            assert isinstance(entry[key], kind), (name, key, entry[key])
        for key in OPTIONAL_NUMBERS:
            assert key in entry and (entry[key] is None or isinstance(entry[key], float)), (name, key)
        first, last = entry["frames"]
        assert last - first + 1 == entry["frame_count"] > 10
        assert first <= entry["impact_frame"] <= last
        assert entry["decision"] in {"in_place", "lunge", "step_back"}
    assert by_name["_side_right"]["given_name"] == "../side right"
    assert by_name["good_overhead"]["strike_type"] == "overhead"
    # one after another on the timeline, gap_frames apart
    ranges = [by_name[n]["frames"] for n in GOOD]
    for (_, end), (start, _) in zip(ranges, ranges[1:], strict=False):
        assert start == end + 1 + 6
    progress = [line for line in proc.stdout.splitlines() if re.match(r"bake: \[\d+/9\] ", line)]
    assert len(progress) == 9 and sum("FAILED" in line for line in progress) == len(BAD)


def test_only_whole_files_for_the_good_strikes(batch_run):
    out, work = batch_run["out"], batch_run["work"]
    expected = {"strikes.blend", "strikes_report.json", *(f"{name}.glb" for name in GOOD)}
    assert all_files(out) == expected | {MANIFEST}  # no temporary, partial or bad-strike files, no escape
    assert {p.name for p in work.iterdir()} == {"strikes.toml", "out", "home"}
    for name in GOOD:
        assert glb_animations(out / f"{name}.glb") == [name]
    manifest = checked_manifest(out)
    assert listed_files(manifest) == expected and manifest["lost"] == []
    assert manifest["strikes"] == 9 and manifest["strikes_failed"] == len(BAD)


def test_the_blend_holds_one_nla_track_per_strike(batch_run, tmp_path):
    found = run_probe(INSPECT_BLEND, [str(batch_run["out"] / "strikes.blend"), str(SCRIPTS)], tmp_path / "home")
    report = {e["name"]: e for e in batch_run["report"]}
    shared = found["armatures"]["Fighter_Armature"]
    assert [t["name"] for t in shared["tracks"]] == ["good_front", "_side_right", "good_overhead"]
    assert shared["active_action"] is None
    for track in shared["tracks"]:
        (strip,) = track["strips"]
        name, action, start, end, extrapolation = strip
        assert name == action == track["name"] and not track["mute"]
        assert extrapolation == "NOTHING"  # a stacked strike never covers another one's frames
        assert [start, end] == report[track["name"]]["frames"]
        assert found["actions"][action]["flail_strike"] == track["name"]
    assert shared["swing_angle_set"] is False  # the fighter's own settings are back after the batch
    assert found["actions"]["_side_right"]["flail_target"] == "_side_right_Target"
    # the new fighter was built to its size; the failed one left nothing behind
    new = [a for name, a in found["armatures"].items() if name != "Fighter_Armature"]
    assert len(new) == 1 and new[0]["links"] == 8
    assert [t["name"] for t in new[0]["tracks"]] == ["new_fighter"]
    assert not any(o.startswith(("unreachable", "new_fighter_unreachable", "Fighter.002")) for o in found["objects"])
    assert sorted(found["markers"]) == sorted(f"{n} impact" for n in GOOD)
    assert found["frame_range"] == [report["good_front"]["frames"][0], report["new_fighter"]["frames"][1]]
    # the flail's own keys, once the solver's chain is there: on tracks named after the same strikes
    for arm, data in found["armatures"].items():
        keyed = [e["name"] for e in report.values() if e.get("fighter") == arm and e.get("flail_keyed")]
        for names in data["flail_tracks"].values():
            assert names == keyed


@pytest.mark.parametrize(
    "args, words",
    [
        ([], "--target"),
        (["--target", "0", "-1.5", "0", "--export", "obj"], "--export"),
        (["--target", "0", "-1.5"], "expected 3"),
        (["--batch", "{tmp}/missing.toml"], "not found"),
        (["--batch", "{tmp}/broken.toml"], "cannot read"),
        (["--batch", "{tmp}/twice.toml"], "two strikes"),
        (["--target", "0", "-1.5", "0", "--split"], "--split needs --export"),
        (["--target", "inf", "-1.5", "0"], "--target must be three numbers"),
    ],
    ids=[
        "no-strikes",
        "bad-format",
        "short-target",
        "missing-batch",
        "broken-toml",
        "duplicate-names",
        "split-alone",
        "infinite-target",
    ],
)
def test_bad_usage_exits_2_with_one_line(tmp_path, args, words):
    (tmp_path / "broken.toml").write_text("[[strike]\nname = 1\n")
    (tmp_path / "twice.toml").write_text('[[strike]]\nname = "a b"\n[[strike]]\nname = "a_b"\n')
    out = tmp_path / "out"
    args = [a.format(tmp=tmp_path) for a in args]
    proc = run_script("bake.py", [*args, "--out", str(out)], tmp_path / "home", timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bake.py: error:") and words in lines[0], proc.stderr
    assert not out.exists()


def test_targets_then_more_strikes_into_the_saved_blend(tmp_path):
    first = tmp_path / "first"
    proc = run_script(
        "bake.py", ["--target", "0", "-1.5", "0", "--target", "0.3", "-1.5", "0", "--out", str(first)], tmp_path / "h1"
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads((first / "strikes_report.json").read_text())
    assert [e["name"] for e in report] == ["strike_01", "strike_02"]
    second = tmp_path / "second"
    proc = run_script(
        "bake.py",
        ["--blend", str(first / "strikes.blend"), "--target", "0", "-1.4", "0", "--strike-type", "overhead"]
        + ["--out", str(second), "--name", "more", "--report", str(tmp_path / "more.json")],
        tmp_path / "h2",
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (more,) = json.loads((tmp_path / "more.json").read_text())
    assert more["name"] == "strike_03" and more["strike_type"] == "overhead"
    assert more["frames"][0] > report[-1]["frames"][1]  # after the strikes already in the file
    assert all_files(second) == {"more.blend", "more_manifest.json"}
    manifest = checked_manifest(second, "more_manifest.json")
    assert listed_files(manifest) == {"more.blend", "../more.json"}  # the report, wherever it went
    found = run_probe(INSPECT_BLEND, [str(second / "more.blend"), str(SCRIPTS)], tmp_path / "h3")
    tracks = found["armatures"]["Fighter_Armature"]["tracks"]
    assert [t["name"] for t in tracks] == ["strike_01", "strike_02", "strike_03"]


NAN_BATCH = """
[[strike]]
name = "good_first"

[[strike]]
name = "nan_head"
fighter = "new"
origin = [3.0, 0.0, 0.0]
target = [3.0, -1.6, 0.0]
[strike.parameters]
head_mass = nan
"""


def test_a_new_fighter_the_operator_refuses_fails_its_strike_only(tmp_path):
    """The add-fighter operator refuses head_mass = nan (a RuntimeError from bpy.ops): that strike is
    reported and skipped, the good one before it is still saved, with its report."""
    batch = tmp_path / "nan.toml"
    batch.write_text(NAN_BATCH)
    out = tmp_path / "out"
    proc = run_script("bake.py", ["--batch", str(batch), "--out", str(out)], tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-3000:]
    report = json.loads((out / "strikes_report.json").read_text())
    assert [e["name"] for e in report] == ["good_first", "nan_head"]
    good, bad = report
    assert "error" not in good and good["decision"] in {"in_place", "lunge", "step_back"}
    assert set(bad) == {"name", "error"} and "head_mass" in bad["error"] and "finite" in bad["error"], bad
    assert not bad["error"].startswith("Error:"), bad
    assert all_files(out) == {"strikes.blend", "strikes_report.json", MANIFEST}
    found = run_probe(INSPECT_BLEND, [str(out / "strikes.blend"), str(SCRIPTS)], tmp_path / "probe")
    assert list(found["armatures"]) == ["Fighter_Armature"]  # the refused fighter left nothing behind
    (track,) = found["armatures"]["Fighter_Armature"]["tracks"]
    assert track["name"] == "good_first" and track["strips"][0][1] == "good_first"
    assert found["actions"]["good_first"]["flail_strike"] == "good_first"
    assert found["markers"] == ["good_first impact"]
