"""``mrgrid status PROJECT``: each step's state (complete, or what it would redo and why) and who
holds the project, without running or locking anything."""

from __future__ import annotations

import argparse

from mrgrid import steps
from mrgrid.errors import InputError
from mrgrid.project import Project


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("status", help="each pipeline step's state and why (reads only; takes no lock)",
                       description="Say, for every pipeline step in order, whether it is complete or what it "
                                   "would redo and why (what `mrgrid run` would do), and who holds the project.")
    p.add_argument("project", help="the project folder (with project.json)")
    p.set_defaults(func=_status)


def _status(args: argparse.Namespace) -> int:
    from mrgrid.lock import LOCK_FILE, describe, read_holder

    project = Project(args.project)
    project.load()  # a clear error naming project.json when it is not a project
    holder = read_holder(project.root / LOCK_FILE)
    print(f"project {project.root}: " + (f"in use by {describe(holder)}" if holder else "not in use"))
    for info in steps.STEPS:
        if not info.available():
            print(f"{info.name:14s} unavailable  needs {', '.join(info.needs)}")
            continue
        try:
            st = info.load("status")(project, info.options_for(project))
        except InputError as exc:
            print(f"{info.name:14s} to do        inputs not ready: {exc}")
            continue
        print(f"{info.name:14s} {'complete' if st.complete else 'to do':12s} {st.detail}")
    return 0
