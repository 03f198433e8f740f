"""``mrgrid info DATASET``: how much data a dataset holds, and what other grid spacings would cost.

The paper's Table III (§7.3) counts the grid points of a 400 m × 400 m area at each
spacing and their data at 512² faces, 8-bit RGB + depth, uncompressed (4 bytes a
texel: 6 MiB a point; the paper's "MB" are MiB: 441 × 6 = 2646). ``info`` prints the
same table for the dataset's own area — or ``--area`` — with the bytes a point of
*this* dataset actually takes (files in the manifest, all variants, mesh once), next
to the uncompressed figure. Bytes scale with the face area when ``--face-size`` differs
(compression ratios are roughly independent of S). Reads only the manifest.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from mrgrid.dataset import manifest_file_refs, manifest_summary

#: The paper's Table III spacings (metres).
PAPER_SPACINGS = (10.0, 20.0, 40.0, 80.0, 100.0, 200.0)
MIB = 1 << 20


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "info",
        help="data amounts of a dataset, and of other grid spacings (like the paper's Table III)",
        description="Print the dataset's data amounts (per point, per kind, total) and a table of "
        "what the same area would hold at other grid spacings, compressed as this dataset is and "
        "uncompressed (8-bit RGB + depth, the paper's Table III). Reads only manifest.json.",
    )
    p.add_argument("dataset", help="a dataset folder or its manifest.json")
    p.add_argument("--spacings", type=float, nargs="+", default=None, metavar="M",
                   help="grid spacings to tabulate, metres (default: the paper's 10 20 40 80 100 200 and the dataset's)")
    p.add_argument("--area", type=float, nargs=2, default=None, metavar=("X_M", "Y_M"),
                   help="area to tabulate, metres (default: the dataset grid's extent; the paper: 400 400)")
    p.add_argument("--face-size", type=int, default=None, help="scale the bytes to this cube face size")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_info, parser=p)


def dataset_amounts(manifest: Any) -> dict[str, Any]:
    """Bytes of the manifest's files by kind and per point (each file counted once)."""
    seen: dict[str, int] = {}
    by_kind = {"colour": 0, "depth": 0, "mesh": 0}
    for _, role, ref in manifest_file_refs(manifest):
        if ref.path not in seen:
            seen[ref.path] = ref.bytes
            by_kind[role] += ref.bytes
    n = len(manifest.points)
    per_point = (by_kind["colour"] + by_kind["depth"]) / n if n else 0.0
    s = manifest.face_size
    raw = 6 * s * s * 4 * len(manifest.views.variants)
    return {"points": n, "missing_points": len(manifest.missing_points), "face_size": s,
            "variants": [v.name for v in manifest.views.variants], "bytes": by_kind,
            "bytes_total": sum(by_kind.values()), "bytes_per_point": per_point,
            "raw_bytes_per_point": raw, "raw_bytes_per_variant": 6 * s * s * 4, "ratio_vs_raw": raw / per_point if per_point else None}


def spacing_table(area: tuple[float, float], levels: int, spacings: list[float], per_point: float,
                  raw_per_point: float, mesh_bytes: int, raw_per_variant: float) -> list[dict[str, Any]]:
    """Rows for ``area`` at each spacing: points, bytes as packaged (all variants + mesh), bytes
    uncompressed (all variants) and the paper's Table III figure (one variant, uncompressed)."""
    rows = []
    for s in sorted(set(spacings)):
        n = (math.floor(area[0] / s + 1e-9) + 1) * (math.floor(area[1] / s + 1e-9) + 1) * levels
        rows.append({"spacing_m": s, "points": n, "bytes": n * per_point + mesh_bytes,
                     "raw_bytes": n * raw_per_point, "table3_bytes": n * raw_per_variant})
    return rows


def info(manifest: Any, spacings: list[float] | None = None, area: tuple[float, float] | None = None,
         face_size: int | None = None) -> dict[str, Any]:
    """The amounts and the spacing table (see the module docstring)."""
    amounts = dataset_amounts(manifest)
    g = manifest.grid
    nx, ny, nz = g.shape
    extent = ((nx - 1) * g.spacing[0], (ny - 1) * g.spacing[1])
    area = tuple(area) if area else extent
    scale = (face_size / manifest.face_size) ** 2 if face_size else 1.0
    own = [float(g.spacing[0])] if g.spacing[0] == g.spacing[1] else []
    table = spacing_table(area, nz, list(spacings or (*PAPER_SPACINGS, *own)),
                          amounts["bytes_per_point"] * scale, amounts["raw_bytes_per_point"] * scale,
                          amounts["bytes"]["mesh"], amounts["raw_bytes_per_variant"] * scale)
    return {"summary": manifest_summary(manifest), **amounts, "grid_extent_m": list(extent), "table_area_m": list(area),
            "table_face_size": face_size or manifest.face_size, "levels": nz, "table": table}


def format_info(r: dict[str, Any]) -> str:
    b = r["bytes"]
    lines = [r["summary"],
             f"files: colour {b['colour'] / MIB:.2f} MiB, depth {b['depth'] / MIB:.2f} MiB, mesh {b['mesh'] / MIB:.2f} MiB, "
             f"total {r['bytes_total'] / MIB:.2f} MiB",
             f"per point ({'+'.join(r['variants'])}): {r['bytes_per_point'] / MIB:.3f} MiB; uncompressed 8-bit RGB+depth "
             f"{r['raw_bytes_per_point'] / MIB:.3f} MiB" + (f" ({r['ratio_vs_raw']:.1f}× larger)" if r["ratio_vs_raw"] else ""),
             "",
             f"area {r['table_area_m'][0]:g} m × {r['table_area_m'][1]:g} m, {r['levels']} level(s), "
             f"faces {r['table_face_size']}² (MiB = 2^20 bytes, as the paper's Table III)",
             f"{'spacing':>9s} {'points':>8s} {'packaged':>12s} {'uncompressed':>14s} {'Table III':>12s}",
             f"{'':>9s} {'':>8s} {'(this data)':>12s} {'(all variants)':>14s} {'(1 variant)':>12s}"]
    for row in r["table"]:
        lines.append(f"{row['spacing_m']:>7g} m {row['points']:>8d} {row['bytes'] / MIB:>8.1f} MiB "
                     f"{row['raw_bytes'] / MIB:>10.1f} MiB {row['table3_bytes'] / MIB:>8.0f} MiB")
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mrgrid.dataset import read_manifest

    if not Path(args.dataset).exists():
        args.parser.error(f"{args.dataset}: no such file or folder")
    if args.spacings and min(args.spacings) <= 0:
        args.parser.error("--spacings must be > 0")
    r = info(read_manifest(args.dataset), args.spacings, args.area, args.face_size)
    print(json.dumps(r, indent=2) if args.json else format_info(r))
    return 0
