"""The extension zip, built and validated with Blender's own tooling, installs, enables and disables."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile

import pytest

pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE, run_blender_ext  # noqa: E402

CYCLE = textwrap.dedent(
    """
    import json, sys
    import bpy, addon_utils

    def registered():
        return {
            "panel": hasattr(bpy.types, "FLAIL_PT_main"),
            "add_fighter": hasattr(bpy.types, "FLAIL_OT_add_fighter"),
            "settings_type": any(c.__name__ == "FLAIL_PG_settings" and c.is_registered
                                 for c in bpy.types.PropertyGroup.__subclasses__()),
            "settings_on_object": hasattr(bpy.types.Object, "flail_strike"),
        }

    before = registered()
    result = bpy.ops.extensions.package_install_files(
        filepath=sys.argv[1], repo="user_default", enable_on_install=True)
    enabled = addon_utils.check(sys.argv[2])[1]
    after_install = registered()
    bpy.ops.preferences.addon_disable(module=sys.argv[2])
    after_disable = registered()
    print("RESULT" + json.dumps({"install": sorted(result), "enabled": enabled, "before": before,
                                 "after_install": after_install, "after_disable": after_disable}))
    """
)


def test_zip_holds_the_extension_and_nothing_else(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "flail_addon/__init__.py" in names and "solvers/rig.py" in names
    leaked = [
        n for n in names if n.startswith(("tests/", "scripts/", "docs/", "solvers/bench/", ".")) or "__pycache__" in n
    ]
    assert leaked == []


def test_zip_validates(extension_zip):
    result = run_blender_ext("validate", str(extension_zip))
    assert result.returncode == 0, result.stdout + result.stderr


def test_install_enable_disable_in_a_fresh_blender(extension_zip, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run(
        [sys.executable, "-c", CYCLE, str(extension_zip), MODULE],
        capture_output=True,
        text=True,
        timeout=180,
        env=env,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT")]
    assert lines, proc.stdout + proc.stderr
    report = json.loads(lines[-1][len("RESULT") :])
    assert report["install"] == ["FINISHED"]
    assert report["enabled"]
    assert not any(report["before"].values())
    assert all(report["after_install"].values()), report
    assert not any(report["after_disable"].values()), report
    assert (tmp_path / "user").exists()
