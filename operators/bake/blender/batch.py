"""Batch entry for a Blender binary: ``blender -b PROJECT/project.blend --python-exit-code 2
--python operators/bake/blender/batch.py -- bake [--points 0-20] [--samples N …]``.

Only the arguments after ``--`` are read. Commands:

- ``bake``: bake the selected grid points in the open file (or, when Blender was started
  without a file, in the project's .blend or the template set up in memory); resumes;
  prints ``MRGRID-PROGRESS step=bake done=… total=… eta_s=…`` lines for farm managers;
- ``setup``: set the open file (or the template) up for the project: collections, real
  mesh, virtual models, lighting, grid markers; ``--save`` writes PROJECT/project.blend;
- ``status``: print the bake's status line.

The project is ``--project``, else the one recorded in the .blend, else the .blend's
folder. Exit codes: 0 done, 1 bad input (one line naming the file), 130 cancelled
(SIGTERM/SIGINT after the point in hand; a re-run resumes), and Blender's
``--python-exit-code`` for anything unexpected (the traceback is printed).

A Blender binary's own Python does not have mrgrid: this script puts the repository and,
when its Python version matches, the repository's ``.venv`` site-packages (or the folder
in ``MRGRID_SITE_PACKAGES``) on ``sys.path`` before importing anything of mrgrid.
"""

from __future__ import annotations

import os
import site
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]  # this script runs before mrgrid is importable


def _bootstrap_paths() -> list[str]:
    """Make mrgrid and its dependencies importable inside a Blender binary; returns what was added."""
    added = []
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
        added.append(str(REPO))
    tag = f"python{sys.version_info.major}.{sys.version_info.minor}"
    candidates = [os.environ.get("MRGRID_SITE_PACKAGES", "")]
    candidates += [str(p) for p in sorted((REPO / ".venv" / "lib").glob(f"{tag}/site-packages"))]
    for c in candidates:
        if c and Path(c).is_dir() and c not in sys.path:
            site.addsitedir(c)
            added.append(c)
    return added


def _script_argv(argv: list[str]) -> list[str]:
    return argv[argv.index("--") + 1:] if "--" in argv else []


def build_parser():
    import argparse

    from mrgrid.options import add_options_arguments
    from operators.bake.options import BakeOptions

    p = argparse.ArgumentParser(prog="blender -b FILE --python operators/bake/blender/batch.py --",
                                description="mrgrid bake in a Blender binary (see operators/bake/blender/batch.py)")
    sub = p.add_subparsers(dest="command", required=True)
    for name, help_ in (("bake", "bake the MR views of the selected grid points"),
                        ("setup", "set the scene up for the project (template, imports, lighting)"),
                        ("status", "print the bake's status")):
        c = sub.add_parser(name, help=help_)
        c.add_argument("--project", help="the project folder (default: recorded in the .blend, or its folder)")
        if name == "setup":
            c.add_argument("--reimport", action="store_true", help="import the real mesh and virtual models again")
            c.add_argument("--sun-strength", type=float, default=None,
                           help="first set-up only: the sun lamp's strength (default: the estimate in sky/sun.json; "
                                "0 = no sun)")
            c.add_argument("--save", action="store_true", help="save PROJECT/project.blend afterwards")
        else:
            add_options_arguments(c, BakeOptions)
    return p


def _project(args):
    import bpy

    from mrgrid.errors import InputError
    from mrgrid.project import Project
    from operators.bake.blender import scene as bake_scene

    if args.project:
        return Project(args.project)
    found = bake_scene.project_of_scene(bpy.context.scene)
    if found is None:
        raise InputError(bpy.data.filepath or None, "no project: pass --project PATH (the folder with project.json)")
    return found


def run(argv: list[str]) -> int:
    import signal

    import bpy

    from mrgrid.options import options_from_args, options_from_dict
    from mrgrid.progress import Progress
    from operators.bake.blender import markers
    from operators.bake.blender import render as bake_render
    from operators.bake.blender import scene as bake_scene
    from operators.bake.options import BakeOptions, blend_path
    from operators.bake.step import bake_status
    from operators.bake.sun import resolve_sun

    args = build_parser().parse_args(argv)
    project = _project(args)
    if args.command == "setup":
        if not bpy.data.filepath:
            target = project.root / "project.blend"
            if target.is_file():
                bake_scene.open_blend(target)
            else:
                bake_scene.open_template()
        sun = resolve_sun(project, BakeOptions(sun_strength=args.sun_strength))
        report = markers.setup_project(bpy.context.scene, project, args.reimport, sun.strength, sun.colour, sun.direction)
        print(f"mrgrid setup: {report}")
        if args.save:
            print(f"mrgrid setup: saved {bake_scene.save_blend(project.root / 'project.blend')}")
        return 0
    saved = project.load().steps.get("bake", {})
    base = options_from_dict(BakeOptions, saved, source=f"{project.settings_file} (steps.bake)")
    options = options_from_args(BakeOptions, args, base=base)
    if args.command == "status":
        st = bake_status(project, options)
        print(f"mrgrid bake status: {'complete' if st.complete else 'incomplete'}: {st.detail}")
        return 0 if st.complete else 3
    from mrgrid.lock import project_lock

    with project_lock(project.root, "blender -b batch.py bake"), \
            Progress("bake", 0, mode="lines", stream=sys.stderr) as progress:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: progress.cancel_event.set())
        if bpy.data.filepath:
            scene_from = bpy.data.filepath
            result = bake_render.run_bake_in_scene(bpy.context.scene, project, options, progress)
            if options.save_blend:
                bake_scene.save_blend(Path(bpy.data.filepath))
        else:
            blend = blend_path(project, options)
            scene_from = str(blend) if blend.is_file() else "the template (set up in memory, not saved)"
            result = bake_render.run_bake_headless(project, options, progress)
    from mrgrid.atomic import write_json

    write_json(project.report_path("bake"), {"step": "bake", "seconds": result.seconds, **result.report})
    print(f"mrgrid bake: baked {result.report['points_baked'] or 'nothing'} "
          f"(already done: {result.report['points_already_done'] or 'none'}) in {result.seconds:.1f} s; "
          f"scene: {scene_from}")
    return 0


def script_main(entry, argv: list[str] | None = None, cancelled_hint: str = "") -> int:
    """Run ``entry(args after --)`` as a Blender/Python script: put mrgrid on sys.path, then
    turn bad input into one line and exit 1, a cancel into exit 130 (shared by the farm worker)."""
    _bootstrap_paths()
    from mrgrid.errors import MrgridError
    from mrgrid.progress import Cancelled

    try:
        return entry(_script_argv(sys.argv if argv is None else argv))
    except MrgridError as exc:
        print(f"mrgrid: error: {exc}", file=sys.stderr)
        return 1
    except Cancelled as exc:
        print(f"mrgrid: {exc}{cancelled_hint}", file=sys.stderr)
        return 130


def main(argv: list[str] | None = None) -> int:
    return script_main(run, argv, "; finished points are kept, re-run to resume")


def exit_script(code: int) -> None:
    """End a ``blender -b --python`` script: flush, and exit only on failure (a plain return lets
    Blender finish its own shutdown)."""
    sys.stdout.flush()
    sys.stderr.flush()
    if code:
        sys.exit(code)


if __name__ == "__main__":
    exit_script(main())
