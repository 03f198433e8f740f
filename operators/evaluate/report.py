"""The evaluation report: ``report.json`` (strict JSON), ``report.md``, plots and image strips.

``report.json`` keys:

- ``grid_study``: one row per spacing — ``spacing_m``, ``flip_mean``, ``psnr_db``,
  ``ssim`` (all views), the same per region (``virtual``, ``real``) and per direction,
  the full grid's points and data amount (``points_in_grid``, ``bytes_full_grid``: the
  bytes a point of that dataset takes × the grid's points + the mesh) and the seconds
  its steps took (Table III and Fig. 18 analogues);
- ``baselines``: the full method and each baseline on the project's own dataset, same
  metrics, plus ``beats_method_on_flip`` per baseline;
- ``stage_seconds``: the pipeline steps' last run times (Table I analogue);
- ``viewer_fps``: Table II on this machine (``mrgrid bench viewer``, shortened);
- ``data_amounts``: the project's dataset per point, and the paper's 400 m × 400 m
  area at each spacing (``mrgrid info``'s table);
- ``sun``: complete-sky's sun estimate against the true sun and the captured against the
  true sky irradiance (``operators.evaluate.sun``);
- ``by_height``: for a 3D grid, the method's (and the nearest baseline's) metrics per height
  band: at a level, between two levels, below or above the grid (``operators.evaluate.heights``);
  None for a 2D grid;
- ``views``: every view's camera and per-label metrics; ``options``; ``seconds``.

Means are over views; a region's mean is over the views where that region has pixels.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrgrid.atomic import atomic_path, write_json, write_text
from mrgrid.options import options_to_dict

from .heights import flip_by_height, height_markdown
from .options import ABLATIONS, DIRECTIONS
from .sun import sun_check

if TYPE_CHECKING:
    from operators.evaluate.evaluation import Evaluation

METRICS = ("flip", "psnr_db", "ssim")
#: Keys of the all-pixel means in a summary (``grid_study`` rows, ``baselines``).
SUMMARY_KEYS = {"flip": "flip_mean", "psnr_db": "psnr_db", "ssim": "ssim"}
#: The paper's area for the Table III analogue, metres, and its face size.
PAPER_AREA_M, PAPER_FACE = (400.0, 400.0), 512


def summarise(per_view: dict[str, dict], views: list | None = None) -> dict[str, Any]:
    """Means of the per-view region metrics: ``{metric}_mean`` (all), ``{region}: {...}``, ``by_direction``."""
    names = [v.name for v in views] if views is not None else list(per_view)

    def mean(region: str, metric: str, keep) -> float | None:
        vals = [per_view[n][region][metric] for n in names if keep(n) and per_view[n][region][metric] is not None]
        return float(np.mean(vals)) if vals else None

    out: dict[str, Any] = {SUMMARY_KEYS[m]: mean("all", m, lambda n: True) for m in METRICS}
    for region in ("virtual", "real"):
        out[region] = {m: mean(region, m, lambda n: True) for m in METRICS}
    out["by_direction"] = {d: {m: mean("all", m, lambda n, d=d: n.endswith("-" + d)) for m in METRICS}
                           for d in DIRECTIONS if any(n.endswith("-" + d) for n in names)}
    out["views"] = len(names)
    return out


def data_amounts(dataset: Path, **table: Any) -> dict[str, Any]:
    """``mrgrid info``'s amounts of a dataset folder; ``table`` (area, face_size) sets its spacing table."""
    from mrgrid.cli.info import info
    from mrgrid.dataset import read_manifest

    return info(read_manifest(dataset / "manifest.json"), **table)


