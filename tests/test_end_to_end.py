"""The main job end to end on the smallest demo site: ``mrgrid demo --size tiny``.

Every registered step must run (none unavailable), the online dataset must validate
with its checksums, and the fly-through must be rendered from it. A second run must
skip every step (resume: outputs complete and valid).
"""

import pytest

from mrgrid import steps
from mrgrid.cli import main

pytestmark = pytest.mark.blender


def test_demo_main_job_on_the_tiny_site(tiny_demo_run, capsys):
    tiny_project, out = tiny_demo_run
    args = ["demo", "--size", "tiny", "--out", str(tiny_project), "--progress", "none",
            "--flythrough-seconds", "1"]
    assert "reusing the demo site" in out
    for info in steps.STEPS:
        assert f"{info.name}" in out and "unavailable" not in out
    assert (tiny_project / "reports" / "flythrough.mp4").stat().st_size > 1000
    capsys.readouterr()
    assert main(["validate", str(tiny_project / "online")]) == 0
    capsys.readouterr()

    assert main(args[:-2] + ["--flythrough-seconds", "0"]) == 0
    again = capsys.readouterr().out
    ran = [line for line in again.splitlines() if " ran " in line]
    assert not ran, f"a second run redid work: {ran}"
