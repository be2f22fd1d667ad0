"""The one start-up the command-line scripts share.

Each script runs both as ``blender -b -P scripts/X.py -- ARGS`` and as ``python scripts/X.py ARGS``
with the ``bpy`` module, and starts with the same two lines::

    sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
    import _bootstrap  # noqa: E402

Importing this loads the repository as the package ``flail_strike`` (the extension's id), so that every
script then imports the code an installed copy runs in one style, ``from flail_strike.solvers.x import
y`` and ``from flail_strike.flail_addon.x import y``: one copy of each module, whether the script solves
alone or drives the add-on. It also gives the script its own arguments and its exit.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "flail_strike"


class UsageError(Exception):
    """Bad command line (or batch file, or an output that can never be written): nothing is done, exit 2."""


def script_args() -> list[str]:
    """The arguments meant for the script: after ``--`` under Blender, else everything after argv[0]."""
    argv = sys.argv
    if "--" in argv:
        return argv[argv.index("--") + 1 :]
    if Path(argv[0]).name.startswith("blender"):
        return []
    return argv[1:]


def load_package():
    """Import the repository as ``flail_strike`` (once) and return it."""
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    spec = importlib.util.spec_from_file_location(PACKAGE, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    spec.loader.exec_module(module)
    return module


def register_addon():
    """Register the add-on from this checkout unless an installed copy is already registered."""
    import bpy  # only the Blender-side scripts need it, and only once they run

    package = load_package()
    if not hasattr(bpy.types, "FLAIL_PT_main"):
        package.register()
    return package


@contextlib.contextmanager
def addon_registered() -> Iterator[ModuleType]:
    """The add-on registered for the block (``register_addon``) and unregistered after it if the block
    registered it: Blender 4.2 crashes at exit with add-on classes registered."""
    import bpy  # only the Blender-side scripts need it, and only once they run

    registered_here = not hasattr(bpy.types, "FLAIL_PT_main")
    package = register_addon()
    try:
        yield package
    finally:
        if registered_here:
            package.unregister()


def exit_with(code: int) -> None:
    """Exit with ``code``. Blender 4.2 as a Python module crashes after Python has shut down (a class
    registered by Python freed in a static destructor) once the glTF exporter's modules were imported,
    turning a finished run into a segfault; there the process ends at once, everything written and
    flushed. Blender itself, and the 5.0 module, exit normally."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and not bpy.app.binary_path and bpy.app.version < (5, 0, 0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


load_package()