def write_report(ev: Evaluation) -> Path:
    """Write report.json, report.md, the plots and the image strips into ``ev.out``."""
    study = []
    for g in ev.grids:
        amounts = data_amounts(Path(g["dataset"]))
        row = {"spacing_m": g["spacing_m"], **summarise(ev.per_view[g["label"]]),
               "points_in_grid": g["points_in_grid"], "points_rendered": g["points_rendered"],
               "bytes_per_point": amounts["bytes_per_point"],
               "bytes_full_grid": amounts["bytes_per_point"] * g["points_in_grid"] + amounts["bytes"]["mesh"],
               "face_size": amounts["face_size"], "grid": g["grid"], "seconds": g["seconds"]}
        study.append(row)
    base = {label: summarise(ev.per_view[label]) for label in ev.per_view if not label.startswith("grid-")}
    method_flip = base.get("method", {}).get("flip_mean")
    for label, row in base.items():
        if label != "method" and method_flip is not None and row["flip_mean"] is not None:
            row["beats_method_on_flip"] = bool(row["flip_mean"] < method_flip)
    # the dataset's own amounts (unscaled) and the paper area's table (scaled to 512² faces), in one read
    own = data_amounts(ev.project.path("online"), area=PAPER_AREA_M, face_size=PAPER_FACE)
    report = {
        "format": "mrgrid-evaluation", "version": "1.0", "project": str(ev.project.root),
        "findings": findings(study, base), "grid_study": study, "baselines": base, "stage_seconds": ev.stage_seconds, "viewer_fps": ev.viewer_fps,
        "data_amounts": {"dataset": {k: own[k] for k in ("points", "face_size", "bytes", "bytes_per_point",
                                                           "raw_bytes_per_point", "ratio_vs_raw")},
                         "paper_area_m": list(PAPER_AREA_M), "paper_face_size": PAPER_FACE,
                         "paper_area_table": own["table"]},
        "views": [{**v.to_dict(), "metrics": {label: ev.per_view[label][v.name] for label in ev.per_view}}
                  for v in ev.views],
        "sun": sun_check(ev.project),
        "by_height": None,
        "budget": ev.budget,
        "ghosts": ev.ghosts,
        "live": ev.live,
        "options": options_to_dict(ev.options), "seconds": ev.seconds,
    }
    report["by_height"] = flip_by_height(report["views"], tuple(ev.project.load().grid.levels))
    report = _finite(report)
    write_json(ev.out / "report.json", report)
    plots = _plots(ev.out, study)
    strips = _strips(ev)
    md = markdown(report, plots, strips) + "\n".join(height_markdown(report["by_height"]))
    if ev.live is not None:
        from .live import live_markdown

        md += "\n" + "\n".join(live_markdown(ev.live))
    if ev.ghosts is not None:
        from .ghosts import ghosts_markdown

        md += "\n" + "\n".join(ghosts_markdown(ev.ghosts))
    if ev.budget is not None:
        from .budget_report import budget_markdown, budget_plot, budget_strips

        md += "\n" + "\n".join(budget_markdown(report["budget"], budget_plot(ev.out, report["budget"]),
                                                 budget_strips(ev.out, ev.budget_images)))
    write_text(ev.out / "report.md", md)
    return ev.out / "report.json"


def findings(study: list[dict[str, Any]], base: dict[str, Any]) -> dict[str, Any]:
    """The two questions of the evaluation, answered: does quality fall with spacing, does the method win."""
    rows = sorted((r for r in study if r["flip_mean"] is not None), key=lambda r: r["spacing_m"])
    better = [b["spacing_m"] for a, b in itertools.pairwise(rows) if b["flip_mean"] < a["flip_mean"]]
    losers = [k for k, v in base.items() if k not in ("method", *ABLATIONS) and v.get("beats_method_on_flip")]
    return {"flip_rises_with_spacing": not better and len(rows) > 1,
            "spacings_compared": len(rows),
            "spacings_better_than_the_next_smaller": better,
            "method_beats_every_baseline_on_flip": bool(base) and "method" in base and not losers,
            "baselines_beating_the_method_on_flip": losers}


def _finite(obj: Any) -> Any:
    """NaN/inf → None so the JSON stays strict."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def _plots(out: Path, study: list[dict[str, Any]]) -> list[str]:
    """quality_vs_spacing.png (Fig. 18 analogue) and data_vs_spacing.png (Table III analogue)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not study:
        return []
    s = [r["spacing_m"] for r in study]
    files = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    for key, label in (("flip_mean", "all"),):
        axes[0].plot(s, [r[key] for r in study], "o-", label=label)
    for region in ("virtual", "real"):
        axes[0].plot(s, [r[region]["flip"] for r in study], "s--", label=region)
    for d in DIRECTIONS:
        ys = [r["by_direction"].get(d, {}).get("flip") for r in study]
        if any(y is not None for y in ys):
            axes[0].plot(s, ys, ":", marker="^", label=d)
    axes[0].set_xlabel("grid spacing (m)")
    axes[0].set_ylabel("mean FLIP (lower is better)")
    axes[0].legend(fontsize=8)
    axes[1].plot(s, [r["psnr_db"] for r in study], "o-")
    axes[1].set_xlabel("grid spacing (m)")
    axes[1].set_ylabel("PSNR (dB)")
    for ax in axes:
        ax.grid(alpha=0.3)
    files.append(_save(fig, out / "quality_vs_spacing.png"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.5, 3.4), constrained_layout=True)
    ax.semilogy(s, [r["bytes_full_grid"] / 2**20 for r in study], "o-")
    ax.set_xlabel("grid spacing (m)")
    ax.set_ylabel("dataset (MiB, whole grid)")
    ax.grid(alpha=0.3, which="both")
    files.append(_save(fig, out / "data_vs_spacing.png"))
    plt.close(fig)
    return files


def _save(fig, path: Path) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path.name


