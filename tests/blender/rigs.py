"""Rigs this project did not make, built from code for the Blender tests: a Mixamo-convention skeleton, the
same skeleton through Blender's own glTF and FBX exporters and importers (FBX also in centimetres, Y-up),
and Blender's Rigify human metarig."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import addon_utils
import bpy
from mathutils import Matrix, Vector

from solvers.scene import bone_maps
from solvers.scene.fighter_rig import FIGHTER_ROLES, fighter_bones

PREFIX = "mixamorig1:"


def select_only(obj) -> None:
    """``obj`` alone selected and active, as a user clicking it leaves it."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def mixamo_rig(prefix: str = PREFIX, renamed: dict[str, str] | None = None) -> bpy.types.Object:
    """The fighter's skeleton with Mixamo's names (``prefix``), no weapon sockets, and Mixamo's extra bones
    (fingers, HeadTop_End); ``renamed`` changes some names after that."""
    name_of = {FIGHTER_ROLES[r]: prefix + n.removeprefix("mixamorig:") for r, n in bone_maps.MIXAMO.items()}
    name_of.update(renamed or {})
    armature = bpy.data.objects.new("Character", bpy.data.armatures.new("Character"))
    bpy.context.scene.collection.objects.link(armature)
    select_only(armature)
    bpy.ops.object.mode_set(mode="EDIT")
    bones = armature.data.edit_bones
    for spec in fighter_bones():
        if spec.name.startswith("weapon_"):
            continue
        bone = bones.new(name_of.get(spec.name, spec.name))
        bone.head, bone.tail = Vector(spec.head), Vector(spec.tail)
        bone.align_roll(Vector(spec.z_hint))
        if spec.parent:
            bone.parent = bones[name_of.get(spec.parent, spec.parent)]
    for side, hand in (("Left", "hand_l"), ("Right", "hand_r")):
        parent = bones[name_of[hand]]
        for finger in ("Thumb", "Index", "Middle"):
            for k in (1, 2, 3):
                extra = bones.new(f"{prefix}{side}Hand{finger}{k}")
                extra.head = parent.tail + Vector((0.0, 0.0, -0.01 * k))
                extra.tail = extra.head + Vector((0.0, 0.0, -0.01))
                extra.parent = parent
    top = bones.new(f"{prefix}HeadTop_End")
    top.head, top.tail = bones[name_of["head"]].tail, bones[name_of["head"]].tail + Vector((0.0, 0.0, 0.05))
    top.parent = bones[name_of["head"]]
    bpy.ops.object.mode_set(mode="OBJECT")
    return armature


Y_UP_CENTIMETRES = Matrix.Rotation(math.radians(90.0), 4, "X") @ Matrix.Scale(0.01, 4)


def transform_bones(armature, matrix: Matrix) -> None:
    """Move the rest pose by ``matrix`` (armature space), in Edit Mode: in Object Mode the pose would keep
    the old rest, and the FBX exporter writes that one."""
    select_only(armature)
    bpy.ops.object.mode_set(mode="EDIT")
    armature.data.transform(matrix)
    bpy.ops.object.mode_set(mode="OBJECT")


def store_y_up_in_centimetres(armature) -> None:
    """The same skeleton in the same place, stored as an FBX from a centimetre, Y-up scene imports: the bones
    in centimetres with +Y up, the object turned 90° about X at scale 0.01."""
    transform_bones(armature, Y_UP_CENTIMETRES.inverted())
    armature.matrix_world = Y_UP_CENTIMETRES @ armature.matrix_world
    bpy.context.view_layer.update()


def to_centimetre_units(armature) -> None:
    """Make the armature look like an FBX from Unreal: bones in centimetres, object scale 0.01 (the bake
    and the quality read-back tests both place one so)."""
    select_only(armature)
    armature.scale = (100.0, 100.0, 100.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    armature.scale = (0.01, 0.01, 0.01)
    bpy.context.view_layer.update()


def export_selected(armature, path: Path) -> None:
    """``armature`` alone, through Blender's own exporter for ``path``'s suffix (.glb or .fbx)."""
    select_only(armature)
    if path.suffix == ".glb":
        result = bpy.ops.export_scene.gltf(filepath=str(path), use_selection=True)
    else:
        result = bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True)
    assert result == {"FINISHED"} and path.exists(), path


