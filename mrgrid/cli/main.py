"""The ``mrgrid`` command line.

Conventions shared by every sub-command: ``--help`` everywhere; ``-v``/``-q`` or
``--log-level``; progress bars on a terminal and parseable progress lines elsewhere;
on bad input exit 1 with a one-line error naming the file and what is wrong (the
traceback only with ``--debug``); exit 2 for a bad command line; 130 on Ctrl-C
(outputs written so far stay valid; re-running resumes).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from mrgrid import __version__
from mrgrid.errors import MrgridError
from mrgrid.progress import Cancelled

log = logging.getLogger("mrgrid")

#: The command modules, in the order ``mrgrid --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "mrgrid.cli.demo",
    "mrgrid.cli.init",
    "mrgrid.cli.run",
    "mrgrid.cli.status",
    "mrgrid.cli.steps",
    "mrgrid.cli.validate",
    "mrgrid.cli.info",
    "mrgrid.cli.demo_site",
    "mrgrid.cli.render",
    "mrgrid.cli.web",
    "mrgrid.cli.bench",
    "mrgrid.cli.farm",
    "mrgrid.cli.evaluate",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mrgrid",
        description="Mixed-reality world exploration by image-based rendering on a grid of viewpoints.",
    )
    parser.add_argument("--version", action="version", version=f"mrgrid {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser.add_argument(
        "--log-level", choices=["debug", "info", "warning", "error"], help="set the log level explicitly"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _log_level(args: argparse.Namespace) -> int:
    if args.log_level:
        return getattr(logging, args.log_level.upper())
    if args.debug or args.verbose >= 2:
        return logging.DEBUG
    if args.quiet:
        return logging.WARNING
    return logging.INFO


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=_log_level(args), format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        return int(args.func(args) or 0)
    except (MrgridError, Cancelled) as exc:
        if args.debug:
            raise
        print(f"mrgrid: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mrgrid: interrupted; finished outputs are kept, re-run to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - one line for the user, traceback with --debug
        if args.debug:
            raise
        print(f"mrgrid: internal error: {type(exc).__name__}: {exc} (re-run with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
