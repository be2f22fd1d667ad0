"""Exports for game engines: the .glb passes the Khronos glTF validator and holds one animation per strike
with the body's and the flail's channels; the FBX comes back into Blender with a take per strike; the
exported flail bones move the flail's meshes exactly as the baked chain moves its objects."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.slow  # every test here reads one batch baked in a new Blender

from tests.blender.test_batch_bake import ROOT, SCRIPTS, read_glb, run_probe, run_script  # noqa: E402

BATCH = """
[[strike]]
name = "swing"

[[strike]]
name = "overhead"
strike_type = "overhead"
target = [0.2, -1.6, 0.0]
"""
STRIKES = ["swing", "overhead"]
BODY_BONES = ("pelvis", "spine_02", "upperarm_r", "lowerarm_r", "hand_r")
VALIDATE = """
const fs = require("fs");
const validator = require("gltf-validator");
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])), {maxIssues: 1000})
  .then((result) => console.log("RESULT:" + JSON.stringify(result.issues)))
  .catch((error) => { console.error(String(error)); process.exit(3); });
"""


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    work = tmp_path_factory.mktemp("export")
    (work / "strikes.toml").write_text(BATCH)
    out = work / "out"
    proc = run_script(
        "bake.py", ["--batch", str(work / "strikes.toml"), "--out", str(out), "--export", "glb,fbx"], work / "home"
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = {e["name"]: e for e in json.loads((out / "strikes_report.json").read_text())}
    return {"out": out, "report": report}


@pytest.fixture(scope="session")
def gltf_validator() -> Path:
    """The Khronos validator from npm (package.json / package-lock.json), installed on first use."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.fail("node and npm are needed for the glTF validator (Debian: apt-get install nodejs npm)")
    if not (ROOT / "node_modules" / "gltf-validator").is_dir():
        proc = subprocess.run(
            [npm, "ci", "--no-audit", "--no-fund"], cwd=ROOT, capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return Path(node)


def test_files(exported):
    out = exported["out"]
    files = {"strikes.blend", "strikes_report.json", "strikes.glb", "strikes.fbx"}
    assert {p.name for p in out.iterdir()} == files | {"strikes_manifest.json"}
    manifest = json.loads((out / "strikes_manifest.json").read_text())
    listed = {Path(entry["path"]).name for entry in manifest["files"]}
    assert listed == files  # the set the run published, written last


def test_glb_passes_the_khronos_validator(exported, gltf_validator):
    proc = subprocess.run(
        [str(gltf_validator), "-e", VALIDATE, str(exported["out"] / "strikes.glb")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT:")]
    assert proc.returncode == 0 and lines, proc.stdout + proc.stderr
    issues = json.loads(lines[-1][len("RESULT:") :])
    errors = [m for m in issues["messages"] if m["severity"] == 0]
    assert issues["numErrors"] == 0 and not errors, errors[:10]


def test_glb_has_one_animation_per_strike_with_body_and_flail(exported):
    gltf = read_glb(exported["out"] / "strikes.glb")
    report = exported["report"]
    nodes = gltf["nodes"]
    assert sorted(a["name"] for a in gltf["animations"]) == sorted(STRIKES)
    (skin,) = gltf["skins"]
    joints = {nodes[j]["name"] for j in skin["joints"]}
    links = sorted(n for n in joints if n.startswith("flail_link_"))
    assert len(links) == 10 and "flail_head" in joints
    for animation in gltf["animations"]:
        channels: dict[str, set[str]] = {}
        for channel in animation["channels"]:
            channels.setdefault(nodes[channel["target"]["node"]]["name"], set()).add(channel["target"]["path"])
        for bone in BODY_BONES:
            assert "rotation" in channels.get(bone, set()), (animation["name"], bone)
        for bone in [*links, "flail_head"]:
            assert {"translation", "rotation"} <= channels.get(bone, set()), (animation["name"], bone)
        times = gltf["accessors"][animation["samplers"][0]["input"]]
        entry = report[animation["name"]]
        assert times["count"] == entry["frame_count"]
        assert times["min"][0] == pytest.approx(0.0)  # each strike starts at t = 0
        assert times["max"][0] == pytest.approx((entry["frame_count"] - 1) / entry["fps"], abs=1e-4)


FBX_IMPORT = """
import json, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=sys.argv[1], use_anim=True)
def curves(action):
    if bpy.app.version >= (4, 4, 0):
        return [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags
                for fc in bag.fcurves]
    return list(action.fcurves)
actions = {}
for action in bpy.data.actions:
    keyed = {}
    for fc in curves(action):
        if fc.data_path.startswith("pose.bones") and len(fc.keyframe_points) > 1:
            values = [p.co[1] for p in fc.keyframe_points]
            moving = max(values) - min(values) > 1e-4
            bone = fc.data_path.split('"')[1]
            entry = keyed.setdefault(bone, {"paths": [], "moving": False, "keys": 0})
            entry["paths"].append(fc.data_path.rsplit(".", 1)[1])
            entry["moving"] |= moving
            entry["keys"] = max(entry["keys"], len(fc.keyframe_points))
    actions[action.name] = keyed
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
print("RESULT:" + json.dumps({
    "actions": actions,
    "bones": [b.name for b in armatures[0].data.bones] if armatures else [],
    "armatures": len(armatures),
    "height": armatures[0].dimensions.z if armatures else 0.0,
    "skinned": sum(1 for m in meshes if any(md.type == "ARMATURE" for md in m.modifiers)),
    "meshes": len(meshes),
}))
"""


def test_fbx_reimports_with_a_take_per_strike(exported, tmp_path):
    found = run_probe(FBX_IMPORT, [str(exported["out"] / "strikes.fbx")], tmp_path / "home")
    assert found["armatures"] == 1
    assert not [b for b in found["bones"] if b.endswith("_end")]  # no leaf bones
    assert {"flail_link_00", "flail_link_09", "flail_head", "hand_r"} <= set(found["bones"])
    assert 1.5 < found["height"] < 2.2  # metres in, metres out: the unit scale round-trips
    assert found["skinned"] == found["meshes"] >= 12  # body, handle, links, head all on the skeleton
    takes = {name.split("|")[-1]: keyed for name, keyed in found["actions"].items()}
    assert set(STRIKES) <= set(takes), sorted(found["actions"])
    for strike in STRIKES:
        keyed = takes[strike]
        for bone in (*BODY_BONES, "flail_link_00", "flail_head"):
            assert bone in keyed and any(p.startswith("rotation") for p in keyed[bone]["paths"]), (strike, bone)
        # the arm swings; the wrist is held cocked by the head-first planner (head_path.WRIST_BEND), so the
        # hand's own rotation stays put, but it is keyed on every frame
        assert keyed["upperarm_r"]["moving"] and keyed["lowerarm_r"]["moving"]
        assert keyed["hand_r"]["keys"] == exported["report"][strike]["frame_count"]


FLAIL_FOLLOWS = """
import json, sys, importlib
sys.path.insert(0, sys.argv[2])
import _bootstrap, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
package = _bootstrap.register_addon()
export = importlib.import_module(package.__name__ + ".flail_addon.export")
scene = bpy.context.scene
parts = [o for o in bpy.data.objects if o.get("flail_role") in ("link", "head", "handle")]
def corners():
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out = {}
    for obj in parts:
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        picks = (0, len(mesh.vertices) // 2, len(mesh.vertices) - 1)
        out[obj.name] = [list(evaluated.matrix_world @ mesh.vertices[i].co) for i in picks]
        evaluated.to_mesh_clear()
    return out
arm = export.strike_armatures(scene)[0]
frames = []
for track in export.strike_tracks(arm):
    strip = track.strips[0]
    frames += list(range(int(strip.frame_start), int(strip.frame_end) + 1, 3))
before = {}
for f in frames:
    scene.frame_set(f)
    before[f] = corners()
names = export.bake_flail_to_bones(bpy.context, arm)
worst, moved = 0.0, 0.0
for f in frames:
    scene.frame_set(f)
    after = corners()
    for name, points in after.items():
        for p, q in zip(points, before[f][name]):
            worst = max(worst, max(abs(a - b) for a, b in zip(p, q)))
    head = [o.name for o in parts if o["flail_role"] == "head"][0]
    moved = max(moved, max(abs(a - b) for a, b in zip(before[f][head][0], before[frames[0]][head][0])))
bones = arm.data.bones
print("RESULT:" + json.dumps({
    "worst": worst, "head_moved": moved, "names": names,
    "parents": [bones[n].parent.name for n in names],
    "groups": {o.name: [g.name for g in o.vertex_groups] for o in parts},
    "parented": all(o.parent == arm and o.parent_type == "OBJECT" for o in parts),
    "object_animation": any(o.animation_data for o in parts),
}))
package.unregister()
"""


def test_flail_bones_move_the_flail_as_the_bake_did(exported, tmp_path):
    found = run_probe(FLAIL_FOLLOWS, [str(exported["out"] / "strikes.blend"), str(SCRIPTS)], tmp_path / "home")
    assert found["worst"] < 1e-4, found["worst"]  # every vertex where the baked objects had it, every frame
    names = found["names"]
    assert names == [f"flail_link_{i:02d}" for i in range(10)] + ["flail_head"]
    assert found["parents"] == ["weapon_r", *names[:-1]]  # a chain hanging from the weapon socket
    assert found["parented"] and not found["object_animation"]
    assert all(len(groups) == 1 for groups in found["groups"].values())
    if any(e["flail_keyed"] for e in exported["report"].values()):
        assert found["head_moved"] > 0.05  # the solver's chain swings the head, and the bones carry it
