"""mrgrid's Blender extension: set up a project, import the real and virtual worlds, light,
preview and bake the MR views at every grid point, export for the online viewer.

Blender 4.2+ extension (``blender_manifest.toml``); the panel is in the 3D viewport's
sidebar, tab "mrgrid". The work is done by the ``mrgrid`` and ``operators`` packages
(vendored under the add-on's own namespace when the extension is built, see
``docs/blender-addon.md``); this
package only adapts them to Blender: ``props`` (PropertyGroups derived from the step
options), ``common`` (what the operators share), ``operators`` and ``bake_operator``
(the operators), ``ui`` (the panels).
"""

from __future__ import annotations

import importlib

_MODULES = ("props", "operators", "bake_operator", "ui")


def _modules():
    return [importlib.import_module(f"{__name__}.{m}") for m in _MODULES]


def register() -> None:
    for mod in _modules():
        mod.register()


def unregister() -> None:
    for mod in reversed(_modules()):
        mod.unregister()
