"""One evaluation run's state (``Evaluation``): the project, options, output folder and every measurement so far; shared by ``run`` and ``report``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.project import Project

from .options import EvaluateOptions
from .reference import Reference
from .viewpoints import View


@dataclass
class Evaluation:
    """Everything the report is written from."""

    project: Project
    options: EvaluateOptions
    out: Path
    views: list[View]
    references: dict[str, Reference] = field(default_factory=dict)
    images: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    """``{label: {view: sRGB8}}``; labels ``method``, baselines, ``grid-<spacing>``."""
    per_view: dict[str, dict[str, dict]] = field(default_factory=dict)
    """``{label: {view: region metrics}}``."""
    grids: list[dict[str, Any]] = field(default_factory=list)
    """One record per study spacing (grid, points, seconds, dataset)."""
    stage_seconds: dict[str, Any] = field(default_factory=dict)
    viewer_fps: dict[str, Any] | None = None
    budget: dict[str, Any] | None = None
    """The error budget (``operators.evaluate.budget``), when asked for."""
    ghosts: dict[str, Any] | None = None
    """The ghost study (``operators.evaluate.ghosts``), when asked for."""
    live: dict[str, Any] | None = None
    """The live-object study (``operators.evaluate.live``), when asked for."""
    budget_images: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    """``{strip name: {row: sRGB8}}``: the budget's image strips."""
    seconds: dict[str, float] = field(default_factory=dict)


def evaluation_folder(project: Project, options: EvaluateOptions) -> Path:
    out = options.out or project.root / "evaluation"
    return out if out.is_absolute() else (Path.cwd() / out)


def view_metrics(ev: Evaluation, images: dict[str, np.ndarray], views: list[View]) -> dict[str, dict]:
    """``{view: region metrics}`` of ``images`` against each view's reference (all, virtual, real)."""
    from mrgrid.metrics import region_metrics

    out = {}
    for view in views:
        ref = ev.references[view.name]
        regions = {"all": None, "virtual": ref.virtual, "real": ~ref.virtual}
        out[view.name] = region_metrics(ref.srgb8, images[view.name], regions)
    return out
