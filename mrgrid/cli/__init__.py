"""The ``mrgrid`` command line: ``main`` (in ``main.py``) and one module per sub-command.

Each command module exposes ``register(subparsers)``.

A command module adds its parser with ``subparsers.add_parser(name, help=...)`` and
``parser.set_defaults(func=handler)``; ``handler(args) -> int`` returns the exit code.
Command modules import their heavy dependencies inside the handler, so ``mrgrid --help``
stays fast and works without bpy, pycolmap or moderngl.
"""

from mrgrid.cli.main import main

__all__ = ["main"]
