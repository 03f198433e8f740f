"""``mrgrid evaluate PROJECT``: reference renders, the grid-size study, baselines, one report.

See ``operators.evaluate`` and docs/evaluate.md. Needs a demo project (its ``truth/``
holds the reference scene); runs the pipeline first where steps are incomplete, and
resumes: cached references and finished study steps are reused.
"""

from __future__ import annotations

import argparse

from mrgrid.options import add_options_arguments, options_from_args


def register(sub: argparse._SubParsersAction) -> None:
    from operators.evaluate.options import EvaluateOptions

    p = sub.add_parser(
        "evaluate",
        help="measure the method against Cycles references: grid-size study, baselines, Tables I–III (report.json)",
        description="Render Cycles references of M viewpoints (downward and horizontal), the viewer's images of "
        "the same views at each grid spacing and for the baselines, and write FLIP/PSNR/SSIM per region, stage "
        "times, viewer fps and data amounts to PROJECT/evaluation/report.json and report.md (docs/evaluate.md).",
    )
    p.add_argument("project", help="a demo project folder (made by `mrgrid demo-site` or `mrgrid demo`)")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
    add_options_arguments(p, EvaluateOptions, "evaluation options")
    p.set_defaults(func=_evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    from mrgrid.progress import Progress
    from mrgrid.project import Project
    from operators.evaluate.options import EvaluateOptions
    from operators.evaluate.run import run_evaluate

    options = options_from_args(EvaluateOptions, args)
    project = Project(args.project)
    with Progress("evaluate", 0, mode=args.progress) as prog:
        ev = run_evaluate(project, options, prog)
    print(f"mrgrid evaluate: {len(ev.views)} views, {len(ev.grids)} grid spacings; report: {ev.out / 'report.md'}")
    from mrgrid.jsonio import read_json

    r = read_json(ev.out / "report.json")
    for row in r["grid_study"]:
        print(f"  {row['spacing_m']:6g} m  FLIP {row['flip_mean']:.4f}  PSNR {row['psnr_db']:.2f} dB")
    for label, row in r["baselines"].items():
        print(f"  {label:14s} FLIP {row['flip_mean']:.4f}  PSNR {row['psnr_db']:.2f} dB")
    return 0