def _strips(ev: Evaluation) -> list[str]:
    """Per direction, the first viewpoint: reference | method | baselines | each spacing (Figs. 16–17)."""
    from PIL import Image, ImageDraw

    files = []
    labels = ["reference", *[k for k in ev.images if not k.startswith("grid-")],
              *[k for k in ev.images if k.startswith("grid-")]]
    for d in ev.options.directions:
        view = next((v for v in ev.views if v.direction == d), None)
        if view is None:
            continue
        tiles = []
        for label in labels:
            img = ev.references[view.name].srgb8 if label == "reference" else ev.images[label][view.name]
            tile = Image.fromarray(img)
            ImageDraw.Draw(tile).text((4, 2), label.replace("grid-", "grid ") + (" m" if "grid-" in label else ""),
                                      fill=(255, 255, 0))
            tiles.append(tile)
        cols = 4
        w, h = tiles[0].size
        rows = math.ceil(len(tiles) / cols)
        sheet = Image.new("RGB", (cols * w, rows * h))
        for i, t in enumerate(tiles):
            sheet.paste(t, ((i % cols) * w, (i // cols) * h))
        path = ev.out / f"views_{d}.png"
        with atomic_path(path) as tmp:
            sheet.save(tmp, format="PNG")
        files.append(path.name)
    return files


def _f(v: Any, digits: int = 4) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def markdown(r: dict[str, Any], plots: list[str], strips: list[str]) -> str:
    """The report as Markdown (the same numbers as report.json)."""
    o = r["options"]
    f = r["findings"]
    verdict = [
        "- FLIP " + ("rises with every spacing step." if f["flip_rises_with_spacing"] else
                     "against spacing is not measured: one spacing only." if f.get("spacings_compared", 2) < 2 else
                     "does not rise at every step: better than the next smaller spacing at "
                     + ", ".join(f"{s:g} m" for s in f["spacings_better_than_the_next_smaller"]) + "."),
        "- The method " + ("beats every baseline on FLIP." if f["method_beats_every_baseline_on_flip"] else
                           "is beaten on FLIP by " + ", ".join(f["baselines_beating_the_method_on_flip"]) + "."),
    ]
    lines = ["# mrgrid evaluation", "", *verdict, "",
             f"Project `{r['project']}`: {len(r['views'])} views ({o['viewpoints']} viewpoints × "
             f"{', '.join(o['directions'])}), {o['width']}×{o['height']}, vertical FOV {o['fov_y_deg']}°, references "
             f"at {o['reference_samples']} spp (Cycles, truth scene). FLIP: lower is better; PSNR, SSIM: higher.", "",
             "## Grid-size study (Fig. 18 and Table III analogues)", "",
             "| spacing (m) | FLIP | FLIP virtual | FLIP real | PSNR (dB) | SSIM | points in grid | rendered | "
             "MiB whole grid |", "|---|---|---|---|---|---|---|---|---|"]
    for row in r["grid_study"]:
        lines.append(f"| {row['spacing_m']:g} | {_f(row['flip_mean'])} | {_f(row['virtual']['flip'])} | "
                     f"{_f(row['real']['flip'])} | {_f(row['psnr_db'], 2)} | {_f(row['ssim'], 3)} | "
                     f"{row['points_in_grid']} | {row['points_rendered']} | {row['bytes_full_grid'] / 2**20:.1f} |")
    lines += ["", *[f"![{p}]({p})" for p in plots], "", "## Method and baselines at the project's spacing", "",
              "| | FLIP | FLIP virtual | FLIP real | PSNR (dB) | SSIM | worse than the method on FLIP |",
              "|---|---|---|---|---|---|---|"]
    for label, row in r["baselines"].items():
        worse = "" if label == "method" else ("no" if row.get("beats_method_on_flip") else "yes")
        lines.append(f"| {label} | {_f(row['flip_mean'])} | {_f(row['virtual']['flip'])} | {_f(row['real']['flip'])} | "
                     f"{_f(row['psnr_db'], 2)} | {_f(row['ssim'], 3)} | {worse} |")
    lines += ["", *[f"![{s}]({s})" for s in strips], "", "## Offline stages (Table I analogue)", "",
              "| step | seconds | per point |", "|---|---|---|"]
    for name, row in r["stage_seconds"].items():
        lines.append(f"| {name} | {_f(row.get('seconds'), 1)} | {_f(row.get('seconds_per_point'), 2)} |")
    fps = r.get("viewer_fps")
    if fps:
        lines += ["", f"## Viewer (Table II analogue, {fps.get('width')}×{fps.get('height')}, "
                  f"{fps.get('renderer', '?')})", "", "| configuration | fps |", "|---|---|"]
        for k in ("ibr_simplified_fps", "ibr_full_fps", "simple_simplified_fps", "simple_full_fps"):
            lines.append(f"| {k[:-4].replace('_', ' + ')} | {_f(fps.get(k), 1)} |")
    d = r["data_amounts"]
    lines += ["", f"## Data amounts ({d['paper_area_m'][0]:g} m × {d['paper_area_m'][1]:g} m at "
              f"{d['paper_face_size']}² faces, as packaged here; the paper's Table III column uncompressed)", "",
              "| spacing (m) | points | MiB packaged | MiB Table III |", "|---|---|---|---|"]
    for row in d["paper_area_table"]:
        lines.append(f"| {row['spacing_m']:g} | {row['points']} | {row['bytes'] / 2**20:.0f} | "
                     f"{row['table3_bytes'] / 2**20:.0f} |")
    return "\n".join(lines) + "\n"
