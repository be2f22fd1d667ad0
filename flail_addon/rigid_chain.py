"""The flail as Blender rigid bodies: a kinematic handle, active links and head, joined by point constraints.

The alternative to the add-on's own chain solver: slower and less exact, but the chain then collides
with the user's other rigid bodies. Everything made here is marked as the fighter's (``ownership``), so
building again replaces only our parts and the user's own rigid bodies are never touched.

Choices (measured on the built-in fighter, see tests/blender/test_rigid_chain.py):

- Links are BOX shapes. Blender's CAPSULE and CYLINDER shapes lie along the object's local Z, but a link's
  long axis is its local Y, so a capsule would stand across the chain; the box is the link's own bounding
  block (every primitive shape is centred on the origin, as the link mesh is), the cheapest and steadiest
  shape in Bullet, and neighbours never touch it anyway (their collisions are disabled). CONVEX_HULL would
  round the corners slightly better at a higher cost per contact.
- The handle is a CONVEX_HULL: its mesh starts 3 cm behind its origin, and a primitive shape, centred on
  the origin, would stick out behind the grip by a handle length.
- The head is a SPHERE: Blender sizes it from the bounding box, which takes in the spikes; so be it.
- Collision margins are set to half a millimetre: Blender's default of 4 cm is as long as a link.
- The head's centre is the chain's end, so the head's sphere overlaps the links next to it at rest;
  those pairs get an extra GENERIC constraint with no limits whose only job is to disable their collisions.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import bpy
import numpy as np
from mathutils import Matrix, Quaternion, Vector

from ..solvers.params import Weapon
from ..solvers.scene import meshes
from . import keys, ownership

CONSTRAINT_ROLE = "chain_constraint"
COLLECTION_ROLE = "chain_constraints"
BAKE_ROLE = "rigid_bake"
BAKE_TAG = "flail_rigid_bake"  # on bake actions of earlier versions: the armature's name
STASH = "flail_stashed_action"  # on a link or head: the action it had before the rigid chain took over

# Substeps per frame and solver iterations. Substeps close the joints far more than iterations do, and
# the cost per frame grows with their product; the gaps and costs measured for each are in the tests.
QUALITY = {"LOW": (10, 10), "MEDIUM": (30, 30), "HIGH": (100, 100)}
LINK_MASS = Weapon().link_mass  # kg, the Weapon default, where the fighter gives none; lighter links stretch more
MARGIN = 0.0005  # m


def chain_bodies(armature: bpy.types.Object) -> tuple[bpy.types.Object, list[bpy.types.Object], bpy.types.Object]:
    """The handle, the links in chain order and the head of the fighter ``armature``, or a ValueError
    saying why they cannot be simulated: the flail is not whole (``ownership.complete_flail``), or a
    part that should move freely is parented."""
    parts = ownership.complete_flail(armature)
    (handle,), links, (head,) = parts["handle"], parts["link"], parts["head"]
    for obj in [*links, head]:
        if obj.parent is not None:
            raise ValueError(f"{obj.name} is parented: a simulated rigid body must not be")
    return handle, links, head


def _built_size(armature: bpy.types.Object, handle: bpy.types.Object, name: str) -> float:
    """A flail dimension as the flail was built (recorded on its handle), else as the settings say."""
    built = ownership.built_size(handle, name)
    return built if built is not None else _weapon_size(armature, name)


def _weapon_size(armature: bpy.types.Object, name: str) -> float:
    """A flail dimension: from the fighter's settings where they hold it, else its custom property."""
    settings = getattr(armature, "flail_strike", None)
    value = getattr(settings, name, None) if settings is not None else None
    value = armature.get(f"flail_{name}", 0.0) if value is None else value
    return float(value)


def _constraint_objects(armature: bpy.types.Object) -> list[bpy.types.Object]:
    return ownership.owned(armature, (CONSTRAINT_ROLE,))


def _is_bake(action: bpy.types.Action | None) -> bool:
    """Whether ``action`` is one our rigid-body bake made (for any fighter)."""
    return action is not None and (action.get(ownership.ROLE) == BAKE_ROLE or BAKE_TAG in action)


def bake_actions(armature: bpy.types.Object) -> list[bpy.types.Action]:
    """The actions our bake made for this fighter's links and head."""
    ours = (a for a in bpy.data.actions if _is_bake(a))
    return [a for a in ours if ownership.owner_of(a, legacy_key=BAKE_TAG) == armature]


def _prefix(armature: bpy.types.Object) -> str:
    return armature.name.removesuffix("_Armature")


