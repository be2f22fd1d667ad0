"""The add-on compiles the chain's kernels in the background when a user enables it, and waits for them."""

from __future__ import annotations

import importlib

import pytest

bpy = pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE  # noqa: E402


def test_the_warm_up_thread_compiles_the_kernels_and_unregister_waits_for_it(installed_addon):
    warm_up = importlib.import_module(f"{MODULE}.flail_addon.warm_up")
    compiled = importlib.import_module(f"{MODULE}.solvers.chain.compiled")
    if compiled.KERNEL is None:
        pytest.skip("numba is not installed: there is nothing to compile")
    assert bpy.app.background and warm_up._thread is None  # in background mode register starts nothing
    thread = warm_up.start()
    warm_up.unregister()  # as disabling the add-on does: it returns once the thread is done
    assert not thread.is_alive() and warm_up._thread is None
    kernels = (compiled.KERNEL, compiled.REACHABLE, compiled.HEAD_NEEDS_FIX, compiled.INTERVAL, compiled.FRAMES)
    assert all(kernel.signatures for kernel in kernels)
