"""The same strike on any CPU: aimed blows solved under other floating-point kernels agree with the default.

Each run is a subprocess (the kernels are chosen when numpy and OpenBLAS load): OpenBLAS forced to its
Prescott kernels, and numpy with its SIMD loops from AVX up switched off. Cases are from the reduced quality
grid (``scripts/quality.py``), among them the step back that landed differently on AMD and Intel before the
chain had friction in its joints.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # each kernel solves three searched blows in a new process

ROOT = Path(__file__).resolve().parents[2]
CASES = ("in_place/front+0/chest/side_swing", "in_place/right-50/head/side_swing", "step_back/front+0/hip/side_swing")
KERNELS = {
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy-no-simd": {"NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX2 FMA3 F16C AVX"},
}

SOLVE = """
import json, sys
sys.path.insert(0, "scripts")
import numpy as np
import quality as q
features = np.core._multiarray_umath.__cpu_features__
out = {"avx2": bool(features.get("AVX2")), "cases": {}}
for case in q.grid(reduced=True):
    if not case.name.startswith(tuple(sys.argv[1:])):
        continue
    strike = q.solve(q.fighter_mod.fighter_rig(), q.params_mod.Weapon(), case.target, case.params)
    out["cases"][case.name] = {
        "decision": strike.plan.decision,
        "impact": strike.impact_frame,
        "head": strike.chain.positions[strike.impact_frame, -1].tolist(),
        "quats": strike.local_quats.tolist(),
        "locations": strike.local_locations.tolist(),
        "chain": strike.chain.positions.tolist(),
    }
print(json.dumps(out))
"""


@cache
def solved(kernel: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    env.update(KERNELS.get(kernel, {}))
    run = subprocess.run(
        [sys.executable, "-c", SOLVE, *CASES], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.splitlines()[-1])


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_other_kernels_strike_the_same_blow(kernel: str) -> None:
    base, other = solved("default"), solved(kernel)
    assert sorted(base["cases"]) == sorted(other["cases"]) and len(base["cases"]) == len(CASES)
    if kernel == "numpy-no-simd":
        assert not other["avx2"]  # the switch took: numpy runs without its AVX2 loops
    for name, a in base["cases"].items():
        b = other["cases"][name]
        assert (a["decision"], a["impact"]) == (b["decision"], b["impact"]), name
        assert np.linalg.norm(np.subtract(a["head"], b["head"])) <= 1e-3, name  # m
        for key in ("quats", "locations"):  # every body key: unit quaternions and metres
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-4, err_msg=f"{name}: {key}")
        # the chain to a millimetre: when the head meets the target its chain goes slack and buckles, and
        # which way it bends is decided by rounding (measured: up to 0.7 mm, mid-chain, frames after it)
        np.testing.assert_allclose(a["chain"], b["chain"], rtol=0, atol=1e-3, err_msg=f"{name}: chain")
