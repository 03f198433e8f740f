"""``mrgrid validate PATH``: check a dataset manifest and every file it names. Writes nothing.

Exit 0 and one ``OK`` line with a summary when valid; otherwise every problem on its
own line (``FILE: FIELD: what is wrong``, at most ``MAX_LINES``) on stderr and exit 1. A PATH that does not
exist is a bad command line (exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: At most this many problems are printed as text (``--json`` gives them all).
MAX_LINES = 50


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="check a dataset (manifest.json and its files); writes nothing",
        description="Validate a dataset manifest against the format (docs/dataset-format.md, "
        "schema mrgrid/schema/dataset-1.schema.json), then check that every file it names "
        "exists with its recorded size and SHA-256 and that point images are S × 6S. "
        "Prints OK with a summary, or each problem on its own line and exits 1.",
    )
    p.add_argument("path", metavar="PATH", help="a manifest file, or a dataset folder holding manifest.json")
    p.add_argument("--no-checksums", action="store_true",
                   help="skip the SHA-256 of the files (existence, sizes and image sizes are still checked)")
    p.add_argument("--decode", action="store_true",
                   help="also decode every point image whole (finds truncated or wrong-bit-depth files; slower)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.set_defaults(func=_validate, parser=p)


def _validate(args: argparse.Namespace) -> int:
    from mrgrid.dataset import check_dataset, manifest_summary

    if not Path(args.path).exists():
        args.parser.error(f"{args.path}: no such file or folder")
    result = check_dataset(args.path, checksums=not args.no_checksums, decode=args.decode)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, ensure_ascii=False))
    elif result.ok:
        how = ("sizes" if args.no_checksums else "sizes and SHA-256") + (", decoded" if args.decode else "")
        print(f"OK {result.manifest_path}: {manifest_summary(result.manifest)}; "
              f"{result.files_checked} files checked ({how})")
    else:
        for issue in result.issues[:MAX_LINES]:
            print(str(issue), file=sys.stderr)
        if len(result.issues) > MAX_LINES:
            print(f"{result.manifest_path}: … and {len(result.issues) - MAX_LINES} more problems "
                  "(--json lists them all)", file=sys.stderr)
    return 0 if result.ok else 1
