"""The same strike on any CPU: aimed blows solved under other floating-point kernels agree with the default.

Each run is a subprocess (the kernels are chosen when numpy, OpenBLAS and numba load): OpenBLAS forced to
its Prescott kernels, numpy with its SIMD loops from AVX up switched off, the chain's compiled substeps
built for a generic x86-64 CPU (no AVX), and the numpy loop in their place; the last two give the same bits.
The blows: cases from the reduced quality grid (``solvers.bench.quality_grid``, among them the step
back that landed differently on AMD and Intel under the search planner before issue 14), and a blow in
place, an overhead, a lunge and a close step back.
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

pytestmark = pytest.mark.slow  # each kernel solves seven aimed blows in a new process

ROOT = Path(__file__).resolve().parents[2]
CASES = ("in_place/front+0/chest/side_swing", "in_place/right-50/head/side_swing", "step_back/front+0/hip/side_swing")
KERNELS = {
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy-no-simd": {"NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX2 FMA3 F16C AVX"},
    # the chain's compiled substeps built for a CPU without AVX, and the numpy loop in their place
    "numba-generic-cpu": {"NUMBA_CPU_NAME": "generic"},
    "numpy-chain-loop": {"FLAIL_CHAIN_KERNEL": "numpy"},
}
EXACT = {"numba-generic-cpu", "numpy-chain-loop"}  # the same IEEE operations in the same order: the same bits

RECORD = """
import json, sys
import numpy as np
import numba
from solvers.chain import compiled
out = {"avx2": bool(np.core._multiarray_umath.__cpu_features__.get("AVX2")), "cases": {}}
out["compiled"], out["numba_cpu"] = compiled.KERNEL is not None, numba.config.CPU_NAME
def record(name, strike):
    out["cases"][name] = {
        "decision": strike.plan.decision,
        "impact": strike.impact_frame,
        "head": strike.chain.positions[strike.impact_frame, -1].tolist(),
        "quats": strike.local_quats.tolist(),
        "locations": strike.local_locations.tolist(),
        "chain": strike.chain.positions.tolist(),
    }
"""  # what each subprocess prints: its blows' decisions, impacts, heads and keys, as JSON
HEAD_FIRST_CASES = {  # a side swing in place, an overhead to the left, a lunge, a step back (a target too close)
    "front": ((0.0, -1.5, 0.0), {}),
    "overhead_left": ((1.0, -1.0, 0.0), {"strike_type": "overhead"}),
    "lunge": ((0.0, -2.2, 0.0), {}),
    "step_back": ((0.0, -0.75, 0.0), {}),
}
SOLVE = (
    RECORD
    + """
from solvers.bench.quality_grid import grid, solve
from solvers.scene.fighter_rig import fighter_rig
from solvers.footwork import strike_footwork
from solvers.head_first import plan_head_first_strike
from solvers.params import StrikeParams, Target, Weapon
from solvers.request import StrikeRequest
for case in grid(reduced=True):
    if case.name.startswith(tuple(sys.argv[2:])):
        record(case.name, solve(fighter_rig(), Weapon(), case.target, case.params))
for name, (position, params) in json.loads(sys.argv[1]).items():
    target, strike_params = Target(position=tuple(position)), StrikeParams(**params)
    request = StrikeRequest(fighter_rig(), Weapon(), target, np.eye(4), strike_params, strike_footwork)
    record(name, plan_head_first_strike(request))
print(json.dumps(out))
"""
)


@cache
def solved(kernel: str) -> dict:
    switches = {name for switch in KERNELS.values() for name in switch}
    env = {k: v for k, v in os.environ.items() if k not in switches}
    env.update(KERNELS.get(kernel, {}))
    env["PYTHONPATH"] = str(ROOT)
    run = subprocess.run(
        [sys.executable, "-c", SOLVE, json.dumps(HEAD_FIRST_CASES), *CASES],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.splitlines()[-1])


def assert_same_blows(base: dict, other: dict, kernel: str) -> None:
    """The same decision and impact frame, the head at the impact within 1 mm, and every key within 1e-4
    (unit quaternions and metres): the body's and the chain's, over every frame."""
    if kernel == "numpy-no-simd":
        assert not other["avx2"]  # the switch took: numpy runs without its AVX2 loops
    assert base["compiled"] and other["compiled"] == (kernel != "numpy-chain-loop")  # the switches took
    assert (other["numba_cpu"] == "generic") == (kernel == "numba-generic-cpu")
    for name, a in base["cases"].items():
        b = other["cases"][name]
        assert (a["decision"], a["impact"]) == (b["decision"], b["impact"]), name
        assert np.linalg.norm(np.subtract(a["head"], b["head"])) <= 1e-3, name  # m
        for key in ("quats", "locations", "chain"):
            np.testing.assert_allclose(
                a[key], b[key], rtol=0, atol=0 if kernel in EXACT else 1e-4, err_msg=f"{name}: {key}"
            )


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_other_kernels_strike_the_same_blow(kernel: str) -> None:
    base, other = solved("default"), solved(kernel)
    assert sorted(base["cases"]) == sorted(other["cases"]) and len(base["cases"]) == len(CASES) + len(HEAD_FIRST_CASES)
    assert {"in_place", "lunge", "step_back"} <= {a["decision"] for a in base["cases"].values()}
    # every key, the chain's too, over every frame: under the chain's 1 ms step a close step back's slack
    # chain differed by 27 mm after the impact under Prescott; at 0.5 ms (measured) 6e-10 m, the body keys
    # 3e-12, and with numpy's AVX loops off every number is the same
    assert_same_blows(base, other, kernel)
