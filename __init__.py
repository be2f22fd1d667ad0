"""Flail Strike: a Blender extension. This file only registers the add-on in ``flail_addon``.

The import happens inside the functions so that importing the package (as pytest does when it collects
the solver tests) never needs Blender.
"""


def register() -> None:
    from .flail_addon import register as register_addon

    register_addon()


def unregister() -> None:
    from .flail_addon import unregister as unregister_addon

    unregister_addon()
