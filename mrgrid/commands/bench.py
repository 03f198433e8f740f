"""``mrgrid bench NAME [options]``: measurements that check the method against baselines.

Each benchmark is one row of ``BENCHES`` (name, help, and the import paths of a function
adding its flags and of its handler), imported only when it runs, so ``mrgrid --help``
stays fast and another benchmark (``viewer``) is one more row.
"""

from __future__ import annotations

import argparse
import importlib

#: (name, one-line help, "module:add_arguments(parser)", "module:handler(args) -> int").
BENCHES: tuple[tuple[str, str, str, str], ...] = (
    (
        "sky",
        "sky completion on the eight HDR skies bundled in bpy vs mean fill and Telea inpainting",
        "operators.sky.bench:add_arguments",
        "operators.sky.bench:main",
    ),
)


def _load(path: str):
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark (sky, …) and print its measurements")
    benches = p.add_subparsers(dest="bench", metavar="NAME")
    benches.required = True
    for name, summary, add_args, handler in BENCHES:
        b = benches.add_parser(name, help=summary, description=summary)
        _load(add_args)(b)
        b.set_defaults(func=lambda args, handler=handler: _load(handler)(args))
