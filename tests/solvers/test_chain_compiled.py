"""The compiled substep loop (solvers.chain.compiled) gives the numpy loop's bits, rare paths included."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.chain import compiled
from solvers.chain import simulate as simulate_mod
from solvers.chain.simulate import simulate_chain, warm_up
from solvers.chain.spec import Capsules, ChainSpec
from tests.solvers.test_chain import (
    FPS,
    SPEC,
    anchor_paths,
    anchor_walking_into_a_target,
    capsules_static,
    circle,
    figure_eight,
)
from tests.solvers.test_strike_chain import aimed

FIELDS = ("positions", "velocities", "head_speed", "contact", "contact_point", "contact_normal", "contact_speed")
FIELDS += ("contact_capsule",)

needs_kernel = pytest.mark.skipif(compiled.KERNEL is None, reason="numba is not installed (FLAIL_CHAIN_KERNEL=numpy)")


def test_the_test_environment_compiles_the_kernel():
    # requirements*.txt install numba, so the suites measure what users of the release zips run
    assert compiled.numba is not None, "numba is missing: the requirements files install it"


def both_loops(*args, **kwargs) -> tuple:
    """(numpy loop's motion, compiled loop's motion, the substeps the kernel handed to the numpy loop)."""
    handed = []
    kernel = compiled.KERNEL

    def recording(s_begin, s_end, *rest):
        stop = kernel(s_begin, s_end, *rest)
        if stop < s_end:
            handed.append(stop)
        return stop

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(simulate_mod, "KERNEL", None)
        reference = simulate_chain(*args, **kwargs)
        patch.setattr(simulate_mod, "KERNEL", recording)
        fast = simulate_chain(*args, **kwargs)
    return reference, fast, handed


def assert_same_bits(reference, fast) -> None:
    for field in FIELDS:
        a, b = getattr(reference, field), getattr(fast, field)
        assert a.dtype == b.dtype and a.shape == b.shape, field
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), f"{field} differs"


def on_axis_case() -> tuple:
    """A chain hanging straight down over a vertical capsule, its anchor dropped 0.5 m in one step: the
    links land on the capsule's axis, where a push-out has no normal (the kernel's hand-over)."""
    frames = 20
    anchor = np.where((np.arange(frames) >= 10)[:, None], [0.0, 0.0, 1.0], [0.0, 0.0, 1.5])
    caps = capsules_static(frames, [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.7]], [0.05])
    return (anchor, SPEC, FPS), {"capsules": caps, "substeps": 1}


def vertical_on_ground_case() -> tuple:
    """A straight hanging chain whose anchor is lower than its length: vertical links on the ground."""
    init = np.zeros((SPEC.link_count + 1, 3))
    init[:, 2] = 0.3 - np.arange(SPEC.link_count + 1) * SPEC.segment_length
    return (np.tile([0.0, 0.0, 0.3], (30, 1)), SPEC, FPS), {"initial": init}


def armed_target_case() -> tuple:
    """The anchor starts inside a target (a step back's close opponent): contacts armed on leaving it."""
    frames = 60
    anchor = circle(5.0, frames, radius=0.4, z=1.2)
    caps = capsules_static(frames, [[0.4, 0.0, 0.6], [0.0, 0.6, 0.2]], [[0.4, 0.0, 1.6], [0.0, 0.6, 1.4]], [0.2, 0.1])
    return (anchor, SPEC, FPS), {"capsules": Capsules(caps.a, caps.b, caps.radius, np.array([True, False]))}


def batched_mixed_case() -> tuple:
    frames, c = 45, 5
    rng = np.random.default_rng(7)
    anchors = np.stack([circle(rng.uniform(2, 9), frames, radius=0.35, z=rng.uniform(0.2, 1.5)) for _ in range(c)])
    a = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.6], size=(c, 1, 3, 3)) + np.zeros((1, frames, 1, 1))
    b = a + rng.normal(scale=0.3, size=(c, 1, 3, 3))
    caps = Capsules(a=a, b=b, radius=rng.uniform(0.05, 0.15, 3), is_target=np.array([True, False, False]))
    return (anchors, SPEC, FPS), {"capsules": caps, "settle_frames": 2}


def anchor_into_target_case() -> tuple:
    """The anchor walks into a target and out: the frames it is inside go to the numpy loop's part."""
    anchor = anchor_walking_into_a_target()
    caps = capsules_static(len(anchor), [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.8]], [0.3], is_target=np.array([True]))
    return (anchor, SPEC, FPS), {"capsules": caps}


