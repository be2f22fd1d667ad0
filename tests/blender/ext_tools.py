"""Blender's extension tooling, as the tests drive it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import bpy

ROOT = Path(__file__).resolve().parents[2]
MODULE = "bl_ext.user_default.flail_strike"


def blender_ext_cli() -> Path:
    """The command line behind ``blender --command extension``, shipped inside the bpy wheel."""
    return Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def valid_tags_file() -> Path:
    return Path(bpy.utils.system_resource("SCRIPTS")) / "modules" / "_bpy_internal" / "extensions" / "tags.py"


def run_blender_ext(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(blender_ext_cli()), *args], capture_output=True, text=True, timeout=120)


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
