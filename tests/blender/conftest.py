"""Blender-side fixtures: the extension built into a zip, installed and enabled the way a user's is."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
MODULE = "bl_ext.user_default.flail_strike"


def blender_ext_cli() -> Path:
    """The command line behind ``blender --command extension``, shipped inside the bpy wheel."""
    return Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def valid_tags_file() -> Path:
    return Path(bpy.utils.system_resource("SCRIPTS")) / "modules" / "_bpy_internal" / "extensions" / "tags.py"


def run_blender_ext(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(blender_ext_cli()), *args], capture_output=True, text=True, timeout=120
    )


def build_extension_zip(out_dir: Path) -> Path:
    result = run_blender_ext(
        "build", "--source-dir", str(ROOT), "--output-dir", str(out_dir), "--valid-tags", str(valid_tags_file())
    )
    assert result.returncode == 0, result.stdout + result.stderr
    zips = sorted(out_dir.glob("flail_strike-*.zip"))
    assert len(zips) == 1, zips
    return zips[0]


def addon_enabled() -> bool:
    import addon_utils

    return MODULE in {mod.__name__ for mod in addon_utils.modules() if addon_utils.check(mod.__name__)[1]}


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
    assert hasattr(bpy.ops.flail, "add_fighter") and hasattr(bpy.types, "FLAIL_PT_main")
    yield MODULE
    bpy.ops.preferences.addon_disable(module=MODULE)


@pytest.fixture
def empty_scene(installed_addon):
    """A fresh empty scene for each test (the add-on stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene
