"""The README's main job (`./dev demo` runs scripts/demo.py): it writes the .blend, the MP4, the onion-skin
still and the report, and the .blend reopens with the strike in it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.slow  # every test here waits on a bake in a new Blender or a module-wide one

ROOT = Path(__file__).resolve().parents[2]


def test_the_demo_writes_every_file_it_promises(tmp_path):
    out, home = tmp_path / "out", tmp_path / "home"
    home.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(home))
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(out), "--resolution", "160x90"],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=str(home),
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    names = ("flail_demo.blend", "flail_demo.mp4", "flail_demo_onion.png", "flail_demo_report.json")
    for name in names:
        assert (out / name).stat().st_size > 0, name
    (entry,) = json.loads((out / "flail_demo_report.json").read_text())
    assert entry["decision"] == "in_place" and "error" not in entry
    check = (
        f"import bpy; bpy.ops.wm.open_mainfile(filepath={str(out / 'flail_demo.blend')!r}); "
        "print('ACTIONS', sorted(a.name for a in bpy.data.actions if 'flail_decision' in a))"
    )
    reopened = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120, env=env)
    assert f"ACTIONS ['{entry['action']}']" in reopened.stdout, reopened.stdout[-2000:]
