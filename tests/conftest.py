"""Shared test configuration and fixtures.

Hypothesis runs without per-example deadlines: the suite shares 2 cores with Cycles
renders, and timing is the benchmarks' job, never the tests'.

The tiny demo site takes minutes to generate, so the suite makes it once per session
(``tiny_site_master``, never modified) and a test that changes a project works on its
own copy (``tiny_project``).
"""

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("mrgrid", deadline=None, print_blob=True)
settings.load_profile("mrgrid")


@pytest.fixture(scope="session")
def tiny_site_master(tmp_path_factory):
    """The ``tiny`` demo site generated once per session; treat it as read-only."""
    pytest.importorskip("bpy")
    from operators.demo_site import PRESETS, Size, run_demo_site

    root = tmp_path_factory.mktemp("demo") / "tiny"
    t0 = time.perf_counter()
    result = run_demo_site(root, PRESETS[Size.TINY])
    print(f"tiny demo site generated in {time.perf_counter() - t0:.1f} s")
    return result


@pytest.fixture
def tiny_project(tiny_site_master, tmp_path):
    """A private copy of the tiny demo site's project folder (a pathlib.Path)."""
    dst = tmp_path / "tiny"
    shutil.copytree(tiny_site_master.root, dst)
    return dst


@dataclass(frozen=True)
class DemoRun:
    """The tiny demo site after its main job (``tiny_demo_run``)."""

    project: Path
    """The run project; read-only (``tiny_run_project`` gives a private copy)."""
    run_out: str
    """What ``mrgrid run`` printed: every step, with ``truth/`` moved out of the project."""
    demo_out: str
    """What ``mrgrid demo --size tiny`` printed afterwards (site reused, steps complete, fly-through)."""


@pytest.fixture(scope="session")
def tiny_demo_run(tiny_site_master, tmp_path_factory):
    """The tiny site's main job, once per session, with no step able to read the truth.

    ``mrgrid run`` runs every step with ``truth/`` moved out of the project (no pipeline step
    may read it); then ``truth/`` goes back and ``mrgrid demo --size tiny`` (the README's main
    job) reuses the site, finds every step complete and renders the fly-through. The
    end-to-end, sun-estimate and web viewer tests check this one run; the evaluation and
    GPU-check tests start from copies of it (``tiny_run_project``).
    """
    import contextlib
    import io

    from mrgrid.cli import main

    project = tmp_path_factory.mktemp("demo_run") / "tiny"
    shutil.copytree(tiny_site_master.root, project)
    aside = tmp_path_factory.mktemp("truth_aside") / "truth"
    outs = []
    for args in (["run", str(project), "--progress", "none"],
                 ["demo", "--size", "tiny", "--out", str(project), "--progress", "none", "--flythrough-seconds", "1"]):
        if args[0] == "run":
            shutil.move(str(project / "truth"), str(aside))
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            code = main(args)
        if args[0] == "run":
            shutil.move(str(aside), str(project / "truth"))
        print(out.getvalue())
        assert code == 0, out.getvalue()
        outs.append(out.getvalue())
    return DemoRun(project, *outs)


@pytest.fixture
def tiny_run_project(tiny_demo_run, tmp_path):
    """A private copy of the tiny demo site after its main job (every step complete)."""
    dst = tmp_path / "tiny"
    shutil.copytree(tiny_demo_run.project, dst, symlinks=True)
    return dst


@pytest.fixture(scope="module")
def egl_ctx():
    """A moderngl context through EGL (llvmpipe here); skips where there is none."""
    moderngl = pytest.importorskip("moderngl")
    try:
        context = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # no EGL here: the gl marker's precondition fails
        pytest.skip(f"no OpenGL context through EGL: {exc}")
    yield context
    context.release()
