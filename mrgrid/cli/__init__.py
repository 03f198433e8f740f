"""One module per ``mrgrid`` sub-command; each exposes ``register(subparsers)``.

A command module adds its parser with ``subparsers.add_parser(name, help=...)`` and
``parser.set_defaults(func=handler)``; ``handler(args) -> int`` returns the exit code.
Command modules import their heavy dependencies inside the handler, so ``mrgrid --help``
stays fast and works without bpy, pycolmap or moderngl.
"""

#: The command modules, in the order ``mrgrid --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "mrgrid.commands.demo",
    "mrgrid.commands.init",
    "mrgrid.commands.run",
    "mrgrid.commands.steps",
    "mrgrid.commands.validate",
    "mrgrid.commands.info",
    "mrgrid.commands.demo_site",
    "mrgrid.commands.render",
    "mrgrid.commands.bench",
    "mrgrid.commands.farm",
    "mrgrid.commands.evaluate",
)
