"""``mrgrid serve DATASET`` and ``mrgrid export-web DATASET OUT``: the browser viewer.

``serve`` answers the built web viewer (``online_viewer/web/dist``) and the files the
dataset's manifest lists over HTTP on 127.0.0.1 by default; ``export-web`` writes the
same as a static folder for any web host. See docs/web-viewer.md. The server and export
modules are imported inside the handlers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrgrid.options import add_options_arguments, options_from_args
from mrgrid.progress import Progress

ASSETS_HELP = "a built web viewer folder holding index.html (default: online_viewer/web/dist)"


def _serve_options_class():
    from online_viewer.web_serve import ServeOptions

    return ServeOptions


def _export_options_class():
    from online_viewer.web_export import ExportWebOptions

    return ExportWebOptions


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="serve the web viewer and a dataset over HTTP (loopback by default)",
                       description="Serve the browser (WebGL2) viewer and one dataset: / is the viewer, "
                       "/data/ the manifest and only the files it lists. Ctrl-C stops.")
    p.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    p.add_argument("--assets", type=Path, metavar="DIR", help=ASSETS_HELP)
    add_options_arguments(p, _serve_options_class(), "server options")
    p.set_defaults(func=_serve)

    e = sub.add_parser("export-web", help="write the web viewer and a dataset as a static folder",
                       description="Write OUT/index.html (the browser viewer) and OUT/data/ (the manifest and "
                       "only the files it lists), ready for any static web host.")
    e.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    e.add_argument("out", type=Path, metavar="OUT", help="the folder to write (created; see --overwrite)")
    e.add_argument("--assets", type=Path, metavar="DIR", help=ASSETS_HELP)
    e.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
    add_options_arguments(e, _export_options_class(), "export options")
    e.set_defaults(func=_export)


def _serve(args: argparse.Namespace) -> int:
    from online_viewer.web_serve import serve

    serve(args.dataset, options_from_args(_serve_options_class(), args), assets=args.assets)
    return 0


def _export(args: argparse.Namespace) -> int:
    from online_viewer.web_export import export_web

    options = options_from_args(_export_options_class(), args)
    with Progress("export-web", 0, mode=args.progress) as prog:
        out = export_web(args.dataset, args.out, options, assets=args.assets, progress=prog)
    print(f"export-web: the viewer and {args.dataset} → {out} (serve it with any static web server)")
    return 0
