"""Crash consistency under random kills (``tests/helpers/kill_harness.py``): the tiny demo site's writing
steps — reconstruct, complete-sky, resample, bake, the farm's bake, simplify, package — each SIGKILLed at
random moments and re-run; the final project must be identical, file by file, to the session's
uninterrupted run (``tiny_demo_run``), with no temporary file left and no record ever claiming a file it
does not match."""

from __future__ import annotations

import json
import shutil

import pytest

from tests.helpers.kill_harness import (
    default_plan,
    kill_run,
    output_digests,
    temporary_files,
)

pytestmark = [pytest.mark.blender, pytest.mark.gl]


def _check(run, project, plan, seed, min_kills):
    report = kill_run(project, plan, seed)
    summary = report.summary()
    print("kill harness:", json.dumps(summary))
    assert summary["kills"] >= min_kills, summary
    assert summary["mid_write"] >= 1, "no kill landed while a file was being written"
    assert not report.problems, report.problems
    assert temporary_files(project) == []
    want, got = output_digests(run.project), output_digests(project)
    differ = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    assert not differ, f"{len(differ)} of {len(want)} outputs differ from the uninterrupted run: {differ[:10]}"
    return summary


def test_random_kills_across_every_writing_step_end_identical_to_an_uninterrupted_run(
        tiny_site_master, tiny_demo_run, tmp_path):
    pytest.importorskip("distributed")
    project = tmp_path / "tiny"
    shutil.copytree(tiny_site_master.root, project)
    _check(tiny_demo_run, project, default_plan(), seed=20, min_kills=11)


@pytest.mark.slow
def test_many_random_kills(tiny_site_master, tiny_demo_run, tmp_path):
    """Three to six times the default suite's kills (6 a step), another seed."""
    pytest.importorskip("distributed")
    project = tmp_path / "tiny"
    shutil.copytree(tiny_site_master.root, project)
    _check(tiny_demo_run, project, default_plan(kills=6, reconstruct_kills=6), seed=7, min_kills=40)
