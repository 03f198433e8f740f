"""The error budget's part of the report: its Markdown tables, the waterfall chart and image strips."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path

SUBSET_TEXT = {"inside": "inside cells (the evaluation's views)", "at_points": "at the grid points (no interpolation)"}


def _f(v: Any, digits: int = 4, sign: bool = False) -> str:
    if v is None:
        return "—"
    return f"{v:+.{digits}f}" if sign else f"{v:.{digits}f}"


def budget_markdown(budget: dict[str, Any], plots: list[str], strips: list[str]) -> list[str]:
    """Lines of report.md's "Error budget" section."""
    lines = ["## Error budget (`--budget`)", "",
             "Each row substitutes the truth for one stage fewer than the row before; Δ is the change from the "
             "row above (FLIP: positive = worse). Rows are computed, each from its own sub-project "
             "(`evaluation/budget/`).", ""]
    texts = budget["rows"]
    for sp in budget["spacings"]:
        for subset in ("inside", "at_points"):
            lines += [f"### {sp['spacing_m']:g} m grid, {SUBSET_TEXT[subset]}", "",
                      "| row | configuration | FLIP | Δ FLIP | FLIP virtual | Δ | FLIP real | Δ | PSNR (dB) | SSIM |",
                      "|---|---|---|---|---|---|---|---|---|---|"]
            for row in sp["rows"]:
                s, d = row[subset], row.get("delta", {}).get(subset, {})
                lines.append(f"| {row['name']} | {texts[row['name']]} | {_f(s['flip_mean'])} | "
                             f"{_f(d.get('flip_mean'), sign=True)} | {_f(s['virtual']['flip'])} | "
                             f"{_f(d.get('flip_virtual'), sign=True)} | {_f(s['real']['flip'])} | "
                             f"{_f(d.get('flip_real'), sign=True)} | {_f(s['psnr_db'], 2)} | {_f(s['ssim'], 3)} |")
            lines.append("")
        lines += _views_table(sp, texts)
    lines += [*[f"![{p}]({p})" for p in plots], "", *[f"![{s}]({s})" for s in strips], ""]
    return lines


def _views_table(sp: dict[str, Any], texts: dict[str, str]) -> list[str]:
    """The grid-point views themselves against the truth's (``budget.stage_views``), row by row."""
    views = sp.get("views")
    if not views:
        return []
    lines = [f"### {sp['spacing_m']:g} m grid, the grid-point views themselves (cube faces vs the truth's, "
             "before the viewer)", "",
             "Mean FLIP over the faces of the rows' own views; — where the row takes them from the truth. "
             "The real views' error is resample's alone (the bake does not change them).", "",
             "| row | configuration | real views | Δ | MR views | Δ |", "|---|---|---|---|---|---|"]
    prev: dict[str, Any] = {}
    for name, v in views.items():
        d = {k: None if v[k] is None or prev.get(k) is None else v[k] - prev[k] for k in ("real", "mr")}
        lines.append(f"| {name} | {texts[name]} | {_f(v['real'])} | {_f(d['real'], sign=True)} | "
                     f"{_f(v['mr'])} | {_f(d['mr'], sign=True)} |")
        prev = v
    return [*lines, ""]


def budget_plot(out: Path, budget: dict[str, Any]) -> list[str]:
    """budget_waterfall.png: per spacing and subset, each row's FLIP as the step from the row before."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spacings = budget["spacings"]
    if not spacings:
        return []
    fig, axes = plt.subplots(len(spacings), 2, figsize=(10, 3.2 * len(spacings)), constrained_layout=True,
                             squeeze=False)
    for r, sp in enumerate(spacings):
        for c, subset in enumerate(("inside", "at_points")):
            ax = axes[r][c]
            names = [row["name"] for row in sp["rows"]]
            vals = [row[subset]["flip_mean"] or 0.0 for row in sp["rows"]]
            base = [0.0, 0.0, *vals[1:-1]]  # R0 and T0 stand on the floor; each later row on the one before
            height = [vals[0], vals[1], *[v - b for v, b in zip(vals[2:], base[2:], strict=True)]]
            colours = ["#999999", "#4477aa", *["#cc6677" if h > 0 else "#228833" for h in height[2:]]]
            ax.bar(names, height, bottom=base, color=colours)
            for x, v in enumerate(vals):
                ax.text(x, v, f"{v:.3f}", ha="center", va="bottom", fontsize=7)
            ax.set_title(f"{sp['spacing_m']:g} m, {SUBSET_TEXT[subset]}", fontsize=9)
            ax.set_ylabel("mean FLIP")
            ax.set_ylim(0, max(vals) * 1.15 or 1)
            ax.grid(alpha=0.3, axis="y")
    path = out / "budget_waterfall.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return [path.name]


def budget_strips(out: Path, budget_images: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """budget_<spacing>_<view>.png: reference | R0 … T7 of the first view, inside and at its grid point."""
    from PIL import Image, ImageDraw

    files = []
    for key, by_row in budget_images.items():
        tiles = []
        for label, img in by_row.items():
            tile = Image.fromarray(img)
            ImageDraw.Draw(tile).text((4, 2), label, fill=(255, 255, 0))
            tiles.append(tile)
        if not tiles:
            continue
        cols = 5
        w, h = tiles[0].size
        sheet = Image.new("RGB", (cols * w, math.ceil(len(tiles) / cols) * h))
        for i, t in enumerate(tiles):
            sheet.paste(t, ((i % cols) * w, (i // cols) * h))
        path = out / f"budget_{key}.png"
        with atomic_path(path) as tmp:
            sheet.save(tmp, format="PNG")
        files.append(path.name)
    return files
