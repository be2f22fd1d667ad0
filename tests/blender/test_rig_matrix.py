"""The rig matrix (issue 15): rigs this project did not make, built from code, each baked with the default
settings at targets in front, to the left, to the right and behind; what Blender then plays, frame by frame:

- the handle's grip within 1 cm of the solver's grip, the chain's first link within 2 mm of the handle's
  tip, the hand and the head as the solver put them;
- the head meeting the target at the impact, no bone turning faster than the quality report allows,
  bone lengths constant, planted feet planted, the spine twisted at most 90° and the centre of mass over
  both feet while both are down (the report's own thresholds, read back from Blender).

The rigs: the built-in fighter; a Mixamo-convention skeleton (Mixamo's names, fingers, no weapon socket)
through Blender's glTF exporter and importer, through FBX, and through FBX in centimetres (the armature
turned 90° about X at scale 0.01), exported and imported by a Blender session of its own and appended
from the .blend it saved; Blender's Rigify human metarig, and the rig Rigify generates from it
(baked onto its controls; the hand measured on its DEF- bone). Each rig is built once per module and each
(rig, target) baked once; every check reads the same bake.

``FLAIL_RIG_STILLS=folder`` also renders one Workbench still per rig at the impact of its front target,
from the striking side (the README's pictures of the rigs).
"""

from __future__ import annotations

import importlib
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

from solvers.scene.fighter_rig import FIGHTER_ROLES, fighter_bones  # noqa: E402
from tests.blender import rigs  # noqa: E402
from tests.blender.ext_tools import MODULE  # noqa: E402

GRIP_TOLERANCE = 0.01  # m: the handle's grip from the solver's (issue 15)
TIP_TOLERANCE = 0.002  # m: the chain's first link from the handle's tip (issue 15)
SOLVER_TOLERANCE = 0.001  # m: a bone or the head from where the solver put it (Blender keys float32)
TARGET_DISTANCE = 1.5  # m from the armature's origin: in striking distance of the default flail
TARGETS = {"front": 0.0, "left": 60.0, "right": -50.0, "behind": 180.0}  # deg, left +: each zone's middle
RIGS = ("fighter", "mixamo_gltf", "mixamo_fbx", "mixamo_fbx_cm", "rigify_metarig", "rigify_generated")
STILL_TARGET = "front"
IK_SHRINK = (
    "Rigify's IK legs, not the bake: Blender's IK solver, with the ik_stretch 0.1 Rigify gives the leg's MCH "
    "chain, shortens a leg bent 33° by 1.0–1.3 % instead of only bending it (lowering the torso by hand does the "
    "same), so the knee lands 21–23 mm from the solver's, the foot within 0.3 mm; the legs' FK controls are keyed "
    "too and play it exactly (docs/design.md)"
)
KNOWN_FAILURES = {("rigify_generated", where, "bone_stretch"): IK_SHRINK for where in TARGETS}


def addon(name: str):
    return importlib.import_module(f"{MODULE}.{name}")


@dataclass(frozen=True)
class Seen:
    """One bake as Blender plays it, against the solver's strike: the largest distances over its frames,
    and the quality report of the read-back motion."""

    decision: str
    grip: float  # m: the handle's grip from the solver's grip
    tip_to_link: float  # m: the top of the chain's first link from the handle's tip
    hand: float  # m: the striking hand's head from the solver's
    head: float  # m: the flail head from the solver's chain
    report: object  # solvers.quality.report.QualityReport of the read-back sample
    seconds: float  # the bake's wall time

    def metric(self, name: str):
        return self.report[name]

    def line(self, case: str) -> str:
        """One line of figures, for pytest -s."""
        r = self.report
        return (
            f"{case}: {self.decision}, baked in {self.seconds:.1f} s; grip {self.grip * 1000:.2g} mm, link to tip "
            f"{self.tip_to_link * 1000:.2g} mm, hand {self.hand * 1000:.2g} mm, head {self.head * 1000:.2g} mm; "
            f"miss {r['miss_distance'].value * 100:.2f} cm, turn {r['bone_turn_rate'].value:.0f} deg/s "
            f"({r['bone_turn_step'].value:.0f} deg), stretch {r['bone_stretch'].value:.1e}, "
            f"slide {r['foot_slide'].value * 1000:.2f} mm"
        )


def deformed(armature, bone_name: str):
    """The pose bone a skinned mesh follows: a Rigify-generated rig's DEF- copy of an ORG- bone."""
    deform = bone_name.replace("ORG-", "DEF-", 1)
    return armature.pose.bones.get(deform) or armature.pose.bones[bone_name]


