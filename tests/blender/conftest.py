"""Blender-side fixtures: the extension built into a zip, installed and enabled the way a user's is."""

from __future__ import annotations

from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE, build_extension_zip  # noqa: E402
from tests.blender.rigs import add_rigify_metarig, rigify_enabled  # noqa: E402


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    return build_extension_zip(tmp_path_factory.mktemp("ext-build"))


@pytest.fixture(scope="session")
def installed_addon(extension_zip):
    """Install the built zip into the (temporary) user repository and enable it; disable at the end,
    since a process that exits with add-on classes registered crashes on Blender 4.2."""
    if not hasattr(bpy.types, "FLAIL_PT_main"):
        result = bpy.ops.extensions.package_install_files(
            filepath=str(extension_zip), repo="user_default", enable_on_install=True
        )
        assert result == {"FINISHED"}
    assert "add_fighter" in dir(bpy.ops.flail) and hasattr(bpy.types, "FLAIL_PT_main")
    yield MODULE
    bpy.ops.preferences.addon_disable(module=MODULE)


@pytest.fixture
def empty_scene(installed_addon):
    """A fresh empty scene for each test (the add-on stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene


@pytest.fixture
def rigify_metarig(empty_scene):
    """Blender's Rigify human metarig (a rig this project did not design), in Object Mode; the rigify
    add-on is enabled for the test only."""
    with rigify_enabled():
        yield add_rigify_metarig()