CASES = {
    "whip": lambda: ((figure_eight(9.0, 60), ChainSpec(link_count=10, joint_damping=200.0), FPS), {"substeps": 64}),
    "low swing on the ground": lambda: ((circle(6.0, 60, radius=0.4, z=0.3, vertical=True), SPEC, FPS), {}),
    "on a capsule's axis": on_axis_case,
    "vertical links on the ground": vertical_on_ground_case,
    "armed target": armed_target_case,
    "anchor walking into a target": anchor_into_target_case,
    "batched, mixed contacts, settled": batched_mixed_case,
}
RARE = {"on a capsule's axis", "vertical links on the ground"}


@needs_kernel
@pytest.mark.parametrize("name", list(CASES))
def test_compiled_loop_gives_the_numpy_loops_bits(name):
    args, kwargs = CASES[name]()
    reference, fast, handed = both_loops(*args, **kwargs)
    assert_same_bits(reference, fast)
    if name in RARE:  # the case reaches the rare path it is named for, and the numpy loop takes it over
        assert handed, "the kernel never handed a substep to the numpy loop"
    if name == "armed target":
        assert fast.contact.any()


ROOT = Path(__file__).resolve().parents[2]
BOUNDS_RUN = textwrap.dedent(
    """
    import sys
    sys.path[:0] = [sys.argv[1], sys.argv[2]]  # the fresh copy of solvers first, then the repository's tests
    from tests.solvers import test_chain_compiled as t
    for name, case in t.CASES.items():
        args, kwargs = case()
        reference, fast, _ = t.both_loops(*args, **kwargs)
        t.assert_same_bits(reference, fast)
    print("bounds ok")
    """
)


@needs_kernel
@pytest.mark.slow
def test_the_kernels_index_only_inside_their_arrays(tmp_path):
    """numba checks no index unless asked: every scene again with NUMBA_BOUNDSCHECK=1, on a fresh copy of the
    solvers (numba's cache ignores the switch, so a cached kernel would run unchecked)."""
    shutil.copytree(ROOT / "solvers", tmp_path / "solvers", ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1"}
    command = [sys.executable, "-c", BOUNDS_RUN, str(tmp_path), str(ROOT)]
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and "bounds ok" in run.stdout, run.stderr[-3000:]


@needs_kernel
@settings(max_examples=25, deadline=None)
@given(path=anchor_paths(), seed=st.integers(0, 2**32 - 1), substeps=st.integers(1, 16), joint=st.booleans())
def test_property_compiled_loop_gives_the_numpy_loops_bits(path, seed, substeps, joint):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 4))
    caps = None
    if k:
        a = rng.uniform([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0], size=(k, 3))
        caps = capsules_static(
            path.shape[0],
            a[None],
            (a + rng.normal(scale=0.3, size=(k, 3)))[None],
            rng.uniform(0.03, 0.2, size=k),
            is_target=rng.random(k) < 0.5,
        )
    spec = ChainSpec(link_count=int(rng.integers(2, 16)), joint_damping=200.0 if joint else 0.0)
    # a batch of the path and shifted copies, settled or not, all frames or the first ones
    characters = int(rng.integers(1, 4))
    anchors = np.stack([path + rng.normal(scale=0.05, size=3) * (c > 0) for c in range(characters)])
    kwargs = {"substeps": substeps, "capsules": caps, "settle_frames": int(rng.integers(0, 4))}
    if path.shape[0] > 2 and rng.random() < 0.5:
        kwargs["frames"] = int(rng.integers(1, path.shape[0]))
    reference, fast, _ = both_loops(anchors if characters > 1 else path, spec, FPS, **kwargs)
    assert_same_bits(reference, fast)


@needs_kernel
def test_warm_up_compiles_the_signatures_a_strike_then_uses():
    # the add-on warms the kernels up in the background at register: a strike after it compiles nothing new
    assert warm_up()
    kernels = (compiled.KERNEL, compiled.REACHABLE, compiled.HEAD_NEEDS_FIX, compiled.INTERVAL, compiled.FRAMES)
    counts = [len(kernel.signatures) for kernel in kernels]
    assert all(counts)
    strike, _ = aimed("side-step-back")  # body and target capsules, the ground, a target behind the anchor
    assert strike.chain is not None
    simulate_chain(circle(4.0, 10), SPEC, FPS)  # and a run without capsules
    assert [len(kernel.signatures) for kernel in kernels] == counts
