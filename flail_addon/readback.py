"""Reading a baked strike back out of Blender, frame by frame, for the quality report.

What Blender plays is what the viewer sees, so the report should be able to judge it rather than the
solver's arrays: this steps the scene through the action's frames and copies the evaluated pose bones
(armature-space matrices and tails) and the flail's link and head objects (world positions) into
arrays. Only copying happens here; ``solvers.quality.report.sample_from_armature`` turns them into a
``MotionSample`` and the metrics run there.
"""

from __future__ import annotations

import numpy as np

from ..solvers.quality.report import MotionSample, chain_spec_for, sample_from_armature
from .bake import scene_fps
from .ownership import flail_parts, last_strike, read_record
from .properties import weapon_from
from .scene_io import SceneError, bone_map, solver_rig, world_matrix


def baked_action(armature):
    """The armature's baked strike action (``ownership.last_strike``), or a SceneError saying there is none."""
    if armature.animation_data is None:
        raise SceneError(f"'{armature.name}' has no animation: bake a strike first")
    action = last_strike(armature)
    if action is None or read_record(action).frame_start is None:
        raise SceneError(f"'{armature.name}' has no baked strike action (no flail_frame_start on its actions)")
    return action


def _moves(obj) -> bool:
    """Whether the object plays motion: keyed (the Solver chain) or a rigid body (Blender's simulation)."""
    animation = obj.animation_data
    keyed = animation is not None and (animation.action is not None or len(animation.nla_tracks) > 0)
    return keyed or getattr(obj, "rigid_body", None) is not None


def _pose_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    """Evaluated pose-bone matrices (B, 4, 4) and tails (B, 3), armature space, in data-bone order."""
    bones = obj.pose.bones
    mats = np.empty(len(bones) * 16, dtype=np.float32)
    tails = np.empty(len(bones) * 3, dtype=np.float32)
    bones.foreach_get("matrix", mats)
    bones.foreach_get("tail", tails)
    return mats.reshape(-1, 4, 4).transpose(0, 2, 1), tails.reshape(-1, 3)  # foreach_get is column-major


def read_motion(context, armature, action=None) -> MotionSample:
    """Step the scene through the baked frames and copy the armature's pose and the flail into a sample.

    The frames are the action's ``flail_frame_start`` … + ``flail_frame_count`` − 1; the impact is its
    ``flail_impact_frame``, the aimed point its ``flail_aim_point``. The scene's current frame is restored.
    """
    record = read_record(baked_action(armature) if action is None else action)
    start, count = int(record.frame_start), int(record.frame_count)
    impact = int(record.impact_frame) - start
    settings = armature.flail_strike
    rig, _ = solver_rig(armature, bone_map(settings, armature))  # a Rigify rig's ORG bones, as the solver hung them
    pose_names = [b.name for b in armature.pose.bones]
    if pose_names != list(rig.names):
        order = [pose_names.index(n) for n in rig.names]
    else:
        order = None
    weapon = weapon_from(settings)
    parts = flail_parts(armature)
    links, heads = parts["link"], parts["head"]
    has_chain = bool(links) and len(heads) == 1 and _moves(heads[0])
    scene = context.scene
    current = scene.frame_current
    mats = np.empty((count, rig.bone_count, 4, 4))
    tails = np.empty((count, rig.bone_count, 3))
    centres = np.empty((count, len(links), 3))
    head = np.empty((count, 3))
    try:
        for f in range(count):
            scene.frame_set(start + f)
            depsgraph = context.evaluated_depsgraph_get()
            m, t = _pose_arrays(armature.evaluated_get(depsgraph))
            mats[f], tails[f] = (m, t) if order is None else (m[order], t[order])
            if has_chain:
                centres[f] = [link.evaluated_get(depsgraph).matrix_world.translation[:] for link in links]
                head[f] = heads[0].evaluated_get(depsgraph).matrix_world.translation[:]
    finally:
        scene.frame_set(current)
    aim_point = record.aim_point
    return sample_from_armature(
        rig,
        world_matrix(armature),
        mats,
        tails,
        scene_fps(scene),
        {"impact": impact},
        strike_side=settings.strike_side.lower(),
        link_centres=centres if has_chain else None,
        head_positions=head if has_chain else None,
        chain_spec=chain_spec_for(weapon, len(links)) if has_chain else None,
        aim_point=None if aim_point is None else np.array(aim_point, dtype=float),
    )