MIXAMO_FILES = {"mixamo_gltf": "mixamo.glb", "mixamo_fbx": "mixamo.fbx", "mixamo_fbx_cm": "mixamo_cm.fbx"}


def write_mixamo_files(folder: Path) -> None:
    """The Mixamo skeleton through Blender's glTF and FBX exporters, and through FBX from centimetres; then
    each file through Blender's importer, saved alone in a .blend (:data:`MIXAMO_FILES`' names)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    armature = mixamo_rig()
    export_selected(armature, folder / MIXAMO_FILES["mixamo_gltf"])
    export_selected(armature, folder / MIXAMO_FILES["mixamo_fbx"])
    store_y_up_in_centimetres(armature)
    export_selected(armature, folder / MIXAMO_FILES["mixamo_fbx_cm"])
    for name, file in MIXAMO_FILES.items():
        bpy.ops.wm.read_homefile(use_empty=True)
        import_armature(folder / file)
        bpy.ops.wm.save_as_mainfile(filepath=str(imported_blend(folder, name)))


def imported_blend(folder: Path, name: str) -> Path:
    return folder / f"imported_{name}.blend"


def mixamo_imports_from_another_session(folder: Path) -> dict[str, Path]:
    """:func:`write_mixamo_files` run by a Blender session of its own, as a user's files come from elsewhere:
    the .blend each import was saved in, by rig name.

    It also keeps the exporters and importers out of a test worker that has run hundreds of tests: Blender
    4.2's glTF exporter crashed there twice in some twenty runs, and its importer once, each in its
    ``window.scene`` assignment, and never in a fresh session."""
    root = Path(__file__).resolve().parents[2]
    main = "import bpy, runpy; runpy.run_module('tests.blender.rigs', run_name='__main__')"  # bpy: addon_utils
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(folder / "home"))  # its own, as a user's other session
    command = [sys.executable, "-c", main, str(folder)]
    run = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"writing the Mixamo files failed ({run.returncode}):\n{run.stderr[-3000:]}"
    return {name: imported_blend(folder, name) for name in MIXAMO_FILES}


def appended_armature(path: Path) -> bpy.types.Object:
    """The armature saved in ``path``, with its children, appended into the current scene. The file's other
    objects come along unlinked, as the importer left them (the glTF importer's bone-shape sphere)."""
    with bpy.data.libraries.load(str(path), link=False) as (source, loaded):
        loaded.objects = list(source.objects)
    (armature,) = [o for o in loaded.objects if o.type == "ARMATURE"]
    for obj in (armature, *armature.children_recursive):
        bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.update()  # matrix_world is evaluated, not stored
    return armature


def import_armature(path: Path) -> bpy.types.Object:
    """The armature Blender's own importer makes of ``path`` (.glb or .fbx), with its default settings."""
    before = set(bpy.data.objects)
    if path.suffix == ".glb":
        result = bpy.ops.import_scene.gltf(filepath=str(path))
    else:
        result = bpy.ops.import_scene.fbx(filepath=str(path))
    assert result == {"FINISHED"}, path
    (armature,) = [o for o in set(bpy.data.objects) - before if o.type == "ARMATURE"]
    return armature


@contextlib.contextmanager
def rigify_enabled() -> Iterator[None]:
    """The rigify add-on enabled for the block only."""
    addon_utils.enable("rigify", default_set=True)
    try:
        yield
    finally:
        addon_utils.disable("rigify", default_set=True)


def add_rigify_metarig() -> bpy.types.Object:
    """Blender's Rigify human metarig (rigify enabled), in Object Mode."""
    bpy.ops.object.armature_human_metarig_add()
    bpy.ops.object.mode_set(mode="OBJECT")
    return bpy.context.view_layer.objects.active


def generated_rigify_rig() -> bpy.types.Object:
    """The rig Rigify generates from its human metarig (rigify enabled), the metarig deleted: what an
    animator who rigs with Rigify animates (706 bones: controls, MCH, ORG and DEF)."""
    metarig = add_rigify_metarig()
    assert bpy.ops.pose.rigify_generate() == {"FINISHED"}
    generated = bpy.context.view_layer.objects.active
    assert generated != metarig
    bpy.data.objects.remove(metarig)
    bpy.ops.object.mode_set(mode="OBJECT")
    return generated


if __name__ == "__main__":
    write_mixamo_files(Path(sys.argv[1]))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # past Blender 4.2's crash at exit after a glTF export (scripts/_bootstrap.py, exit_with)
