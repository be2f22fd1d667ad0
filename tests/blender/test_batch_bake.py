"""scripts/bake.py, run as a user runs it (a fresh Blender process each time): batches with bad strikes,
the report, the .blend's NLA layout, split exports, usage errors, and baking on into a saved .blend; outputs
checked before baking, files lost after it, the manifest that publishes a run's files as a set, SIGKILL and
Ctrl-C on the way, values Blender would clamp and frames beyond its last."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("bpy")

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


# --------------------------------------------------------------------------------------------------
# outputs checked before anything is baked


@pytest.mark.parametrize(
    "args, named, problem",
    [
        (["--out", "{tmp}/notes.txt"], "--out {tmp}/notes.txt", "is a file, not a folder"),
        (["--out", "{tmp}/notes.txt/out"], "--out {tmp}/notes.txt/out", "notes.txt is a file, not a folder"),
        (["--out", "/proc/flail-out"], "--out /proc/flail-out", "cannot create a file in /proc"),
        (
            ["--out", "/sys/flail-out"],
            "--out /sys/flail-out",
            "(cannot create a file in|no permission to write in) /sys",
        ),
        (
            ["--out", "{tmp}/out", "--report", "/proc/flail-report.json"],
            "--report /proc/flail-report.json",
            "cannot create a file in /proc",
        ),
        (["--out", "{tmp}/out", "--report", "{tmp}/folder"], "--report {tmp}/folder", "is a folder"),
        (["--out", "{tmp}/out", "--blend", "{tmp}/notes.txt"], "--blend {tmp}/notes.txt", "is not a .blend file"),
        (["--out", "{tmp}/taken"], "--out {tmp}/taken/strikes.blend", "is a folder"),
        (
            ["--out", "{tmp}/out", "--report", "{tmp}/out/strikes.blend"],
            "--report {tmp}/out/strikes.blend",
            "is also where the run writes strikes.blend",
        ),
    ],
    ids=[
        "out-is-a-file",
        "out-under-a-file",
        "out-in-proc",
        "out-in-sys",
        "report-in-proc",
        "report-is-a-folder",
        "blend-is-text",
        "output-taken-by-a-folder",
        "report-over-the-blend",
    ],
)
def test_outputs_that_cannot_be_written_exit_2_before_baking(tmp_path, args, named, problem):
    (tmp_path / "notes.txt").write_text("not a .blend\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "taken" / "strikes.blend").mkdir(parents=True)
    (tmp_path / "home").mkdir()
    before = all_files(tmp_path)
    args = [a.format(tmp=tmp_path) for a in args]
    proc = run_script("bake.py", ["--target", *QUICK_TARGET, *args], tmp_path / "home", timeout=120)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    line = one_error_line(proc)
    assert line.startswith(f"bake.py: error: {named.format(tmp=tmp_path)}"), line
    assert re.search(problem, line), line
    assert "bake: [" not in proc.stdout  # nothing was baked
    assert all_files(tmp_path) == before  # nothing made, no probe file left


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in any folder: /proc and /sys stand in above")
def test_a_folder_without_write_permission_exits_2(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    proc = run_script("bake.py", ["--target", *QUICK_TARGET, "--out", str(locked / "out")], tmp_path / "home")
    assert proc.returncode == 2
    assert f"no permission to write in {locked}" in one_error_line(proc)
    assert not (locked / "out").exists()


# --------------------------------------------------------------------------------------------------
# nothing clamped in silence, no frame beyond Blender's last

OUT_OF_RANGE_BATCH = """
[[strike]]
name = "infinite_chain"
fighter = "new"
[strike.parameters]
chain_length = inf

[[strike]]
name = "hundred_links"
fighter = "new"
[strike.parameters]
link_count = 100

[[strike]]
name = "half_a_link"
fighter = "new"
[strike.parameters]
link_count = 8.5

[[strike]]
name = "huge_swing"
[strike.parameters]
swing_angle = 1e40

[[strike]]
name = "infinite_share"
[strike.parameters]
twist_shares = [0.6, 0.4, 0.3, inf]