def _as_active(context, obj: bpy.types.Object) -> None:
    """Rigid-body operators ignore context overrides: they act on the view layer's active object."""
    view_layer = context.view_layer
    for other in context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    view_layer.objects.active = obj


def _ensure_world(context, quality: str, frame_start: int, frame_end: int) -> bpy.types.RigidBodyWorld:
    """The scene's rigid-body world, made if missing; its quality and frame range are the scene's own, so
    they apply to the user's bodies too."""
    scene = context.scene
    if scene.rigidbody_world is None:
        bpy.ops.rigidbody.world_add()
    world = scene.rigidbody_world
    if world.collection is None:
        world.collection = bpy.data.collections.new("RigidBodyWorld")
    if world.constraints is None:
        world.constraints = bpy.data.collections.new("RigidBodyConstraints")
    world.enabled = True
    world.substeps_per_frame, world.solver_iterations = QUALITY[quality]
    # Blender builds the simulation on the cache's second frame, taking the kinematic handle where it is
    # then: starting the cache a frame early builds it with the handle at the strike's first frame, where
    # the chain was hung from it, so the joints start closed.
    world.point_cache.frame_start = frame_start - 1
    world.point_cache.frame_end = frame_end
    return world


def _ensure_body(context, world, obj: bpy.types.Object, shape: str, mass: float, kinematic: bool) -> None:
    if obj.rigid_body is None or obj.name not in world.collection.objects:
        _as_active(context, obj)
        bpy.ops.rigidbody.object_add(type="ACTIVE")
    body = obj.rigid_body
    body.type = "ACTIVE"
    body.enabled = True
    body.kinematic = kinematic
    body.collision_shape = shape
    body.mass = mass
    body.use_margin = True
    body.collision_margin = MARGIN
    body.use_deactivation = False


def _chain_collection(context, armature: bpy.types.Object) -> bpy.types.Collection:
    for collection in ownership.owned(armature, (COLLECTION_ROLE,), bpy.data.collections):
        return collection
    collection = bpy.data.collections.new(f"{_prefix(armature)}_ChainConstraints")
    ownership.mark(collection, armature, COLLECTION_ROLE)
    parent = armature.users_collection[0] if armature.users_collection else context.scene.collection
    parent.children.link(collection)
    return collection


def _add_constraint(
    context,
    collection: bpy.types.Collection,
    armature: bpy.types.Object,
    index: int,
    kind: str,
    first: bpy.types.Object,
    second: bpy.types.Object,
    pivot: Vector,
) -> bpy.types.Object:
    """An empty at ``pivot`` holding a constraint between two consecutive bodies, tagged as ours."""
    name = f"{_prefix(armature)}_Chain{'Joint' if kind == 'POINT' else 'NoCollision'}_{index:02d}"
    empty = bpy.data.objects.new(name, None)
    empty.empty_display_type = "SPHERE" if kind == "POINT" else "PLAIN_AXES"
    empty.empty_display_size = 0.006
    empty.location = pivot
    collection.objects.link(empty)
    ownership.mark(empty, armature, CONSTRAINT_ROLE, index)
    _as_active(context, empty)
    bpy.ops.rigidbody.constraint_add(type=kind)
    constraint = empty.rigid_body_constraint
    constraint.object1 = first
    constraint.object2 = second
    constraint.disable_collisions = True
    # Where the joint sits on each body, to measure how far the simulation lets it open.
    empty["flail_pivot_1"] = list(first.matrix_world.inverted() @ pivot)
    empty["flail_pivot_2"] = list(second.matrix_world.inverted() @ pivot)
    return empty


def _stash_animation(obj: bpy.types.Object) -> None:
    """Put aside (with a fake user) an action the link or head had, so the simulation decides alone."""
    animation = obj.animation_data
    if animation is None or animation.action is None:
        return
    action = animation.action
    if not _is_bake(action):
        action.use_fake_user = True
        obj[STASH] = action.name
    animation.action = None


def _remove_constraints(context, armature: bpy.types.Object) -> None:
    """Take our constraints out of the simulation before deleting their empties: Blender 4.2 crashes
    stepping a world whose constraint objects were only deleted."""
    for empty in _constraint_objects(armature):
        if empty.rigid_body_constraint is not None:
            _as_active(context, empty)
            bpy.ops.rigidbody.constraint_remove()
        bpy.data.objects.remove(empty)


