"""A fighter brought in from a library, the way studios bring characters into shots, bakes through its
library override: into a local action, with the override's flail (never the linked one as well).

Each test writes a library .blend holding the built-in fighter, links its collection into a fresh file
and overrides it (or not) as a user would.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE  # noqa: E402


def addon_module(name: str):
    return importlib.import_module(f"{MODULE}.flail_addon.{name}")


@pytest.fixture
def library(empty_scene, tmp_path):
    """A .blend holding one built-in fighter in its collection 'Fighter'; the session is left empty."""
    return save_library(tmp_path)


def save_library(tmp_path, as_earlier_versions: bool = False):
    """Add the built-in fighter, save it as a library and empty the session; ``as_earlier_versions``
    takes off the marks earlier versions did not write (the pointer to the fighter, the built sizes)."""
    assert bpy.ops.flail.add_fighter() == {"FINISHED"}
    if as_earlier_versions:
        ownership, fighter = addon_module("ownership"), addon_module("fighter")
        for obj in bpy.data.objects:
            for key in (ownership.OWNER, *fighter.BUILT_SIZES.values()):
                if key in obj:
                    del obj[key]
    path = tmp_path / "fighter_library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


def link_fighter(path) -> bpy.types.Collection:
    """Link the library's fighter collection into the scene, as File ▸ Link does."""
    with bpy.data.libraries.load(str(path), link=True) as (_, linked):
        linked.collections = ["Fighter"]
    collection = linked.collections[0]
    bpy.context.scene.collection.children.link(collection)
    return collection


def override(collection, fully_editable: bool) -> None:
    """Object ▸ Library Override ▸ Make on the linked collection (the override takes its place)."""
    scene, view_layer = bpy.context.scene, bpy.context.view_layer
    collection.override_hierarchy_create(scene, view_layer, do_fully_editable=fully_editable)
    scene.collection.children.unlink(collection)
    view_layer.update()  # the view layer's objects are stale until then (and crash when touched)


def override_as_the_viewport_does(path) -> None:
    """Link the fighter as a collection instance, select it and Object ▸ Library Override ▸ Make: Blender
    makes the armature an editable override and everything else (the flail) system overrides."""
    bpy.ops.wm.link(
        filepath=f"{path}/Collection/Fighter",
        directory=f"{path}/Collection/",
        filename="Fighter",
        instance_collections=True,
    )
    (instance,) = bpy.context.scene.objects
    make_active(instance)
    assert bpy.ops.object.make_override_library() == {"FINISHED"}


def local_armature() -> bpy.types.Object:
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.library is None]
    return armature


def make_active(obj) -> None:
    view_layer = bpy.context.view_layer
    for other in view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    view_layer.objects.active = obj


def bake_and_check_override(armature) -> None:
    """Bake on the override: a local action, no new objects, the override's head where the solver put it."""
    make_active(armature)
    objects = len(bpy.data.objects)
    strike, _, _ = addon_module("bake").solve_strike(bpy.context, armature)
    frame_start = bpy.context.scene.frame_current
    assert bpy.ops.flail.bake_strike() == {"FINISHED"}
    assert len(bpy.data.objects) == objects  # the override's flail, not a new one
    action = armature.animation_data.action
    assert action.library is None and action.override_library is None
    parts = addon_module("ownership").flail_parts(armature)
    (head,) = parts["head"]
    assert head.library is None and head.override_library is not None
    assert len(parts["link"]) == 10 and all(link.library is None for link in parts["link"])
    impact = addon_module("bake").impact_index(strike)
    bpy.context.scene.frame_set(frame_start + impact)
    assert np.linalg.norm(np.array(head.matrix_world.translation) - strike.chain.positions[impact, -1]) < 1e-3


def test_a_fully_editable_override_bakes_with_its_own_flail(library):
    override(link_fighter(library), fully_editable=True)
    armature = local_armature()
    assert armature.override_library is not None and armature.data.library is not None  # data still linked
    bake_and_check_override(armature)


