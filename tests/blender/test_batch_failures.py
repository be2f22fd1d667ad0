"""scripts/bake.py when things go wrong, run as a user runs it (a fresh Blender process each time): outputs
checked before baking, values Blender would clamp and frames beyond its last, files lost after baking, and
runs killed (SIGKILL) or interrupted (Ctrl-C) on the way, which never leave a mixed set that looks complete.

Split from test_batch_bake.py, whose helpers it shares, so that the two run on both test workers at once."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.slow  # every test here runs scripts/bake.py or a probe in a new Blender

from tests.blender.test_batch_bake import (  # noqa: E402
    MANIFEST,
    MAXFRAME,
    QUICK_TARGET,
    SCRIPTS,
    all_files,
    checked_manifest,
    listed_files,
    one_error_line,
    part_files,
    run_probe,
    run_script,
    sha256,
)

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
    """A scene that starts 150 frames before Blender's last (1048574): the first strike fits, the next
    one (gap 0) would run past it and is refused, not collapsed onto the last frame."""
    blend = tmp_path / "late.blend"
    start = MAXFRAME - 150  # one strike (up to 112 frames with its steps) fits, two do not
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
    # refused by its solved length (a lunge's steps lengthen it past the thesis's, which the batch checks first)
    assert f"= {first['frames'][1] + 1} is out of range" in second["error"], second
    assert "must fit on Blender's timeline" in second["error"], second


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

    bake.batch_bake.remove_target = remove_target  # the add-on's batch bake, as the script runs it
elif fault == "record-fails":  # naming and stacking the first strike fails, after it was keyed
    real_record = bake.batch_bake.Baker._record
    calls = []

    def _record(self, *args):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("the NLA is on fire")
        return real_record(self, *args)

    bake.batch_bake.Baker._record = _record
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
