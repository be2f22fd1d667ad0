"""The Rigid Body chain mode: the flail built as Blender rigid bodies, swung by the arm, baked and freed.

Each scenario runs in its own Blender process: after a rigid-body simulation, resetting the file or
leaving the process can crash Blender, so the process prints its measurements as JSON on a RESULT line
and the assertions are made here, on what it printed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE  # noqa: E402

pytestmark = pytest.mark.slow  # every test here waits on a bake in a new Blender or a module-wide one

PRELUDE = textwrap.dedent(
    """
    import importlib, json, math, sys, time
    import bpy
    from mathutils import Quaternion

    assert bpy.ops.extensions.package_install_files(
        filepath=sys.argv[1], repo="user_default", enable_on_install=True) == {"FINISHED"}
    rc = importlib.import_module(sys.argv[2] + ".flail_addon.rigid_chain")
    ownership = importlib.import_module(sys.argv[2] + ".flail_addon.ownership")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    view_layer = bpy.context.view_layer
    out = {"version": list(bpy.app.version)}

    def add_fighter():
        assert bpy.ops.flail.add_fighter() == {"FINISHED"}
        return view_layer.objects.active

    def make_active(obj):
        for other in bpy.context.selected_objects:
            other.select_set(False)
        if obj is not None:
            obj.select_set(True)
        view_layer.objects.active = obj

    def error_of(operator, **kwargs):
        # An operator's ERROR report reaches a script as a RuntimeError carrying the message.
        try:
            return ["returned", sorted(operator(**kwargs))]
        except RuntimeError as error:
            return ["error", str(error)]

    def ours(armature, role):
        return ownership.owned(armature, (role,))
    """
)

BUILD = textwrap.dedent(
    """
    # The user's own rigid bodies, which the chain must share the world with and leave alone.
    bpy.ops.mesh.primitive_cube_add(location=(3.0, 0.0, 0.5))
    cube = view_layer.objects.active
    bpy.ops.rigidbody.object_add(type="ACTIVE")
    cube.rigid_body.mass = 7.0

    out["no_armature"] = error_of(bpy.ops.flail.build_rigid_chain)
    bare = bpy.data.objects.new("Bare", bpy.data.armatures.new("Bare"))
    scene.collection.objects.link(bare)
    make_active(bare)
    out["no_flail"] = error_of(bpy.ops.flail.build_rigid_chain)

    arm = add_fighter()
    out["bake_unbuilt"] = error_of(bpy.ops.flail.bake_rigid_chain)
    out["free_unbaked"] = error_of(bpy.ops.flail.free_rigid_chain)

    def census(quality):
        world = scene.rigidbody_world
        members = {o.name for o in world.collection.objects}
        empties = ours(arm, "chain_constraint")
        joints = [e for e in empties if e.rigid_body_constraint.type == "POINT"]
        handle, links, head = ours(arm, "handle")[0], ours(arm, "link"), ours(arm, "head")[0]
        chain = [handle, *links, head]
        return {
            "quality": quality,
            "world_members": sorted(members),
            "world_constraints": sorted(o.name for o in world.constraints.objects),
            "objects": len(bpy.data.objects),
            "collections": sorted(c.name for c in bpy.data.collections),
            "ours_in_world": sum(o.name in members for o in chain),
            "joints": len(joints),
            "other_constraints": sorted(e.rigid_body_constraint.type for e in empties if e not in joints),
            "joint_pairs_in_order": all(
                (j.rigid_body_constraint.object1, j.rigid_body_constraint.object2) == (chain[k], chain[k + 1])
                for k, j in enumerate(joints)),
            "no_self_collision": all(e.rigid_body_constraint.disable_collisions for e in empties),
            "in_chain_collection": all(
                any(c.name == "Fighter_ChainConstraints" for c in e.users_collection) for e in empties),
            "joint_gaps_at_build": rc.joint_gaps(arm),
            "handle": [handle.rigid_body.type, handle.rigid_body.kinematic, handle.rigid_body.collision_shape],
            "link_shapes": sorted({o.rigid_body.collision_shape for o in links}),
            "link_masses": sorted({round(o.rigid_body.mass, 6) for o in links}),
            "head": [head.rigid_body.collision_shape, round(head.rigid_body.mass, 6), head["flail_mass"]],
            "substeps": world.substeps_per_frame,
            "iterations": world.solver_iterations,
            "cache": [world.point_cache.frame_start, world.point_cache.frame_end],
            "cube": [cube.name in members, cube.rigid_body.mass if cube.rigid_body else None],
            "active": view_layer.objects.active.name,
        }

    make_active(arm)
    out["build_low"] = error_of(bpy.ops.flail.build_rigid_chain, quality="LOW", frame_start=1, frame_end=40)
    out["low"] = census("LOW")
    # Again, from one of the chain's own joints (the operator finds their armature, and the joint it
    # replaces is active again afterwards), with another quality and range.
    make_active(ours(arm, "chain_constraint")[3])
    out["build_high"] = error_of(bpy.ops.flail.build_rigid_chain, quality="HIGH", frame_start=5, frame_end=30)
    out["high"] = census("HIGH")
    out["link_count"] = len(ours(arm, "link"))
    print("RESULT" + json.dumps(out))
    """
)

SWING = textwrap.dedent(
    """
    arm = add_fighter()
    # A keyed swing of the upper arm: up and forward in 10 frames, back down by frame 40.
    upper = arm.pose.bones["upperarm_r"]
    upper.rotation_mode = "QUATERNION"
    for frame, angle in ((1, 0.0), (11, 2.2), (40, 0.0)):
        upper.rotation_quaternion = Quaternion((1.0, 0.0, 0.0), angle)
        upper.keyframe_insert("rotation_quaternion", frame=frame)
    make_active(arm)
    assert bpy.ops.flail.build_rigid_chain(quality="HIGH", frame_start=1, frame_end=40) == {"FINISHED"}
    arm.name = "Renamed"  # the chain is the fighter's by its identity, not its name
    handle, links, head = ours(arm, "handle")[0], ours(arm, "link"), ours(arm, "head")[0]
    moving = [*links, head]

    def run_live():
        # Step the live simulation from the cache's start, in order.
        scene.frame_set(scene.rigidbody_world.point_cache.frame_start)
        poses, gaps, tips = {o.name: [] for o in moving}, [], []
        started = time.perf_counter()
        for frame in range(1, 41):
            scene.frame_set(frame)
            for obj in moving:
                poses[obj.name].append([list(row) for row in obj.matrix_world])
            gaps.append(max(rc.joint_gaps(arm)))
            tips.append(list(handle.matrix_world.translation))
        return poses, gaps, tips, 1000 * (time.perf_counter() - started) / 40

    def now():
        return {o.name: [list(row) for row in o.matrix_world] for o in moving}

    live, gaps, tips, ms = run_live()
    out.update(live=live, live_gaps=gaps, tips=tips, live_ms=ms, fps=scene.render.fps)

    make_active(head)  # the operators also find the armature from a flail part
    out["bake"] = error_of(bpy.ops.flail.bake_rigid_chain)
    out["bake_actions"] = sorted(a.name for a in rc.bake_actions(arm))
    keys = {}
    for obj in moving:
        action = obj.animation_data.action if obj.animation_data else None
        if action is None:
            keys[obj.name] = None
            continue
        if bpy.app.version >= (4, 4, 0):
            slot = obj.animation_data.action_slot
            curves = [c for layer in action.layers for strip in layer.strips for c in strip.channelbag(slot).fcurves]
        else:
            curves = list(action.fcurves)
        keys[obj.name] = {
            "action": action.name,
            "curves": sorted(f"{c.data_path}[{c.array_index}]" for c in curves),
            "frames": sorted({tuple(round(k.co[0], 3) for k in c.keyframe_points) for c in curves}),
            "animated": obj.rigid_body.kinematic,
        }
    out["keys"] = keys
    # Jump about, out of order: the keys alone must put every part where the simulation had it.
    out["jumped"] = {}
    for frame in (33, 7, 40, 1, 21):
        scene.frame_set(frame)
        out["jumped"][frame] = now()
    scene.rigidbody_world.enabled = False
    scene.frame_set(12)
    out["world_off"] = now()
    scene.rigidbody_world.enabled = True

    out["free"] = error_of(bpy.ops.flail.free_rigid_chain)
    out["after_free"] = {
        "actions": sorted(a.name for a in bpy.data.actions if a.get("flail_role") == "rigid_bake"),
        "assigned": [o.name for o in moving if o.animation_data and o.animation_data.action],
        "simulated": [o.rigid_body.enabled and not o.rigid_body.kinematic for o in moving],
        "in_world": [o.name in scene.rigidbody_world.collection.objects for o in moving],
    }
    out["free_again"] = error_of(bpy.ops.flail.free_rigid_chain)
    out["relive"], out["relive_gaps"] = run_live()[:2]

    # The other qualities, for their gap and cost.
    out["qualities"] = {"HIGH": [max(gaps), ms]}
    for quality in ("LOW", "MEDIUM"):
        make_active(arm)
        assert bpy.ops.flail.build_rigid_chain(quality=quality, frame_start=1, frame_end=40) == {"FINISHED"}
        _, q_gaps, _, q_ms = run_live()
        out["qualities"][quality] = [max(q_gaps), q_ms]
    print("RESULT" + json.dumps(out))
    """
)


def run_scenario(body: str, extension_zip, tmp_path) -> dict:
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run(
        [sys.executable, "-c", PRELUDE + body, str(extension_zip), MODULE],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT")]
    assert lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(lines[-1][len("RESULT") :])


@pytest.fixture(scope="module")
def built(extension_zip, tmp_path_factory) -> dict:
    return run_scenario(BUILD, extension_zip, tmp_path_factory.mktemp("rigid-build"))


@pytest.fixture(scope="module")
def swung(extension_zip, tmp_path_factory) -> dict:
    return run_scenario(SWING, extension_zip, tmp_path_factory.mktemp("rigid-swing"))


def test_clear_errors_without_a_fighter_or_a_chain(built):
    assert built["no_armature"][0] == "error" and "Select a fighter's armature" in built["no_armature"][1]
    assert built["no_flail"][0] == "error" and "no complete flail" in built["no_flail"][1]
    assert built["bake_unbuilt"][0] == "error" and "build the rigid-body chain" in built["bake_unbuilt"][1]
    assert built["free_unbaked"][0] == "error" and "no bake to free" in built["free_unbaked"][1]


def test_the_chain_is_built_as_rigid_bodies(built):
    n = built["link_count"]
    low = built["low"]
    assert built["build_low"] == ["returned", ["FINISHED"]]
    assert low["ours_in_world"] == n + 2  # handle, links, head
    assert low["joints"] == n + 1 and low["joint_pairs_in_order"]
    # The head's sphere reaches the second-last link at rest: one extra pair with collisions off.
    assert low["other_constraints"] == ["GENERIC"]
    assert low["no_self_collision"] and low["in_chain_collection"]
    assert max(low["joint_gaps_at_build"]) < 1e-5
    assert low["handle"] == ["ACTIVE", True, "CONVEX_HULL"]
    assert low["link_shapes"] == ["BOX"] and low["link_masses"] == [0.03]
    assert low["head"] == ["SPHERE", 1.5, 1.5]
    assert (low["substeps"], low["iterations"]) == (10, 10)
    assert low["cache"] == [0, 40]  # a frame early: Blender builds the world on the cache's second frame


def test_building_again_replaces_and_keeps_the_users_bodies(built):
    low, high = built["low"], built["high"]
    assert built["build_high"] == ["returned", ["FINISHED"]]
    for key in ("world_members", "world_constraints", "objects", "collections", "ours_in_world", "joints"):
        assert high[key] == low[key], key
    assert (high["substeps"], high["iterations"]) == (100, 100)
    assert high["cache"] == [4, 30]
    assert low["cube"] == high["cube"] == [True, 7.0]
    assert high["active"] == "Fighter_ChainJoint_03"  # the selection is given back


def test_the_arm_swings_the_chain(swung):
    import numpy as np

    live = {name: np.array(poses) for name, poses in swung["live"].items()}
    head = next(v for k, v in live.items() if k.endswith("_Head"))
    links = [v for k, v in sorted(live.items()) if "_Link_" in k]
    tips = np.array(swung["tips"])
    tip_speed = np.linalg.norm(np.diff(tips, axis=0), axis=1).max() * swung["fps"]
    assert tip_speed > 4.5  # m/s at the handle's tip: a brisk swing (measured 5.4)
    assert np.ptp(head[:, :3, 3], axis=0).max() > 0.5
    assert all(np.linalg.norm(link[:, :3, 3] - link[0, :3, 3], axis=1).max() > 0.2 for link in links)


def test_links_stay_connected(swung):
    # Largest joint gap over the swing, on 5.0.1 and 4.2 alike: HIGH 1.5 mm, MEDIUM 4 mm, LOW 3.5 cm
    # (a link is 4 cm long). Costs here, per frame: HIGH ~15 ms, MEDIUM ~2 ms, LOW ~1 ms.
    qualities = swung["qualities"]
    assert max(swung["live_gaps"]) < 0.004
    assert qualities["HIGH"][0] < qualities["MEDIUM"][0] < qualities["LOW"][0]


def test_bake_keys_every_frame_and_the_keys_reproduce_the_simulation(swung):
    import numpy as np

    assert swung["bake"] == ["returned", ["FINISHED"]]
    channels = sorted([f"location[{i}]" for i in range(3)] + [f"rotation_quaternion[{i}]" for i in range(4)])
    for name, keys in swung["keys"].items():
        assert keys["action"] == f"{name}_RigidBake"
        assert keys["curves"] == channels
        assert keys["frames"] == [[float(f) for f in range(1, 41)]]
        assert keys["animated"] is True  # out of the simulation: the keys drive it
    assert swung["bake_actions"] == sorted(keys["action"] for keys in swung["keys"].values())  # the renamed fighter's
    for frame, poses in [*swung["jumped"].items(), ("12", swung["world_off"])]:
        for name, pose in poses.items():
            expected = np.array(swung["live"][name][int(frame) - 1])
            assert np.abs(np.array(pose) - expected).max() < 1e-4, (frame, name)


def test_free_gives_the_chain_back_to_the_simulation(swung):
    import numpy as np

    assert swung["free"] == ["returned", ["FINISHED"]]
    after = swung["after_free"]
    assert after["actions"] == [] and after["assigned"] == []
    assert all(after["simulated"]) and all(after["in_world"])
    assert swung["free_again"][0] == "error"
    # Simulated again from where the chain hung. Not to the bit: Bullet keeps state between runs of a
    # world it does not rebuild, and a swinging chain grows a 0.1 mm difference into centimetres.
    for name, poses in swung["relive"].items():
        poses, live = np.array(poses), np.array(swung["live"][name])
        assert np.abs(poses[0] - live[0]).max() < 1e-4, name
        assert np.abs(poses[:8, :3, 3] - live[:8, :3, 3]).max() < 0.01, name
        assert np.linalg.norm(poses[:, :3, 3] - poses[0, :3, 3], axis=1).max() > 0.2, name
    assert max(swung["relive_gaps"]) < 0.004