def test_an_override_with_its_armature_data_overridden_too_bakes(library):
    override(link_fighter(library), fully_editable=True)
    armature = local_armature()
    armature.data.override_create(remap_local_usages=True)
    assert armature.data.library is None and armature.data.override_library is not None
    bake_and_check_override(armature)


def test_the_viewport_override_bakes_its_system_overridden_flail(library):
    override_as_the_viewport_does(library)
    armature = local_armature()
    parts = addon_module("ownership").flail_parts(armature)
    assert parts["head"][0].override_library.is_system_override  # Blender made only the armature editable
    bake_and_check_override(armature)
    assert not parts["head"][0].override_library.is_system_override  # made editable to keep its keys


def test_a_failed_bake_on_the_viewport_override_leaves_its_flail_system_overridden(library, monkeypatch):
    override_as_the_viewport_does(library)
    armature = local_armature()
    (head,) = addon_module("ownership").flail_parts(armature)["head"]
    make_active(armature)

    def broken_record(*args, **kwargs):
        raise RuntimeError("the disk is on fire")

    monkeypatch.setattr(addon_module("bake"), "_record", broken_record)
    with pytest.raises(RuntimeError, match="disk is on fire"):
        bpy.ops.flail.bake_strike()
    assert head.override_library.is_system_override
    assert armature.animation_data is None or armature.animation_data.action is None


def test_an_override_keeps_its_flail_through_save_and_reload(library, tmp_path):
    override(link_fighter(library), fully_editable=True)
    armature = local_armature()
    bake_and_check_override(armature)
    shot = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(shot))
    bpy.ops.wm.open_mainfile(filepath=str(shot))
    armature = local_armature()
    ownership = addon_module("ownership")
    (head,) = ownership.flail_parts(armature)["head"]
    assert head.library is None and ownership.owner_of(head) == armature
    assert head[ownership.OWNER] == armature  # the pointer itself came through (it is overridable)
    # The add-on's settings are library-overridable: the override keeps its own target through the reload
    # (without the flag Blender would take back the linked one, which no scene evaluates).
    (target,) = [o for o in bpy.data.objects if o.get("flail_role") == "target" and o.library is None]
    assert armature.flail_strike.target == target
    bake_and_check_override(armature)


def test_a_part_pointing_into_the_library_belongs_to_the_override_beside_it(library):
    """Overrides of files from before the pointer was overridable: Blender takes the part's pointer back
    from the library on reload, so it names the linked fighter; it still belongs to the override."""
    override(link_fighter(library), fully_editable=True)
    armature = local_armature()
    ownership = addon_module("ownership")
    linked_armature = armature.override_library.reference
    for obj in bpy.data.objects:
        if obj.library is None and ownership.OWNER in obj:
            obj[ownership.OWNER] = linked_armature
    parts = ownership.flail_parts(armature)
    assert len(parts["head"]) == 1 and parts["head"][0].library is None
    assert ownership.flail_parts(linked_armature)["head"][0].library is not None  # the linked one's own


def test_an_override_of_a_library_from_an_earlier_version_bakes(empty_scene, tmp_path):
    """Its parts name their fighter by name only, and record no sizes."""
    override_as_the_viewport_does(save_library(tmp_path, as_earlier_versions=True))
    armature = local_armature()
    assert addon_module("ownership").OWNER not in addon_module("ownership").flail_parts(armature)["head"][0]
    bake_and_check_override(armature)


def test_a_linked_fighter_is_refused_with_how_to_override_it(library):
    link_fighter(library)
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    make_active(armature)
    before = (len(bpy.data.objects), len(bpy.data.actions))
    with pytest.raises(RuntimeError, match=r"linked from the library .* Library Override ▸ Make"):
        bpy.ops.flail.bake_strike()
    assert (len(bpy.data.objects), len(bpy.data.actions)) == before


def test_a_system_overridden_fighter_is_refused_with_how_to_make_it_editable(library):
    override(link_fighter(library), fully_editable=False)
    armature = local_armature()
    assert armature.override_library.is_system_override
    make_active(armature)
    with pytest.raises(RuntimeError, match="not editable: in the Outliner"):
        bpy.ops.flail.bake_strike()
