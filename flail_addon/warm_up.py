"""The chain solver's compiled kernels made ready in the background as soon as the add-on is enabled.

numba compiles them on their first call (some 10 s after an install; later sessions load its cache), and
that first call would otherwise be the user's first bake. The thread holds no Blender data. Unregister
(disabling, updating or removing the extension) waits for it, so the extension's files and numba's cache
beside them are never replaced half-way through a compile. In background mode (scripts, batches) nothing is
started: the first bake follows at once, and the compile would only compete with it.
"""

from __future__ import annotations

import threading

import bpy

from ..solvers.chain.simulate import warm_up

_thread: threading.Thread | None = None


def start() -> threading.Thread:
    """Compile (or load) the kernels on a thread of their own; :func:`unregister` waits for it."""
    global _thread
    _thread = threading.Thread(target=warm_up, name="flail-warm-up", daemon=True)
    _thread.start()
    return _thread


def register() -> None:
    if not bpy.app.background:
        start()


def unregister() -> None:
    global _thread
    if _thread is not None:
        _thread.join()
        _thread = None
