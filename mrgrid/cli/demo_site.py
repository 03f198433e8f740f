"""``mrgrid demo-site --size tiny|small|paper --out PROJECT``: generate the bundled demo heritage site."""

from __future__ import annotations

import argparse

from mrgrid.options import add_options_arguments, options_from_args


def register(sub: argparse._SubParsersAction) -> None:
    from operators.demo_site.options import DemoSiteOptions, Size

    p = sub.add_parser(
        "demo-site",
        help="generate the bundled synthetic heritage site (a ready project + truth/)",
        description="Generate a synthetic heritage site with Blender/Cycles, deterministic from --seed: "
        "360° captures, GPS, vehicle mask, capture time and place, survey mesh, the virtual palace "
        "(.blend + .glb) and the grid, plus truth/ (poses, meshes, HDR sky, truth scene) that the "
        "pipeline never reads. Any preset value can be changed with the flags below.",
    )
    p.add_argument("--size", default=Size.TINY.value, choices=[s.value for s in Size],
                   help="preset: tiny (tests, ~1.5 min), small (demo, 24 captures), paper (174 captures)")
    p.add_argument("--out", required=True, help="project folder to create")
    p.add_argument("--overwrite", action="store_true", help="replace an existing project in --out")
    add_options_arguments(p, DemoSiteOptions, "site options (override the preset; defaults shown are the tiny preset)")
    p.set_defaults(func=_demo_site, parser=p)


def _demo_site(args: argparse.Namespace) -> int:
    from mrgrid.progress import Progress
    from operators.demo_site import preset, run_demo_site
    from operators.demo_site.options import DemoSiteOptions

    base = preset(args.size)
    w, h = getattr(args, "opt_width", None), getattr(args, "opt_height", None)
    if w is not None and h is None:
        args.opt_height = w // 2
    elif h is not None and w is None:
        args.opt_width = 2 * h
    options = options_from_args(DemoSiteOptions, args, base=base)
    options.check(args.out)
    with Progress("demo-site", options.n_captures + 3) as progress:
        result = run_demo_site(args.out, options, progress, overwrite=args.overwrite)
    r = result.report
    print(f"wrote {result.root}: {options.n_captures} captures {options.width}×{options.height}, "
          f"{r['grid']['counts'][0]}×{r['grid']['counts'][1]}{_levels(r['grid'])} grid, capture time {r['site']['capture_time_utc']}, "
          f"in {result.seconds:.0f} s")
    return 0


def _levels(grid: dict) -> str:
    """``×2 (levels 40, 60 m)`` for a 3D grid, nothing for a 2D one."""
    levels = grid.get("levels") or []
    return f"×{len(levels)} (levels {', '.join(f'{v:g}' for v in levels)} m)" if len(levels) > 1 else ""
