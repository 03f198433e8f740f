"""The synthetic VDTM site for resample tests (the generator lives in ``operators.resample.synthetic``
because ``mrgrid bench resample`` uses it too).

Usage::

    from tests.helpers.synth_scene import make_project
    project, site = make_project(tmp_path / "p")           # 3 × 3 grid at 30 m, 12 captures
    rgb, depth = truth_view(site, project.load().grid.position(4), 32)
"""

from __future__ import annotations

from pathlib import Path

from mrgrid.grid import GridSpec
from operators.resample.synthetic import Box, SynthSite, render_capture, truth_view, write_site

#: The grid of the tests: 3 × 3 points, 20 m apart, 30 m up.
GRID = GridSpec.centred((40, 40), 20, 30.0)


def make_project(root: Path, grid: GridSpec = GRID, **kwargs):
    """``write_site`` with test-sized defaults (12 captures of 128 × 64, completed EXRs)."""
    kwargs.setdefault("n_captures", 12)
    kwargs.setdefault("width", 128)
    kwargs.setdefault("completed", True)
    return write_site(root, grid, **kwargs)


__all__ = ["GRID", "Box", "SynthSite", "make_project", "render_capture", "truth_view", "write_site"]
