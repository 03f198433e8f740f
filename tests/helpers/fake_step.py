"""A minimal pipeline step obeying the step protocol, for testing ``mrgrid run``."""

from __future__ import annotations

from dataclasses import dataclass

from mrgrid.atomic import write_text
from mrgrid.steps import StepResult, StepStatus

RUNS: list[str] = []


@dataclass
class FakeOptions:
    """Options of the fake step."""

    units: int = 3
    """How many output files to write."""
    label: str = "x"
    """Text written into each file."""
    fail_at: int = -1
    """Raise after writing this many units (simulates an interruption); -1 never."""


def _outputs(project, options):
    return [project.path("sky", f"unit{n}.txt") for n in range(options.units)]


def run_fake(project, options, progress):
    RUNS.append(options.label)
    progress.set_total(options.units)
    written = []
    for n, out in enumerate(_outputs(project, options)):
        if n == options.fail_at:
            raise KeyboardInterrupt
        if not out.exists():
            write_text(out, options.label)
        written.append(out)
        progress.advance()
    return StepResult("fake", outputs=written, report={"units": len(written)})


def fake_status(project, options):
    done = sum(p.exists() for p in _outputs(project, options))
    return StepStatus(done == options.units, f"{done}/{options.units} units")
