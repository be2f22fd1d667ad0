"""The Blender side of Flail Strike: settings, operators and the sidebar panel."""

from __future__ import annotations

from . import chain_operators, live_preview, operators, properties, ui, warm_up

_modules = (warm_up, properties, live_preview, operators, chain_operators, ui)


def register() -> None:
    for module in _modules:
        module.register()


def unregister() -> None:
    for module in reversed(_modules):
        module.unregister()
