"""The evaluation of a 3D grid by height (paper §8): the method's error where the viewpoint lies between
two levels, next to where it lies at a level.

Each view falls in one band: ``at level z`` (within ``AT_LEVEL_M`` of a level), ``between a and b``
and which third of the gap (strictly between two levels: the 8-view trilinear blend, whose vertical
weight is largest in the middle third), ``below`` / ``above`` the grid (clamped onto its lowest or
highest level by the viewer). A band's row is the mean FLIP, PSNR and SSIM of its views,
overall and in the virtual region, for the method and, where it was measured, the nearest-point baseline.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: A viewpoint this close to a level (metres) counts as at the level.
AT_LEVEL_M = 0.5


def band(z: float, levels: tuple[float, ...]) -> str:
    """The height band of a viewpoint at height ``z`` (module docstring)."""
    for v in levels:
        if abs(z - v) <= AT_LEVEL_M:
            return f"at level {v:g} m"
    if z < levels[0]:
        return f"below {levels[0]:g} m"
    if z > levels[-1]:
        return f"above {levels[-1]:g} m"
    k = int(np.searchsorted(levels, z)) - 1
    third = ("lower", "middle", "upper")[min(2, int(3 * (z - levels[k]) / (levels[k + 1] - levels[k])))]
    return f"between {levels[k]:g} and {levels[k + 1]:g} m, {third} third"


def flip_by_height(views: list[dict[str, Any]], levels: tuple[float, ...]) -> list[dict[str, Any]] | None:
    """One row per height band of ``views`` (report.json's, with metrics); None for a 2D grid."""
    if len(levels) < 2:
        return None
    groups: dict[str, list[dict[str, Any]]] = {}
    for v in sorted(views, key=lambda v: v["position"][2]):
        groups.setdefault(band(float(v["position"][2]), levels), []).append(v)
    rows = []
    for name, members in groups.items():
        row: dict[str, Any] = {"band": name, "views": len(members),
                               "heights_m": [round(float(v["position"][2]), 2) for v in members]}
        for label in ("method", "nearest"):
            metrics = [v["metrics"][label] for v in members if label in v["metrics"]]
            if metrics:
                row[label] = {f"{region}_{m}": _mean(x[region][m] for x in metrics)
                              for region in ("all", "virtual") for m in ("flip", "psnr_db", "ssim")}
        rows.append(row)
    return rows


def _mean(values) -> float | None:
    vals = [float(x) for x in values if x is not None]
    return float(np.mean(vals)) if vals else None


def height_markdown(rows: list[dict[str, Any]] | None) -> list[str]:
    """The report.md section of ``flip_by_height`` (nothing for a 2D grid)."""
    if not rows:
        return []
    lines = ["## By height in the 3D grid (paper §8)", "",
             "| height band | views | FLIP | FLIP virtual | PSNR (dB) | nearest-point FLIP |", "|---|---|---|---|---|---|"]
    for r in rows:
        m, n = r.get("method", {}), r.get("nearest", {})
        lines.append(f"| {r['band']} | {r['views']} | {table_cell(m.get('all_flip'))} | {table_cell(m.get('virtual_flip'))} | "
                     f"{table_cell(m.get('all_psnr_db'), 2)} | {table_cell(n.get('all_flip'))} |")
    return [*lines, ""]


def table_cell(x: float | None, digits: int = 4) -> str:
    """A table cell: ``x`` to ``digits`` decimals, ``–`` for None (also the ghost study's tables)."""
    return "–" if x is None else f"{x:.{digits}f}"