[[strike]]
name = "far_away"
target = [1e39, -1.5, 0.0]
"""
OUT_OF_RANGE = {
    "infinite_chain": "chain_length must be finite; allowed range: 0.05 to 3.0 m; got inf",
    "hundred_links": "link_count = 100 is out of range; allowed range: 2 to 64",
    "half_a_link": "link_count must be a whole number; allowed range: 2 to 64",
    "huge_swing": "swing_angle = 1e+40 is out of range; allowed range: -75.0 to 75.0 deg",
    "infinite_share": "twist_shares[3] must be finite; allowed range: 0.0 to 1.0",
    "far_away": "target must be three numbers [x, y, z] from -10000 to 10000 m",
}


def test_values_blender_would_clamp_are_refused_by_name_and_range(tmp_path):
    """Blender's add-fighter operator clamps chain_length = inf to 3 m and link_count = 100 to 64, the
    strike settings clamp to ±3.4e38: each such strike is refused with the parameter and its range."""
    batch = tmp_path / "range.toml"
    batch.write_text(OUT_OF_RANGE_BATCH)
    out = tmp_path / "out"
    proc = run_script("bake.py", ["--batch", str(batch), "--out", str(out)], tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and proc.stderr.strip() == "", proc.stderr[-3000:]
    report = {e["name"]: e for e in json.loads((out / "strikes_report.json").read_text())}
    assert list(report) == list(OUT_OF_RANGE)
    for name, words in OUT_OF_RANGE.items():
        assert set(report[name]) == {"name", "error"} and words in report[name]["error"], report[name]
    assert all_files(out) == {"strikes_report.json", MANIFEST}  # nothing baked, so no .blend
    assert listed_files(checked_manifest(out)) == {"strikes_report.json"}


MAKE_LATE_BLEND = """
import json, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.frame_end = 1048574
scene.frame_start = int(sys.argv[2])
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
print("RESULT:" + json.dumps({"frame_start": scene.frame_start}))
"""


def test_strikes_past_blenders_last_frame_are_refused(tmp_path):
    """A scene that starts 50 frames before Blender's last (1048574): the first strike fits, the next
    one (gap 0) would run past it and is refused, not collapsed onto the last frame."""
    blend = tmp_path / "late.blend"
    start = MAXFRAME - 50
    assert run_probe(MAKE_LATE_BLEND, [str(blend), str(start)], tmp_path / "probe") == {"frame_start": start}
    out = tmp_path / "out"
    proc = run_script(
        "bake.py",
        ["--blend", str(blend), "--target", *QUICK_TARGET, "--target", *QUICK_TARGET, "--gap", "0", "--out", str(out)],
        tmp_path / "home",
    )
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    first, second = json.loads((out / "strikes_report.json").read_text())
    assert "error" not in first and first["frames"][0] == start and first["frames"][1] <= MAXFRAME
    assert set(second) == {"name", "error"}, second
    assert f"from frame {first['frames'][1] + 1} to " in second["error"], second
    assert f"beyond Blender's last frame {MAXFRAME}" in second["error"], second


# --------------------------------------------------------------------------------------------------
# a file that cannot be written after the baking: the others still are, and the loss is said

FAULTY_RUN = """
import errno, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import bake

fault = sys.argv[2]
if fault == "fbx-disk-full":  # the FBX fills the disk, and its temporary file cannot be removed either
    real_export, real_unlink = bake.export_scene_file, Path.unlink

    def export_scene_file(fmt, temp, export):
        if fmt != "fbx":
            return real_export(fmt, temp, export)
        temp.write_bytes(b"half an FBX")
        raise OSError(errno.ENOSPC, "No space left on device")

    def unlink(self, missing_ok=False):
        if ".part-" in self.name and self.suffix == ".fbx":
            raise OSError(errno.EROFS, "Read-only file system")
        return real_unlink(self, missing_ok)

    bake.export_scene_file, Path.unlink = export_scene_file, unlink
elif fault == "blend-disk-full":  # Blender's own save fails

    def save_blend_copy(temp):
        raise RuntimeError("Error: Cannot write file: No space left on device\\n")

    bake.save_blend_copy = save_blend_copy
