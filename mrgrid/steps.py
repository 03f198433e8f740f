"""The pipeline's steps: one registry that the CLI, ``mrgrid run`` and the add-on read.

Each step is a plain function in an ``operators`` module::

    def run_<step>(project: Project, options: <Step>Options, progress: Progress) -> StepResult
    def <step>_status(project: Project, options: <Step>Options) -> StepStatus

``run_<step>`` writes only inside its own project folder, atomically and resumably
(a re-run redoes only what is missing or invalid); ``<step>_status`` says whether the
outputs are complete and valid, without running anything. The registry refers to
them by import path so listing the steps never imports bpy or pycolmap.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import MrgridError
from .options import options_from_dict
from .paths import module
from .progress import Progress
from .project import Project


@dataclass(frozen=True)
class StepStatus:
    """Whether a step's outputs are complete and valid."""

    complete: bool
    """True when every output exists and validates; ``mrgrid run`` then skips the step."""
    detail: str = ""
    """Why not, or a summary (e.g. "7/9 grid points baked")."""


@dataclass
class StepResult:
    """What a finished step run produced."""

    step: str
    """The step's name."""
    outputs: list[Path] = field(default_factory=list)
    """Files or folders written (or confirmed) by this run."""
    report: dict[str, Any] = field(default_factory=dict)
    """The step's report, also written to ``reports/<step>.json``."""
    seconds: float = 0.0
    """Wall time of the run."""


@dataclass(frozen=True)
class StepInfo:
    """One pipeline step, referenced by import paths (``module:attribute``)."""

    name: str
    """CLI name, e.g. ``complete-sky``."""
    summary: str
    """One line for ``--help``."""
    run: str
    """Import path of ``run_<step>(project, options, progress) -> StepResult``."""
    status: str
    """Import path of ``<step>_status(project, options) -> StepStatus``."""
    options: str
    """Import path of the options dataclass."""
    needs: tuple[str, ...] = ()
    """Python modules the step needs (``bpy``, ``pycolmap``); without them it is unavailable."""

    def load(self, attr: str) -> Any:
        mod, _, name = getattr(self, attr).partition(":")
        return getattr(importlib.import_module(module(mod)), name)

    def available(self) -> bool:
        """True when the step's own module and every module it needs can be imported."""
        mods = (*self.needs, module(self.run.partition(":")[0]))
        return all(importlib.util.find_spec(m) is not None for m in mods)

    def options_for(self, project: Project, **overrides: Any) -> Any:
        """Options: defaults ← ``project.json`` ``steps.<name>`` ← ``overrides``."""
        cls = self.load("options")
        saved = project.load().steps.get(self.name, {})
        opts = options_from_dict(cls, saved, source=f"{project.settings_file} (steps.{self.name})")
        return dataclasses.replace(opts, **overrides) if overrides else opts


def _step(name: str, summary: str, needs: tuple[str, ...] = ()) -> StepInfo:
    """A step following the naming convention: package ``operators.<name_>`` exporting
    ``run_<name_>``, ``<name_>_status`` and ``<Name>Options`` (``complete-sky`` →
    ``operators.complete_sky:run_complete_sky``, ``CompleteSkyOptions``)."""
    mod = name.replace("-", "_")
    cls = "".join(part.capitalize() for part in name.split("-")) + "Options"
    return StepInfo(name, summary, run=f"operators.{mod}:run_{mod}", status=f"operators.{mod}:{mod}_status",
                    options=f"operators.{mod}:{cls}", needs=needs)


#: The steps in pipeline order (docs/conventions.md §1).
STEPS: list[StepInfo] = [
    _step(
        "reconstruct",
        "SfM of the 360° captures (pycolmap, 6-face cube rig, vehicle masked), GPS alignment to the site ENU frame, mesh import",
        needs=("pycolmap", "pyproj"),
    ),
    _step(
        "complete-sky",
        "Fill the vehicle-occluded sky of every capture (unified sky image + All Sky Model), write HDR EXR",
    ),
    _step(
        "resample",
        "Resample the captures to every grid point's real-world cube map (offline VDTM on the GPU, OpenGL via EGL)",
        needs=("moderngl",),
    ),
    _step(
        "bake",
        "Bake the MR cube map of every grid point with Cycles: IBL from the real view, differential shadows on the real mesh, the artist's lights",
        needs=("bpy",),
    ),
    _step(
        "simplify",
        "Merge the real mesh and the virtual model(s), decimate to 1.4 % but ≥ 50,000 triangles (quadric), measure the error, write online/mesh.glb",
        needs=("fast_simplification", "trimesh"),
    ),
    _step(
        "package",
        "Encode the baked (and real-only) cube maps into the compact online dataset: 8-bit sRGB colour, 16-bit depth, manifest",
    ),
]


def step(name: str) -> StepInfo:
    for s in STEPS:
        if s.name == name:
            return s
    raise MrgridError(f"unknown step {name!r}; known: {', '.join(s.name for s in STEPS) or 'none'}")


def run_step(info: StepInfo, project: Project, options: Any, progress: Progress | None = None) -> StepResult:
    """Run one step and write its report (``reports/<name>.json``) atomically."""
    from .atomic import disk_full, is_disk_full, write_json
    from .lock import project_lock

    t0 = time.monotonic()
    fn = info.load("run")
    with project_lock(project.root, f"mrgrid {info.name}"):
        try:
            result: StepResult = fn(project, options, progress or Progress.silent(info.name))
        except (OSError, RuntimeError) as exc:  # a write outside mrgrid.atomic (pycolmap's database, logs)
            if is_disk_full(exc):
                raise disk_full(getattr(exc, "filename", None) or project.root, exc) from exc
            raise
    result.seconds = result.seconds or time.monotonic() - t0
    if result.report:
        write_json(project.report_path(info.name), {"step": info.name, "seconds": result.seconds, **result.report})
    return result


@dataclass
class PipelineEvent:
    """What ``run_pipeline`` did with one step."""

    step: str
    """The step's name."""
    action: str
    """``ran``, ``skipped`` (complete and valid) or ``unavailable`` (missing dependency)."""
    detail: str = ""
    """Status detail or the result summary."""


def run_pipeline(
    project: Project, only: list[str] | None = None, force: bool = False, progress_mode: str = "auto"
) -> list[PipelineEvent]:
    """Run every available step in order, skipping those whose outputs are complete.

    ``only`` restricts to the named steps; ``force`` re-runs complete steps too (each
    step still resumes per unit, so ``force`` re-validates rather than redoes work).
    """
    from .lock import project_lock

    project.load()  # fail early, naming project.json, before any step runs
    with project_lock(project.root, "mrgrid run"):
        return _run_steps(project, only, force, progress_mode)


def _run_steps(project: Project, only: list[str] | None, force: bool, progress_mode: str) -> list[PipelineEvent]:
    events = []
    for info in STEPS:
        if only and info.name not in only:
            continue
        if not info.available():
            events.append(PipelineEvent(info.name, "unavailable", f"needs {', '.join(info.needs)}"))
            continue
        opts = info.options_for(project)
        st: StepStatus = info.load("status")(project, opts)
        if st.complete and not force:
            events.append(PipelineEvent(info.name, "skipped", st.detail))
            continue
        with Progress(info.name, 0, mode=progress_mode) as prog:
            res = run_step(info, project, opts, prog)
        events.append(PipelineEvent(info.name, "ran", f"{res.seconds:.1f} s"))
    return events
