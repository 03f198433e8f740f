"""Shared test configuration and fixtures.

Hypothesis runs without per-example deadlines: the suite shares 2 cores with Cycles
renders, and timing is the benchmarks' job, never the tests'.

The tiny demo site takes minutes to generate, so the suite makes it once per session
(``tiny_site_master``, never modified) and a test that changes a project works on its
own copy (``tiny_project``).
"""

import shutil
import time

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


@pytest.fixture(scope="session")
def tiny_demo_run(tiny_site_master, tmp_path_factory):
    """``mrgrid demo --size tiny`` run once on a copy of the tiny site: (project, stdout).

    The end-to-end test checks the run; the web viewer's tests compare both viewers on its
    online dataset. Treat the project as read-only.
    """
    import contextlib
    import io

    from mrgrid.cli import main

    project = tmp_path_factory.mktemp("demo_run") / "tiny"
    shutil.copytree(tiny_site_master.root, project)
    args = ["demo", "--size", "tiny", "--out", str(project), "--progress", "none", "--flythrough-seconds", "1"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(args)
    print(out.getvalue())
    assert code == 0, out.getvalue()
    return project, out.getvalue()