elif fault == "gltf-raises":  # the glTF exporter itself fails, with a Python traceback
    import importlib

    real_export = bake.export_scene_file

    def save(context, settings):
        raise ValueError("the glTF exporter broke")

    def export_scene_file(fmt, temp, export):  # break the exporter as loaded by now, then export
        for module in ("io_scene_gltf2.blender.exp.export", "io_scene_gltf2.blender.exp.gltf2_blender_export"):
            try:
                importlib.import_module(module).save = save  # the module Blender 5.0 or 4.2 saves with
            except ImportError:
                pass
        return real_export(fmt, temp, export)

    bake.export_scene_file = export_scene_file
elif fault == "undo-fails":  # a bug in taking a failed strike back

    def remove_target(target):
        raise AttributeError("'NoneType' object has no attribute 'children'")

    bake.remove_target = remove_target
elif fault == "record-fails":  # naming and stacking the first strike fails, after it was keyed
    real_record = bake.Baker._record
    calls = []

    def _record(self, *args):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("the NLA is on fire")
        return real_record(self, *args)

    bake.Baker._record = _record
bake.exit_with(bake.main(sys.argv[3:]))
"""


def run_faulty(fault: str, args: list[str], home: Path) -> subprocess.CompletedProcess:
    """scripts/bake.py with ``fault`` injected where a full disk or a read-only mount would strike."""
    home.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(home))
    return subprocess.run(
        [sys.executable, "-c", FAULTY_RUN, str(SCRIPTS), fault, *args],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
        cwd=str(home),
    )


def test_a_full_disk_at_the_fbx_loses_that_file_only(tmp_path):
    """The FBX's write fails (no space), and removing its temporary file fails too (read-only): the
    cause is what is said, the .blend, glb, report and manifest are still written, exit 1."""
    out = tmp_path / "out"
    args = ["--target", *QUICK_TARGET, "--out", str(out), "--export", "glb,fbx"]
    proc = run_faulty("fbx-disk-full", args, tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    line = one_error_line(proc)
    assert line.startswith(f"bake.py: lost: {out / 'strikes.fbx'}: No space left on device; "), line
    assert "could not be removed (Read-only file system)" in line, line
    written = {"strikes.blend", "strikes.glb", "strikes_report.json"}
    (left,) = part_files(out)  # the temporary file that could not be removed, and is named
    assert left.endswith(".fbx") and left in line
    assert all_files(out) == written | {MANIFEST, left}
    manifest = checked_manifest(out)
    assert listed_files(manifest) == written
    assert [lost["path"] for lost in manifest["lost"]] == [str(out / "strikes.fbx")]


def test_an_exporter_that_raises_loses_its_file_only(tmp_path):
    """The glTF exporter raises (Blender prints its traceback and raises a RuntimeError): stderr has the
    one line that names the lost file and why, the traceback goes to the log on stdout, the FBX and
    everything else is written."""
    out = tmp_path / "out"
    args = ["--target", *QUICK_TARGET, "--out", str(out), "--export", "glb,fbx"]
    proc = run_faulty("gltf-raises", args, tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    lost = f"bake.py: lost: {out / 'strikes.glb'}: ValueError: the glTF exporter broke"
    assert proc.stderr.strip().splitlines() == [lost]
    assert "Traceback" in proc.stdout  # Blender's own print of it, kept in the log
    written = {"strikes.blend", "strikes.fbx", "strikes_report.json"}
    assert all_files(out) == written | {MANIFEST}
    assert listed_files(checked_manifest(out)) == written


def test_a_blend_that_cannot_be_saved_still_leaves_the_report(tmp_path):
    out = tmp_path / "out"
    args = ["--target", *QUICK_TARGET, "--out", str(out), "--export", "glb"]
    proc = run_faulty("blend-disk-full", args, tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert proc.stderr.strip().splitlines() == [
        f"bake.py: lost: {out / 'strikes.blend'}: Cannot write file: No space left on device",
        f"bake.py: lost: {out / 'strikes.glb'}: not exported: strikes.blend was not written",
    ]
    assert all_files(out) == {"strikes_report.json", MANIFEST}
    manifest = checked_manifest(out)
    assert listed_files(manifest) == {"strikes_report.json"} and len(manifest["lost"]) == 2
    (entry,) = json.loads((out / "strikes_report.json").read_text())
    assert "error" not in entry  # the strike itself was baked


def test_a_strike_whose_undo_fails_is_reported_and_the_others_are_kept(tmp_path):
    """Taking back a failed strike raises (an AttributeError, a bug): the strike's own error is still
    what the report says, with the failed undo beside it, and the next strike is baked and saved."""
    out = tmp_path / "out"
    args = ["--target", "0", "-40", "0", "--target", *QUICK_TARGET, "--out", str(out)]
    proc = run_faulty("undo-fails", args, tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and proc.stderr.strip() == "", proc.stderr[-3000:]
    unreachable, good = json.loads((out / "strikes_report.json").read_text())
    assert "reach" in unreachable["error"], unreachable
    assert "taking it back failed too (AttributeError: " in unreachable["error"], unreachable
    assert "error" not in good
    assert listed_files(checked_manifest(out)) == {"strikes.blend", "strikes_report.json"}


def test_a_strike_that_fails_after_its_keys_leaves_no_action_behind(tmp_path):
    """Recording the first strike (names, NLA track) fails after it was keyed: it is reported as failed,
    and the saved .blend holds the second strike's action only, not a half-recorded first."""
    out = tmp_path / "out"
    args = ["--target", *QUICK_TARGET, "--target", "0.4", "-1.8", "0", "--out", str(out)]
    proc = run_faulty("record-fails", args, tmp_path / "home")
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    failed, good = json.loads((out / "strikes_report.json").read_text())
    assert "the NLA is on fire" in failed["error"] and "error" not in good
    check = "import bpy, json; print(json.dumps(sorted(a.name for a in bpy.data.actions if 'flail_decision' in a)))"
    listing = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import bpy; bpy.ops.wm.open_mainfile(filepath={str(out / 'strikes.blend')!r}); {check}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert json.loads(listing.stdout.strip().splitlines()[-1]) == [good["action"]], listing.stdout[-2000:]


