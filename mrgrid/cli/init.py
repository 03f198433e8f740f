"""``mrgrid init PROJECT``: create a project folder with its layout and project.json."""

from __future__ import annotations

import argparse

from mrgrid.grid import GridSpec
from mrgrid.project import Project, ProjectSettings, Site


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "init",
        help="create a project folder (layout + project.json)",
        description="Create a project folder with the documented layout and a project.json "
        "holding the site origin, capture time and grid. Refuses to replace an existing "
        "project.json unless --overwrite.",
    )
    p.add_argument("project", help="folder to create")
    p.add_argument("--name", default="", help="project name (default: the folder name)")
    p.add_argument("--lat", type=float, required=True, help="site origin latitude, degrees (WGS84)")
    p.add_argument("--lon", type=float, required=True, help="site origin longitude, degrees (WGS84)")
    p.add_argument("--height", type=float, default=0.0, help="site origin ellipsoidal height, metres")
    p.add_argument("--time", dest="capture_time", help="capture time, ISO 8601 UTC (e.g. 2026-05-01T02:30:00Z)")
    p.add_argument("--size", type=float, nargs=2, default=(400.0, 400.0), metavar=("X_M", "Y_M"),
                   help="grid extent in metres, centred on the origin (default 400 400)")
    p.add_argument("--spacing", type=float, default=20.0, help="grid spacing in metres (default 20)")
    p.add_argument("--altitude", type=float, nargs="+", default=[50.0],
                   help="grid altitude(s) in metres; several values make a 3D grid (default 50)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing project.json")
    p.set_defaults(func=_init, parser=p)


def _init(args: argparse.Namespace) -> int:
    if args.spacing <= 0 or min(args.size) < 0:
        args.parser.error("--spacing must be > 0 and --size ≥ 0")
    grid = GridSpec.centred(tuple(args.size), args.spacing, tuple(args.altitude))
    project = Project(args.project)
    settings = ProjectSettings(
        name=args.name or project.root.resolve().name,
        site=Site(args.lat, args.lon, args.height, args.capture_time),
        grid=grid,
    )
    ProjectSettings.from_dict(settings.to_dict(), source="command line")  # same checks as on load
    project.create(settings, overwrite=args.overwrite)
    nx, ny, nz = grid.shape
    print(f"created {project.root} with a {nx}×{ny}×{nz} grid ({grid.n_points} points)")
    return 0
