"""Shared start-up for the command-line scripts.

Each script runs both as ``blender -b -P scripts/X.py -- ARGS`` and as ``python scripts/X.py ARGS``
with the ``bpy`` module. This loads the repository as the package ``flail_strike`` (the extension's
id) so that scripts use the same code an installed copy runs, and returns the script's own arguments.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "flail_strike"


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
    import bpy

    package = load_package()
    if not hasattr(bpy.types, "FLAIL_PT_main"):
        package.register()
    return package
