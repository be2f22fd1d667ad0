"""Test set-up shared by the solver and the Blender-side tests.

Blender reads BLENDER_USER_RESOURCES when ``bpy`` is first imported, so it is pointed at a temporary
folder here, before any test module can import ``bpy``: tests never touch a real user configuration.
"""

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

if "BLENDER_USER_RESOURCES" not in os.environ:
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="flail-blender-user-")