def build_rigid_chain(
    context,
    armature: bpy.types.Object,
    quality: str = "MEDIUM",
    frame_start: int | None = None,
    frame_end: int | None = None,
    link_mass: float | None = None,
) -> dict:
    """Make the fighter's flail a rigid-body chain simulated over ``frame_start..frame_end`` (the scene's
    range by default). The chain starts hanging straight down from where the handle is at the start frame.
    ``link_mass`` defaults to the fighter's setting."""
    if quality not in QUALITY:
        raise ValueError(f"quality must be one of {', '.join(QUALITY)}, not {quality!r}")
    if context.mode != "OBJECT":
        raise RuntimeError("switch to Object Mode to build the rigid-body chain")
    scene = context.scene
    frame_start = scene.frame_start if frame_start is None else int(frame_start)
    frame_end = scene.frame_end if frame_end is None else int(frame_end)
    if frame_end <= frame_start:
        raise ValueError(f"frame_end ({frame_end}) must come after frame_start ({frame_start})")
    handle, links, head = chain_bodies(armature)
    handle_length = _built_size(armature, handle, "handle_length")
    chain_length = _built_size(armature, handle, "chain_length")
    if handle_length <= 0 or chain_length <= 0:
        raise ValueError(f"{armature.name} has no handle or chain length")
    link_mass = link_mass or _weapon_size(armature, "link_mass") or LINK_MASS

    view_layer = context.view_layer
    # By name: the active object may be one of our constraint empties, which are about to be replaced.
    active = view_layer.objects.active.name if view_layer.objects.active else ""
    selected = {o.name for o in context.selected_objects}
    current_frame = scene.frame_current
    if bake_actions(armature):
        free_rigid_chain_bake(context, armature)
    _remove_constraints(context, armature)
    scene.frame_set(frame_start)

    # Hang the chain from the handle's tip where the handle is at the start frame.
    grip = handle.matrix_world
    layout = meshes.flail_rest_layout(
        np.array(grip.translation), np.array(grip.to_3x3()), handle_length, chain_length, len(links)
    )
    for link, centre, rotation in zip(links, layout.link_centres, layout.link_rotations, strict=True):
        _stash_animation(link)
        link.rotation_mode = "QUATERNION"
        link.matrix_world = Matrix.Translation(centre) @ Matrix(rotation.tolist()).to_4x4()
    _stash_animation(head)
    head.rotation_mode = "QUATERNION"
    head.matrix_world = Matrix.Translation(layout.head_centre)
    view_layer.update()

    world = _ensure_world(context, quality, frame_start, frame_end)
    _ensure_body(context, world, handle, "CONVEX_HULL", 1.0, kinematic=True)
    for link in links:
        _ensure_body(context, world, link, "BOX", link_mass, kinematic=False)
    _ensure_body(context, world, head, "SPHERE", float(head.get(ownership.HEAD_MASS, 1.0)), kinematic=False)

    collection = _chain_collection(context, armature)
    bodies = [handle, *links, head]
    segment = chain_length / len(links)
    half = segment / 2
    pivots = [Vector(layout.handle_tip)] + [link.matrix_world @ Vector((0.0, half, 0.0)) for link in links]
    constraints = [
        _add_constraint(context, collection, armature, k, "POINT", bodies[k], bodies[k + 1], pivots[k])
        for k in range(len(bodies) - 1)
    ]
    head_reach = max(head.dimensions) / 2 + MARGIN
    link_reach = Vector(links[0].dimensions).length / 2 + MARGIN
    centre = head.matrix_world.translation
    for link in links[:-1]:
        if (link.matrix_world.translation - centre).length < head_reach + link_reach:
            index = len(constraints)
            constraints.append(_add_constraint(context, collection, armature, index, "GENERIC", link, head, centre))

    armature["flail_rigid_quality"] = quality
    armature[ownership.RIGID_FRAMES] = (frame_start, frame_end)
    armature[ownership.RIGID_SEGMENT] = segment
    for obj in view_layer.objects:
        obj.select_set(obj.name in selected)
    view_layer.objects.active = bpy.data.objects.get(active)
    scene.frame_set(current_frame)
    substeps, iterations = QUALITY[quality]
    return {
        "world": world,
        "bodies": bodies,
        "constraints": constraints,
        "joints": constraints[: len(bodies) - 1],
        "collection": collection,
        "substeps": substeps,
        "iterations": iterations,
        "frame_start": frame_start,
        "frame_end": frame_end,
    }


def joint_gaps(armature: bpy.types.Object) -> list[float]:
    """How far apart, now, the two bodies' ends are at each point joint (metres, from the handle down)."""
    gaps = []
    for empty in _constraint_objects(armature):
        constraint = empty.rigid_body_constraint
        if constraint is None or constraint.type != "POINT":
            continue
        first = constraint.object1.matrix_world @ Vector(empty["flail_pivot_1"])
        second = constraint.object2.matrix_world @ Vector(empty["flail_pivot_2"])
        gaps.append((first - second).length)
    return gaps


