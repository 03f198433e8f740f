"""The main job end to end on the smallest demo site: ``mrgrid demo --size tiny``.

The session's ``tiny_demo_run``: every registered step must run (none unavailable) with
``truth/`` out of the project; the main job, ``mrgrid demo``, run after it must skip every
step (resume: outputs complete and valid) and render the fly-through from the online
dataset, which must validate with its checksums.
"""

import pytest

from mrgrid import steps
from mrgrid.cli import main

pytestmark = pytest.mark.blender


def test_demo_main_job_on_the_tiny_site(tiny_demo_run, capsys):
    run = tiny_demo_run
    ran = {line.split()[0] for line in run.run_out.splitlines() if " ran " in line}
    assert ran == {info.name for info in steps.STEPS}, run.run_out  # every step, none unavailable
    assert "reusing the demo site" in run.demo_out
    for info in steps.STEPS:  # the main job found the run's outputs complete and valid
        assert f"{info.name}" in run.demo_out and "unavailable" not in run.demo_out
    assert not [line for line in run.demo_out.splitlines() if " ran " in line], run.demo_out
    assert (run.project / "reports" / "flythrough.mp4").stat().st_size > 1000
    capsys.readouterr()
    assert main(["validate", str(run.project / "online")]) == 0
