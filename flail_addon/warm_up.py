"""The chain solver's compiled kernels made ready in the background as soon as the add-on is enabled.

numba compiles them on their first call (some 10 s after an install; later sessions load its cache), and
that first call would otherwise be the user's first bake. The thread holds no Blender data; unregister
waits for it, so Blender never exits with numba half-way through a compile.
"""

from __future__ import annotations

import threading

from ..solvers.chain.simulate import warm_up

_thread: threading.Thread | None = None


def register() -> None:
    global _thread
    _thread = threading.Thread(target=warm_up, name="flail-warm-up", daemon=True)
    _thread.start()


def unregister() -> None:
    global _thread
    if _thread is not None:
        _thread.join()
        _thread = None
