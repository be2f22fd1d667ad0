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

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

if "BLENDER_USER_RESOURCES" not in os.environ or "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="flail-blender-user-")


# Property tests draw the same examples on every run and machine, so CI's verdict is the code's, not the
# draw's (HYPOTHESIS_PROFILE=explore draws fresh ones, to hunt for new failures by hand). Hypothesis also
# draws some values from the constants in the project's modules imported so far, so another selection of
# test files can draw other examples: a case found that way belongs in the test's @example list.
settings.register_profile("reproducible", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "reproducible"))


def _group(item: pytest.Item) -> str:
    mark = item.get_closest_marker("xdist_group")
    return str(mark.args[0] if mark.args else mark.kwargs.get("name", "default"))


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config, items):
    """Work units for ``./dev test`` (``--dist loadgroup --no-loadscope-reorder``): a test file is one unit
    (its Blender session and module fixtures stay on one worker) unless its tests name an ``xdist_group``
    (test_strike_chain.py gives each aimed blow its own). Units holding a ``slow`` test go first, so the long ones
    run while the short ones are left to fill both workers up to the end, instead of one long unit
    starting last."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    slow = {_group(item) for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: _group(item) not in slow)  # stable: each unit keeps its own order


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
