"""Test set-up shared by the solver and the Blender-side tests.

Blender reads BLENDER_USER_RESOURCES when ``bpy`` is first imported, so it is pointed at a temporary
folder here, before any test module can import ``bpy``: tests never touch a real user configuration. Each
pytest-xdist worker gets a folder of its own (it would otherwise inherit the controller's), so workers never
install the extension into the same place at once.
"""

import os
import sys
import tempfile
from pathlib import Path

from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

if "BLENDER_USER_RESOURCES" not in os.environ or "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="flail-blender-user-")


# Property tests draw the same examples on every run and machine, so CI's verdict is the code's, not the
# draw's (HYPOTHESIS_PROFILE=explore draws fresh ones, to hunt for new failures by hand).
settings.register_profile("reproducible", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "reproducible"))

_exit_status = 0


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


def pytest_unconfigure(config):
    """Leave without the interpreter's teardown once Blender is loaded: Blender 4.2 as a module crashes
    at exit after some of its own add-ons (the glTF exporter) were imported, which would turn a green
    run red after pytest has already reported it."""
    if "bpy" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status)