# --------------------------------------------------------------------------------------------------
# runs killed or interrupted on the way never leave a mixed set that looks complete

# The run that replaces the previous set: two strikes where it is stopped between them, else one (shorter).
NEW_BATCHES = {
    "two": """
gap_frames = 4

[[strike]]
name = "new_far"
target = [0.0, -2.0, 0.0]

[[strike]]
name = "new_right"
target = [0.4, -1.8, 0.0]
""",
    "one": """
[[strike]]
name = "new_far"
target = [0.0, -2.0, 0.0]
""",
}


def gone_pid() -> int:
    """The id of a process that has ended."""
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


@pytest.fixture(scope="module")
def previous_set(tmp_path_factory):
    """A complete earlier run (one strike, glb and fbx) in an output folder that also holds temporary
    files of runs killed on the way (their process gone) and one of a running process (this one)."""
    work = tmp_path_factory.mktemp("previous")
    out = work / "out"
    out.mkdir()
    gone = gone_pid()
    stale = [f".strikes.part-{gone}.glb", f".strikes.part-{gone}.blend@", f".strikes_report.part-{gone}.json"]
    running = f".strikes.part-{os.getpid()}.fbx"
    for name in [*stale, running]:
        (out / name).write_bytes(b"half a file")
    args = ["--target", *QUICK_TARGET, "--out", str(out), "--export", "glb,fbx"]
    proc = run_script("bake.py", args, work / "home")
    listing = all_files(out)
    (out / running).unlink()
    for size, text in NEW_BATCHES.items():
        (work / f"new_{size}.toml").write_text(text)
    return {"proc": proc, "out": out, "work": work, "listing": listing, "stale": stale, "running": running}


def test_temporary_files_of_runs_that_are_gone_are_removed(previous_set):
    proc, out = previous_set["proc"], previous_set["out"]
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    complete = {"strikes.blend", "strikes.glb", "strikes.fbx", "strikes_report.json"}
    assert previous_set["listing"] == complete | {MANIFEST, previous_set["running"]}
    for name in previous_set["stale"]:
        assert f"bake: removed stale temporary file {out / name}" in proc.stdout
    assert listed_files(checked_manifest(out)) == complete


def copy_of_previous(previous_set, folder: Path) -> Path:
    out = folder / "out"
    shutil.copytree(previous_set["out"], out)
    return out


