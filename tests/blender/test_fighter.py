"""The built-in fighter: bones, proportions, skinning, flail and target, as the operator builds them."""

from __future__ import annotations

import numpy as np
import pytest

from solvers.scene.fighter_rig import fighter_bones

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

UE_BONES = {
    "root": None,
    "pelvis": "root",
    "spine_01": "pelvis",
    "spine_02": "spine_01",
    "spine_03": "spine_02",
    "neck_01": "spine_03",
    "head": "neck_01",
    **{f"clavicle_{s}": "spine_03" for s in "lr"},
    **{f"upperarm_{s}": f"clavicle_{s}" for s in "lr"},
    **{f"lowerarm_{s}": f"upperarm_{s}" for s in "lr"},
    **{f"hand_{s}": f"lowerarm_{s}" for s in "lr"},
    **{f"thigh_{s}": "pelvis" for s in "lr"},
    **{f"calf_{s}": f"thigh_{s}" for s in "lr"},
    **{f"foot_{s}": f"calf_{s}" for s in "lr"},
    **{f"ball_{s}": f"foot_{s}" for s in "lr"},
    "weapon_r": "hand_r",
}


@pytest.fixture
def fighter(empty_scene):
    empty_scene.cursor.location = (1.0, 2.0, 0.0)
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def by_role(role):
    return [o for o in bpy.data.objects if o.get("flail_role") == role]


def test_every_mannequin_bone_with_its_parent(fighter):
    bones = fighter.data.bones
    for name, parent in UE_BONES.items():
        assert name in bones, name
        assert (bones[name].parent.name if bones[name].parent else None) == parent, name


def test_human_proportions(fighter):
    bones = fighter.data.bones
    top = max(b.tail_local.z for b in bones)
    assert 1.7 <= top <= 1.9
    span = bones["hand_l"].tail_local.x - bones["hand_r"].tail_local.x
    assert 1.2 <= span <= 1.9  # an A-pose: the arms hang 40° below horizontal
    leg = (bones["thigh_l"].head_local - bones["foot_l"].head_local).length
    assert 0.75 <= leg <= 0.95
    feet = min(b.tail_local.z for b in bones if b.name.startswith(("foot", "ball")))
    assert 0.0 <= feet <= 0.05


def test_rest_pose_matches_the_solver_rig(fighter):
    from solvers.scene.fighter_rig import fighter_rig

    rig = fighter_rig()
    for i, name in enumerate(rig.names):
        bone = fighter.data.bones[name]
        assert np.allclose(np.array(bone.matrix_local.to_3x3()), rig.rest_rotations[i], atol=1e-5), name
        assert np.allclose(np.array(bone.head_local), rig.heads[i], atol=1e-5), name


def test_hinges_share_one_local_bend_axis(fighter):
    """Elbows and knees flex about local +X with positive angles, on both sides."""
    bones = fighter.data.bones
    for upper, lower, bend in [
        ("upperarm_l", "lowerarm_l", (0, -1, 0)),
        ("upperarm_r", "lowerarm_r", (0, -1, 0)),
        ("thigh_l", "calf_l", (0, 1, 0)),
        ("thigh_r", "calf_r", (0, 1, 0)),
    ]:
        rest = np.array(bones[lower].matrix_local.to_3x3())
        y, x = rest[:, 1], rest[:, 0]
        flexed = y * np.cos(0.3) + np.cross(x, y) * np.sin(0.3)  # +0.3 rad about local X
        assert np.dot(flexed - y, bend) > 0, lower
        assert np.allclose(np.array(bones[upper].matrix_local.to_3x3())[:, 0], x, atol=1e-6)


def test_body_is_skinned_and_placed_at_the_cursor(fighter):
    assert tuple(fighter.location) == pytest.approx((1.0, 2.0, 0.0))
    (body,) = [o for o in by_role("body") if o.parent == fighter]
    assert any(m.type == "ARMATURE" and m.object == fighter for m in body.modifiers)
    groups = {g.index: g.name for g in body.vertex_groups}
    assert set(groups.values()) <= set(fighter.data.bones.keys())
    assert all(len(v.groups) >= 1 for v in body.data.vertices)
    # Skinned: posing the forearm moves the body's vertices.
    depsgraph = bpy.context.evaluated_depsgraph_get()
    before = np.array([v.co[:] for v in body.evaluated_get(depsgraph).data.vertices])
    fighter.pose.bones["lowerarm_r"].rotation_quaternion = (0.9, 0.43, 0.0, 0.0)
    bpy.context.view_layer.update()
    after = np.array([v.co[:] for v in body.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices])
    assert np.abs(after - before).max() > 0.05


def test_flail_and_target(fighter):
    (handle,) = by_role("handle")
    links = sorted(by_role("link"), key=lambda o: o["flail_index"])
    (head,) = by_role("head")
    (target,) = by_role("target")
    assert handle.parent == fighter and handle.parent_bone == "weapon_r"
    assert [link["flail_index"] for link in links] == list(range(10))
    socket = fighter.matrix_world @ fighter.data.bones["weapon_r"].head_local
    assert (handle.matrix_world.translation - socket).length < 1e-5
    tip = handle.matrix_world @ Vector((0.0, 0.5, 0.0))
    assert (head.matrix_world.translation - tip).length == pytest.approx(0.4, abs=1e-5)
    steps = [(links[i + 1].matrix_world.translation - links[i].matrix_world.translation).length for i in range(9)]
    assert np.allclose(steps, 0.04, atol=1e-6)
    assert target.type == "EMPTY" and target["flail_half_height"] == pytest.approx(0.9)
    ahead = fighter.matrix_world.inverted() @ target.matrix_world.translation
    assert ahead.y < -1.0 and abs(ahead.x) < 1e-6 and abs(ahead.z) < 1e-6
    assert fighter.flail_strike.target == target


def test_a_second_fighter_does_not_clash(fighter):
    first = {o.name for o in bpy.data.objects}
    assert bpy.ops.flail.add_fighter(link_count=6) == {"FINISHED"}
    everything = [o.name for o in bpy.data.objects]
    second = set(everything) - first
    assert len(everything) == 2 * len(first) - 4  # the same parts again, with 6 links instead of 10
    assert sum(1 for n in second if "_Link_" in n) == 6
    (new_armature,) = [o for o in by_role("armature") if o.name in second]
    assert new_armature.flail_strike.target.name in second


def test_add_fighter_can_be_undone(empty_scene):
    """Scripts do not push undo steps by themselves: push around the operator as the UI does."""
    before = {o.name for o in bpy.data.objects}
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Add Fighter")
    assert len(bpy.data.objects) > len(before)
    bpy.ops.ed.undo()
    assert {o.name for o in bpy.data.objects} == before
    assert "Fighter" not in bpy.data.collections


def test_the_fighter_spec_matches_the_armature(fighter):
    assert {b.name for b in fighter_bones()} == set(fighter.data.bones.keys())