def follow(armature, strike, weapon) -> tuple[float, float, float, float]:
    """Step through the baked frames: the worst grip, link-to-tip, hand and head distances (the hand the
    mesh follows: on a Rigify-generated rig its DEF- bone)."""
    scene = bpy.context.scene
    parts = addon("flail_addon.ownership").flail_parts(armature)
    (handle,), first_link, (head,) = parts["handle"], parts["link"][0], parts["head"]
    hand_bone = deformed(armature, strike.frame.rig.roles[f"hand_{strike.strike_side}"])
    half_link = weapon.chain_length / weapon.link_count / 2
    start = int(armature.animation_data.action["flail_frame_start"])
    worst = np.zeros(4)
    for f in range(strike.frame_count):
        scene.frame_set(start + f)
        grip = np.array(handle.matrix_world.translation)
        tip = handle.matrix_world @ Vector((0.0, weapon.handle_length, 0.0))
        top = first_link.matrix_world @ Vector((0.0, -half_link, 0.0))  # a link's +Y runs down the chain
        hand = np.array(armature.matrix_world @ hand_bone.head)
        seen = (
            np.linalg.norm(grip - strike.socket_path[f]),
            (top - tip).length,
            np.linalg.norm(hand - strike.hand_path[f]),
            np.linalg.norm(np.array(head.matrix_world.translation) - strike.chain.positions[f, -1]),
        )
        worst = np.maximum(worst, seen)
    scene.frame_set(start)  # the next bake starts where this one did
    return tuple(float(w) for w in worst)


class RigUnderTest:
    """One rig of the matrix in its own scene, and its bakes by target (each baked once)."""

    def __init__(self, name: str, armature, target, stills: Path | None) -> None:
        self.name, self.armature, self.target, self.stills = name, armature, target, stills
        self._seen: dict[str, Seen | Exception] = {}

    def seen(self, where: str) -> Seen:
        """The bake at ``where``, baked on first use; a bake that failed fails every check that reads it."""
        if where not in self._seen:
            try:
                self._seen[where] = self._bake(where)
            except Exception as error:  # kept: the other checks of this bake fail at once, not bake again
                self._seen[where] = error
        seen = self._seen[where]
        if isinstance(seen, Exception):
            raise seen
        return seen

    def _bake(self, where: str) -> Seen:
        armature, angle = self.armature, math.radians(TARGETS[where])
        self.target.location = armature.matrix_world.translation + TARGET_DISTANCE * Vector(
            (math.sin(angle), -math.cos(angle), 0.0)
        )
        armature.flail_strike.target = self.target
        rigs.select_only(armature)
        began = time.perf_counter()
        assert bpy.ops.flail.bake_strike() == {"FINISHED"}
        seconds = time.perf_counter() - began
        strike, weapon, _ = addon("flail_addon.bake").solve_strike(bpy.context, armature)  # the one baked
        grip, tip_to_link, hand, head = follow(armature, strike, weapon)
        sample = addon("flail_addon.readback").read_motion(bpy.context, armature)
        report = addon("solvers.quality.report").motion_report(sample)
        if self.stills is not None and where == STILL_TARGET:
            render_still(armature, self.target, strike, self.stills / f"rig_{self.name}.png")
        seen = Seen(strike.plan.decision, grip, tip_to_link, hand, head, report, seconds)
        print(seen.line(f"{self.name}/{where}"))  # pytest -s: the README's figures
        return seen


STICK_RADIUS = 0.035  # m: the stand-in body's limbs in a still of a rig that came without a mesh


def add_stick_body(armature, strike) -> None:
    """A stand-in body for a rig without a mesh (a still shows meshes only): a capsule along each bone the
    strike keys, weighted to it, deformed by the armature as a skinned mesh would be."""
    mesh_data = addon("solvers.scene.meshes").MeshData(np.zeros((0, 3)), [])
    owners = []
    root = strike.frame.rig.roles.get("root")
    for name in (n for n in strike.bone_names if n != root):  # the root bone lies on the floor: no limb
        bone = armature.data.bones[name]
        bone.use_deform = True  # a Rigify rig's ORG bones deform nothing of their own
        a, b = (np.array(armature.matrix_world @ p) for p in (bone.head_local, bone.tail_local))
        start = len(mesh_data.vertices)
        mesh_data = mesh_data.merged(addon("solvers.scene.meshes").capsule(a, b, STICK_RADIUS, segments=8, cap_rings=2))
        owners.append((name, start, len(mesh_data.vertices)))
    mesh = bpy.data.meshes.new("StickBody")
    mesh.from_pydata(mesh_data.vertices.tolist(), [], mesh_data.faces)
    body = bpy.data.objects.new("StickBody", mesh)
    bpy.context.scene.collection.objects.link(body)
    body[addon("flail_addon.ownership").ROLE] = "body"
    for name, start, stop in owners:
        body.vertex_groups.new(name=name).add(list(range(start, stop)), 1.0, "REPLACE")
    body.modifiers.new("Armature", "ARMATURE").object = armature


def render_still(armature, target, strike, path: Path) -> None:
    """A Workbench still at the impact, seen from the striking hand's side (the handle in view)."""
    preview = addon("flail_addon.preview")
    scene = bpy.context.scene
    impact = int(armature.animation_data.action["flail_impact_frame"])
    skinned = any(m.type == "ARMATURE" and m.object == armature for o in scene.objects for m in o.modifiers)
    if not skinned:
        add_stick_body(armature, strike)
    shown = [o for o in scene.objects if o.type == "MESH" and o.visible_get()] + [target]
    preview.colour_by_role(shown)
    preview.setup_render(scene, resolution=(400, 400))
    preview.add_ground(scene, centre=tuple(armature.matrix_world.translation[:2]))
    side = -1.0 if strike.strike_side == "r" else 1.0  # the fighter's right is −X
    preview.setup_camera_and_light(scene, preview.world_points(shown, [impact]), view_direction=(-side, 0.15, -0.12))
    scene.frame_set(impact)
    path.parent.mkdir(parents=True, exist_ok=True)
    preview.render_still(scene, str(path))


def exported_hand_length() -> float:
    (hand,) = [b for b in fighter_bones() if b.name == FIGHTER_ROLES["hand_r"]]
    return (Vector(hand.tail) - Vector(hand.head)).length


@pytest.fixture(scope="module")
def mixamo_imports(tmp_path_factory) -> dict[str, Path]:
    """The Mixamo skeleton written by Blender's glTF and FBX exporters, and by FBX from centimetres, and each
    file as Blender's importer made it, saved in a .blend of its own."""
    return rigs.mixamo_imports_from_another_session(tmp_path_factory.mktemp("mixamo"))


@pytest.fixture(scope="module", params=RIGS)
def rig(request, installed_addon, mixamo_imports) -> RigUnderTest:
    """The rig in a fresh scene, with a target of the add-on's kind (the fighter's own where it has one)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    name = request.param
    target = None
    if name == "fighter":
        assert bpy.ops.flail.add_fighter() == {"FINISHED"}
        armature = bpy.context.view_layer.objects.active
        target = armature.flail_strike.target
    elif name == "rigify_metarig":
        with rigs.rigify_enabled():
            armature = rigs.add_rigify_metarig()
    elif name == "rigify_generated":
        with rigs.rigify_enabled():
            armature = rigs.generated_rigify_rig()
    else:
        armature = rigs.appended_armature(mixamo_imports[name])
    if target is None:
        target = addon("flail_addon.fighter").build_target(bpy.context.scene.collection, "Matrix", (0.0, 0.0, 0.0))
    stills = os.environ.get("FLAIL_RIG_STILLS")
    return RigUnderTest(name, armature, target, Path(stills) if stills else None)


def test_the_imports_are_the_rigs_a_user_gets(rig):
    """glTF and FBX change what a user's rig looks like (tails guessed from the children, bones connected,
    FBX's centimetres under a turned object): the matrix holds those rigs, not the one exported."""
    armature = rig.armature
    bones = armature.data.bones
    if rig.name == "mixamo_fbx_cm":
        assert tuple(armature.matrix_world.to_scale()) == pytest.approx((0.01, 0.01, 0.01), rel=1e-6)
        assert math.degrees(armature.matrix_world.to_euler().x) == pytest.approx(90.0, abs=1e-4)
    if rig.name.startswith("mixamo_fbx"):
        assert bones[f"{rigs.PREFIX}Hips"].use_connect  # the importer's root runs up to the hips
    if rig.name.startswith("mixamo"):
        hand = bones[f"{rigs.PREFIX}RightHand"].length * armature.matrix_world.to_scale().x
        assert abs(hand - exported_hand_length()) > 0.005  # its tail was guessed from the fingers
    assert armature.animation_data is None or armature.animation_data.action is None


@pytest.mark.slow
@pytest.mark.parametrize("where", TARGETS)
def test_the_flail_is_in_the_fist_at_every_frame(rig, where):
    seen = rig.seen(where)
    assert seen.grip < GRIP_TOLERANCE, f"{rig.name}/{where}: the handle's grip is {seen.grip * 100:.1f} cm off"
    assert seen.tip_to_link < TIP_TOLERANCE, f"{rig.name}/{where}: the chain hangs {seen.tip_to_link * 1000:.1f} mm off"


@pytest.mark.slow
@pytest.mark.parametrize("where", TARGETS)
def test_the_hand_and_the_head_play_as_the_solver_put_them(rig, where):
    seen = rig.seen(where)
    assert seen.hand < SOLVER_TOLERANCE and seen.head < SOLVER_TOLERANCE, (rig.name, where, seen.hand, seen.head)


