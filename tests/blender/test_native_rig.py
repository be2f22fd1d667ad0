"""bench_aim measures the aimed strike against Blender's own Bake Action of the same frames, in the same run,
of an IK rig driven along the same hand path (how closely it follows it is printed: it has no footwork and
its spine hardly turns)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("bpy")

from tests.blender.test_batch_bake import run_script  # noqa: E402


@pytest.mark.slow
def test_bench_aim_prints_the_ratio_to_bake_action_of_a_rig_driven_on_the_same_path(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--kinds", "side_swing", "--shares", "0.5", "--angles", "0", "--heights", "0.9:"]
    proc = run_script("bench_aim.py", [*args, "--no-smooth", "--repeats", "1", "--json", str(out)], tmp_path / "home")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Bake Action" in proc.stdout
    single = json.loads(out.read_text())["single"]
    assert single["bake_action_s"] > 0.0
    assert single["over_bake_action"] == pytest.approx(single["median_s"] / single["bake_action_s"])
    off = single["native_hand_off_path_m"]
    assert 0.0 <= off["median"] <= off["max"] < 1.0  # the rig stands where the strike does and reaches after it
