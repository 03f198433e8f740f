"""One farm task: bake a point range into a private staging folder, never into ``mr_views/``.

Run by a Dask worker (``operators.bake.farm.bake_chunk``) in its own process, with the bpy
module or a Blender binary::

    python operators/bake/blender/farm_worker.py -- --project P --stage DIR --points 0-3 [bake flags]
    blender -b --factory-startup --python-exit-code 2 --python operators/bake/blender/farm_worker.py -- ...

The point files and a private index (``DIR/views.json``, same format as the project's,
with each file's SHA-256) land in ``DIR``; the coordinator verifies them, moves the files
into ``mr_views/`` and is the only writer of ``mr_views/views.json``. The selected points
are baked even when already done (the coordinator decided). Progress goes to stderr as
``MRGRID-PROGRESS`` lines. Exit codes as ``operators/bake/blender/batch.py``: 0 done, 1 bad input,
130 cancelled, Blender's ``--python-exit-code`` for anything unexpected.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]  # this script runs before mrgrid is importable
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def build_parser():
    import argparse

    from mrgrid.options import add_options_arguments
    from operators.bake.options import BakeOptions

    p = argparse.ArgumentParser(prog="farm_worker.py --", description="bake a point range into a staging folder")
    p.add_argument("--project", required=True, help="the project folder (shared)")
    p.add_argument("--stage", required=True, type=Path, help="the staging folder for this attempt")
    add_options_arguments(p, BakeOptions)
    return p


def run(argv: list[str]) -> int:
    import signal

    import bpy

    from mrgrid.options import options_from_args, options_from_dict
    from mrgrid.progress import Progress
    from mrgrid.project import Project
    from mrgrid.views import ViewIndex
    from operators.bake.blender.render import bake_steps, open_for_bake
    from operators.bake.options import BakeOptions
    from operators.bake.plan import plan_bake

    args = build_parser().parse_args(argv)
    project = Project(args.project)
    saved = project.load().steps.get("bake", {})
    base = options_from_dict(BakeOptions, saved, source=f"{project.settings_file} (steps.bake)")
    options = options_from_args(BakeOptions, args, base=base, force=True, save_blend=False)
    plan = plan_bake(project, options, for_writing=False)
    args.stage.mkdir(parents=True, exist_ok=True)
    plan.mr = ViewIndex(args.stage, "mr", plan.grid, plan.face_size)  # private: not the project's index
    open_for_bake(project, options)
    with Progress("bake", 0, mode="lines", stream=sys.stderr) as progress:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: progress.cancel_event.set())
        for _ in bake_steps(bpy.context.scene, project, options, progress, plan):
            pass
    print(f"mrgrid farm worker: baked {sorted(plan.mr.points)} into {args.stage}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from operators.bake.blender.batch import script_main

    return script_main(run, argv)

if __name__ == "__main__":
    from operators.bake.blender.batch import exit_script

    exit_script(main())