@pytest.mark.slow
@pytest.mark.parametrize("where", TARGETS)
@pytest.mark.parametrize(
    "metric",
    ["miss_distance", "bone_turn_rate", "bone_turn_step", "bone_stretch", "foot_slide", "spine_twist", "com_stance"],
    ids=["head-meets-target", "turn-rate", "turn-step", "bone-lengths", "planted-feet", "spine-twist", "balance"],
)
def test_what_blender_plays_passes_the_quality_threshold(rig, where, metric, request):
    if (rig.name, where, metric) in KNOWN_FAILURES:
        request.applymarker(
            pytest.mark.xfail(strict=True, raises=AssertionError, reason=KNOWN_FAILURES[rig.name, where, metric])
        )
    seen = rig.seen(where)
    m = seen.metric(metric)
    case = f"{rig.name}/{where} ({seen.decision})"
    assert m.passed, (
        f"{case}: {m.name} = {m.value:.4g} {m.unit}, limit {m.threshold:.4g}, frame {m.frame} {m.where or ''}"
    )


@pytest.mark.slow
@pytest.mark.parametrize("where", TARGETS)
def test_a_rigify_rig_plays_the_strike_through_its_controls(rig, where):
    """On a Rigify-generated rig the bake keys the controls an animator edits, arms FK and legs IK, and the
    rig's own constraints carry the deform bones there: the DEF feet where the solver's feet are."""
    if rig.name != "rigify_generated":
        pytest.skip("only a Rigify-generated rig has controls")
    seen, armature = rig.seen(where), rig.armature
    action = armature.animation_data.action
    curves = {(c.data_path, c.array_index): c for c in addon("flail_addon.keys").action_fcurves(action, armature)}
    for side in "LR":
        assert f'pose.bones["upper_arm_fk.{side}"].rotation_quaternion' in {p for p, _ in curves}
        assert f'pose.bones["foot_ik.{side}"].location' in {p for p, _ in curves}
    start, count = int(action["flail_frame_start"]), int(action["flail_frame_count"])
    scene = bpy.context.scene
    worst_foot = 0.0
    for f in range(0, count, 4):
        scene.frame_set(start + f)
        for side in "LR":
            assert armature.pose.bones[f"upper_arm_parent.{side}"]["IK_FK"] == pytest.approx(1.0)  # FK arms
            assert armature.pose.bones[f"thigh_parent.{side}"]["IK_FK"] == pytest.approx(0.0)  # IK legs
            org, deform = (armature.pose.bones[f"{p}-foot.{side}"] for p in ("ORG", "DEF"))
            worst_foot = max(worst_foot, (org.head - deform.head).length)
    scene.frame_set(start)
    assert worst_foot < SOLVER_TOLERANCE, (
        f"{rig.name}/{where}: a DEF foot is {worst_foot * 1000:.2f} mm off its ORG foot"
    )
    assert seen.hand < SOLVER_TOLERANCE  # DEF-hand as the solver put the hand
    assert fk_knee_gap(armature, curves, start, count) < SOLVER_TOLERANCE  # the legs' FK controls are keyed too


def fk_knee_gap(armature, curves, start: int, count: int) -> float:
    """Metres: the farthest a knee plays from the solver's with the legs switched to FK (their IK_FK keys
    muted), over the baked frames; the switch is put back."""
    inputs = addon("flail_addon.bake").prepare(bpy.context, armature)
    strike = addon("flail_addon.bake").solve(inputs)
    posed = addon("solvers.rigify_controls").posed_matrices(
        inputs.rig, strike.bone_names, strike.local_quats, strike.local_locations
    )
    world = np.array(armature.matrix_world)
    switches = [curves[f'pose.bones["thigh_parent.{side}"]["IK_FK"]', 0] for side in "LR"]
    scene, gap = bpy.context.scene, 0.0
    try:
        for curve in switches:
            curve.mute = True
        for side in "LR":
            armature.pose.bones[f"thigh_parent.{side}"]["IK_FK"] = 1.0
        armature.update_tag()  # a custom property set from Python does not re-run the drivers that read it
        for f in range(0, count, 4):
            scene.frame_set(start + f)
            for side in "LR":
                knee = armature.pose.bones[f"ORG-shin.{side}"]
                solved = (world @ posed[f, inputs.rig.index(knee.name)])[:3, 3]
                gap = max(gap, float(np.linalg.norm(np.array(armature.matrix_world @ knee.head) - solved)))
    finally:
        for curve in switches:
            curve.mute = False
        for side in "LR":
            armature.pose.bones[f"thigh_parent.{side}"]["IK_FK"] = 0.0
        armature.update_tag()
        scene.frame_set(start)
    return gap
