"""``mrgrid bench <target> …``: measurements that check the method against baselines.

A target registers itself in ``BENCH_TARGETS`` under its name, in one of two forms:

- ``"module:register"``: ``register(parser)`` adds the target's flags and sets
  ``func`` (a handler ``(args) -> int``) with ``parser.set_defaults``;
- ``(help, "module:add_arguments", "module:main")``: a function adding the flags and a
  handler ``main(args) -> int``.

``mrgrid`` imports each target's module to build its parser, so these modules keep
heavy imports (moderngl, bpy) inside the handler. Another step's benchmark is one more
entry (``resample``, ``bake``, …).
"""

from __future__ import annotations

import argparse
import importlib

#: Bench targets: name → "module:register" or (help, "module:add_arguments", "module:main").
BENCH_TARGETS: dict[str, str | tuple[str, str, str]] = {
    "sky": ("sky completion on the eight HDR skies bundled in bpy vs mean fill and Telea inpainting",
            "operators.complete_sky.bench:add_arguments", "operators.complete_sky.bench:main"),
    "viewer": "online_viewer.bench:register",
    "web": "online_viewer.web_bench:register",
    "package": "operators.package.bench:register",
    "resample": ("offline VDTM: seconds per grid point (6 × 512², k = 16) and FLIP/PSNR vs the nearest capture",
                 "operators.resample.bench:add_arguments", "operators.resample.bench:main"),
    "reconstruct": ("pose accuracy over demo-site seeds: centre and rotation error against the truth, GPS only and "
                    "with GCPs", "operators.reconstruct.bench:add_arguments", "operators.reconstruct.bench:main"),
    "bake": ("Cycles bake: seconds per grid point at the default quality, and the time-vs-FLIP table "
             "(vs 1024 spp) that chose the defaults", "operators.bake.bench:add_arguments", "operators.bake.bench:main"),
}


def _load(path: str):
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark (" + ", ".join(BENCH_TARGETS) + ") and print its measurements",
                       description="Run a benchmark. Targets: " + ", ".join(BENCH_TARGETS) + ".")
    targets = p.add_subparsers(dest="bench_target", metavar="TARGET")
    targets.required = True
    for name, spec in BENCH_TARGETS.items():
        if isinstance(spec, str):
            func = _load(spec)
            doc = (importlib.import_module(func.__module__).__doc__ or name).strip().split("\n")[0]
            func(targets.add_parser(name, help=doc.replace("%", "%%")))
            continue
        summary, add_args, handler = spec
        b = targets.add_parser(name, help=summary, description=summary)
        _load(add_args)(b)
        b.set_defaults(func=lambda args, handler=handler: _load(handler)(args))
