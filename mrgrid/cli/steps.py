"""``mrgrid <step> PROJECT [options]``: one command per registered pipeline step.

The flags are derived from the step's options dataclass (``mrgrid.options``), so the
CLI cannot drift from what the Blender panel and ``blender -b`` use.
"""

from __future__ import annotations

import argparse

from mrgrid import steps
from mrgrid.errors import MrgridError
from mrgrid.options import add_options_arguments, options_from_args
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepInfo, run_step


def register(sub: argparse._SubParsersAction) -> None:
    for info in steps.STEPS:  # read at call time: tests swap the registry
        text = info.summary.replace("%", "%%")  # argparse treats help as a format string
        p = sub.add_parser(info.name, help=text, description=text)
        p.add_argument("project", help="the project folder")
        p.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
        try:
            options_cls = info.load("options")
        except ImportError as exc:  # one broken or missing step must not break the whole CLI
            p.set_defaults(func=lambda args, info=info, exc=exc: _unavailable(info, exc))
            continue
        p.add_argument("--dry-run", action="store_true",
                       help="say whether the step would run and what it would redo (and why), and stop")
        add_options_arguments(p, options_cls)
        p.set_defaults(func=lambda args, info=info: _run_one(info, args))


def _unavailable(info: StepInfo, exc: ImportError) -> int:
    raise MrgridError(f"{info.name} is not available in this installation ({exc})")


def _run_one(info: StepInfo, args: argparse.Namespace) -> int:
    project = Project(args.project)
    opts = options_from_args(info.load("options"), args, base=info.options_for(project))
    if args.dry_run:
        st = info.load("status")(project, opts)
        print(f"{info.name}: {'nothing to do' if st.complete else 'would run'}: {st.detail}")
        return 0
    with Progress(info.name, 0, mode=args.progress) as prog:
        result = run_step(info, project, opts, prog)
    print(f"{info.name}: done in {result.seconds:.1f} s")
    return 0