def run_until(args: list[str], home: Path, trigger: str, signum: int) -> tuple[int, str, str, int]:
    """Run scripts/bake.py, send ``signum`` once a stdout line matches ``trigger``; (exit status,
    stdout, stderr, process id)."""
    home.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(home))
    with open(home / "stderr.txt", "w+") as stderr:
        child = subprocess.Popen(
            [sys.executable, str(SCRIPTS / "bake.py"), *args],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            env=env,
            cwd=str(home),
        )
        seen, sent = [], False
        for line in child.stdout:
            seen.append(line)
            if re.search(trigger, line):
                child.send_signal(signum)
                sent = True
                break
        rest, _ = child.communicate(timeout=240)
        stderr.seek(0)
        assert sent, f"never saw {trigger!r}:\n{''.join(seen)[-3000:]}"
        return child.returncode, "".join(seen) + rest, stderr.read(), child.pid


@pytest.mark.parametrize(
    "size, trigger",
    [
        ("two", r"^bake: \[1/2\] new_far"),
        ("one", r"^bake: wrote .*strikes\.blend$"),
        ("one", r"^bake: exporting .*strikes\.fbx$"),
        ("one", r"^bake: wrote .*strikes_report\.json$"),
    ],
    ids=["during-the-second-strike", "after-the-blend", "during-the-fbx-export", "after-the-report"],
)
def test_a_killed_run_leaves_no_mixed_set_that_looks_complete(previous_set, tmp_path, size, trigger):
    """SIGKILL on the way: a manifest left in the folder lists files that are all there as listed; until
    the first file is replaced it is the previous run's, untouched."""
    out = copy_of_previous(previous_set, tmp_path)
    previous_manifest = (out / MANIFEST).read_bytes()
    args = ["--batch", str(previous_set["work"] / f"new_{size}.toml"), "--out", str(out), "--export", "glb,fbx"]
    status, stdout, _stderr, pid = run_until(args, tmp_path / "home", trigger, signal.SIGKILL)
    assert status == -signal.SIGKILL
    manifest = checked_manifest(out)  # whatever is left, a manifest never describes a mixed set
    if not re.search(r"^bake: wrote ", stdout, re.M):
        assert (out / MANIFEST).read_bytes() == previous_manifest
    elif manifest is not None:  # killed after the new manifest was written: the new set, complete
        assert "new_far" in (out / "strikes_report.json").read_text()
    assert all(f".part-{pid}" in name for name in part_files(out))  # the next run's to remove


@pytest.mark.parametrize(
    "size, trigger",
    [("two", r"^bake: \[1/2\] new_far"), ("one", r"^bake: exporting .*strikes\.glb$")],
    ids=["while-baking", "inside-the-gltf-exporter"],
)
def test_ctrl_c_stops_the_run_with_exit_130(previous_set, tmp_path, size, trigger):
    """SIGINT stops the run, inside the glTF exporter too (which swallows KeyboardInterrupt): exit 130,
    one line, no temporary file; before any file is replaced the previous set is as it was, after it
    there is no manifest, and a file being exported when it came is not moved into place."""
    out = copy_of_previous(previous_set, tmp_path)
    previous_manifest = (out / MANIFEST).read_bytes()
    previous_glb = sha256(out / "strikes.glb")
    args = ["--batch", str(previous_set["work"] / f"new_{size}.toml"), "--out", str(out), "--export", "glb,fbx"]
    status, stdout, stderr, _pid = run_until(args, tmp_path / "home", trigger, signal.SIGINT)
    assert status == 130, stdout[-2000:] + stderr[-2000:]
    assert "Traceback" not in stderr and "Traceback" not in stdout, stderr[-3000:]
    (line,) = stderr.strip().splitlines()
    assert line.startswith("bake.py: interrupted (Ctrl-C): "), line
    assert part_files(out) == set()
    if not re.search(r"^bake: wrote ", stdout, re.M):
        assert "the previous set" in line and (out / MANIFEST).read_bytes() == previous_manifest
        checked_manifest(out)
    else:
        assert "not a complete set" in line and not (out / MANIFEST).exists()
    if "strikes.glb" not in re.findall(r"^bake: wrote .*/(\S+)$", stdout, re.M):
        assert sha256(out / "strikes.glb") == previous_glb