def bake_rigid_chain(context, armature: bpy.types.Object, progress: Callable[[int], None] | None = None) -> dict:
    """Simulate the chain frame by frame from the cache's start, key every link's and the head's world
    transform into a new action, then take them out of the simulation so that the keys drive them.
    Frames already in the cache (from a playback) are baked as they were shown, and cost almost nothing:
    ``ms_per_frame`` is what this bake took, not always what simulating costs."""
    handle, links, head = chain_bodies(armature)
    scene = context.scene
    world = scene.rigidbody_world
    moving = [*links, head]
    if world is None or not _constraint_objects(armature) or any(o.rigid_body is None for o in moving):
        raise ValueError(f"build the rigid-body chain of {armature.name} first")
    if bake_actions(armature):
        free_rigid_chain_bake(context, armature)
    world.enabled = True
    frame_start, frame_end = armature.get(ownership.RIGID_FRAMES, (0, 0))
    cache = world.point_cache
    if cache.frame_start != frame_start - 1 or cache.frame_end < frame_end:
        raise ValueError(f"the rigid-body cache no longer spans frames {frame_start}-{frame_end}: build again")
    frames = np.arange(frame_start, frame_end + 1)
    current_frame = scene.frame_current
    scene.frame_set(cache.frame_start)

    locations = np.zeros((len(moving), len(frames), 3))
    quats = np.zeros((len(moving), len(frames), 4))
    matrices = np.zeros((len(moving), len(frames), 4, 4))
    gaps = np.zeros(len(frames))
    started = time.perf_counter()
    for f, frame in enumerate(frames):
        scene.frame_set(int(frame))  # in order: each frame steps the simulation from the one before
        for b, obj in enumerate(moving):
            world_matrix = obj.matrix_world
            # Reading the scene: Blender's own float32 split of its matrix, so the keys are what it showed
            # (solvers.rotation_modes' quats_from_matrices + continuous_hemisphere move them by up to 1e-6).
            location, rotation, _ = world_matrix.decompose()
            if f:
                rotation.make_compatible(Quaternion(quats[b, f - 1]))
            locations[b, f], quats[b, f], matrices[b, f] = location, rotation, world_matrix
        gaps[f] = max(joint_gaps(armature))
        if progress is not None:
            progress(f + 1)
    seconds = time.perf_counter() - started

    actions = []
    for b, obj in enumerate(moving):
        # The simulation moved only the evaluated copy: this is still where the chain was hung.
        obj["flail_rigid_start"] = [v for row in obj.matrix_basis for v in row]
        animation = obj.animation_data or obj.animation_data_create()
        action = bpy.data.actions.new(f"{obj.name}_RigidBake")
        ownership.mark(action, armature, BAKE_ROLE)
        animation.action = action
        obj.rotation_mode = "QUATERNION"
        keys.write_channels(action, obj, keys.object_channels(frames.astype(float), locations[b], quats[b]))
        # Animated: the keys move it, and it still pushes the user's bodies. (A disabled body would not
        # do: Blender still copies the simulation's stale transform onto it after the cache's start.)
        obj.rigid_body.kinematic = True
        actions.append(action)
    scene.frame_set(current_frame)
    return {
        "actions": actions,
        "frames": frames,
        "matrices": {obj.name: matrices[b] for b, obj in enumerate(moving)},
        "max_gap_per_frame": gaps,
        "max_gap": float(gaps.max()),
        "ms_per_frame": 1000.0 * seconds / len(frames),
    }


def free_rigid_chain_bake(context, armature: bpy.types.Object) -> dict:
    """Back to the live simulation: unassign and delete our bake actions, put each part back where it
    hung when the bake began, and let the simulation move it again."""
    _, links, head = chain_bodies(armature)
    baked = bake_actions(armature)
    for obj in [*links, head]:
        animation = obj.animation_data
        if animation is not None and _is_bake(animation.action):
            animation.action = None
        start = obj.get("flail_rigid_start")
        if start is not None:
            obj.matrix_basis = Matrix([start[i : i + 4] for i in range(0, 16, 4)])
            del obj["flail_rigid_start"]
        if obj.rigid_body is not None:
            obj.rigid_body.kinematic = False
    removed = []
    for action in baked:
        removed.append(action.name)
        bpy.data.actions.remove(action)
    context.view_layer.update()
    return {"removed": removed}
