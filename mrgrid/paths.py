"""Where mrgrid's own files are, and the full names of its modules, wherever it is installed.

In a checkout (or an editable install) ``ROOT`` is the repository root, the folder that
holds the ``mrgrid`` and ``operators`` packages and ``blend_templates/``. Inside the packaged
Blender extension the same packages are vendored under the add-on's own namespace
(``bl_ext.<repo>.mrgrid._vendor``, see ``blender_addon/build.py``), so that no top-level
``operators`` package can clash with another add-on's; there ``ROOT`` is that vendor
folder and ``PREFIX`` the namespace. Code that imports a module by its name (the step
registry, the bench registry) goes through ``module``.
"""

from __future__ import annotations

from pathlib import Path

#: The folder that holds the ``mrgrid`` and ``operators`` packages.
ROOT = Path(__file__).resolve().parents[1]
#: ``""`` in a checkout; ``"bl_ext.user_default.mrgrid._vendor."`` (or similar) when vendored.
PREFIX = __name__[: -len("mrgrid.paths")]
#: The start-up scene of a new project's ``.blend`` (collections, world nodes, camera).
BLEND_TEMPLATE = ROOT / "blend_templates" / "mrgrid_template.blend"


def module(name: str) -> str:
    """The importable name of the repository module ``name`` (e.g. ``operators.bake``)."""
    return PREFIX + name
