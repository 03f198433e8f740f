"""``mrgrid farm bake PROJECT --scheduler tcp://HOST:PORT`` or ``--local N``: the bake on Dask.

See ``operators.bake.farm`` and docs/farm.md. Dask is imported inside the handler (the viewer
installs without it); the flags are the bake's options plus the farm's.
"""

from __future__ import annotations

import argparse

from mrgrid.options import add_options_arguments, options_from_args
from mrgrid.progress import Progress
from mrgrid.project import Project


def register(sub: argparse._SubParsersAction) -> None:
    from operators.bake.farm_task import FarmOptions
    from operators.bake.options import BakeOptions

    p = sub.add_parser("farm", help="run a step on a Dask distributed cluster (bake)",
                       description="Run the bake sharded over a Dask cluster (docs/farm.md).")
    farm_sub = p.add_subparsers(dest="farm_command", metavar="STEP", required=True)
    b = farm_sub.add_parser("bake", help="bake the MR views on a Dask cluster; resumable, fault tolerant",
                            description="One Dask task per chunk of grid points; each runs a batch bake in its own "
                            "process; only this coordinator writes mr_views/views.json. Re-run to resume.")
    b.add_argument("project", help="the project folder (on storage every worker sees at the same path)")
    b.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
    add_options_arguments(b, FarmOptions, "farm options")
    add_options_arguments(b, BakeOptions, "bake options")
    b.set_defaults(func=_farm_bake)


def _farm_bake(args: argparse.Namespace) -> int:
    import logging

    from mrgrid.steps import step
    from operators.bake.farm import run_farm_bake
    from operators.bake.farm_task import FarmOptions
    from operators.bake.options import BakeOptions

    if not logging.getLogger().isEnabledFor(logging.DEBUG):
        logging.getLogger("distributed").setLevel(logging.WARNING)
    project = Project(args.project)
    base = step("bake").options_for(project)
    options = options_from_args(BakeOptions, args, base=base)
    farm = options_from_args(FarmOptions, args)
    with Progress("farm-bake", 0, mode=args.progress) as prog:
        result = run_farm_bake(project, options, farm, prog)
    r = result.report
    print(f"mrgrid farm bake: baked {r['points_baked'] or 'nothing'}; already done: {r['points_already_done'] or 'none'}"
          f"; failed: {r['points_failed'] or 'none'} in {result.seconds:.1f} s")
    if r["points_rejected"]:
        print(f"  staged files that failed verification (not recorded; re-run to bake them): {r['points_rejected']}")
    for name, why in r["failed_tasks"].items():
        print(f"  failed {name}: {why}")
    return 3 if r["failed_tasks"] or r["points_rejected"] else 0
