"""Disk full: each writing step, run with a file size limit (RLIMIT_FSIZE, SIGXFSZ ignored, so a write past
it fails with EFBIG as on a full disk), stops with one line naming the file, leaves no temporary file,
records nothing it did not finish, and once the limit is lifted resumes to the outputs of a run that never
ran out of space.

A file size limit rather than a full file system: it needs no root and no mount, and it fails writes the
same way (the errno differs: EFBIG, not ENOSPC; ``mrgrid.atomic.DISK_FULL_ERRNOS`` treats them alike).
The limit is half the largest file the step writes, so the step fails part-way, after some of its outputs
are finished. Reconstruct is not here: its inputs are the tiny demo's, and SfM on them takes minutes; its
outputs go through the same ``mrgrid.atomic`` writers."""

from __future__ import annotations

import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.bad_inputs_base import make_site
from tests.helpers.kill_harness import output_digests, recorded_problems, temporary_files

ROOT = Path(__file__).resolve().parents[1]
#: Step → (outputs removed from the base first so that the step has work, extra options).
STEPS = {
    "complete-sky": (("sky",), ()),
    "resample": (("real_views",), ()),
    "simplify": (("online",), ()),
    "package": (("online/manifest.json", "online/points", "online/package.json"), ()),
    "bake": (("mr_views",), ("--samples", "4")),
}


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = make_site(tmp_path_factory.mktemp("disk_full") / "site")
    r = _mrgrid("simplify", root)  # package needs the mesh
    assert r.returncode == 0, r.stderr
    return root


def _mrgrid(step: str, project: Path, *extra: str, limit: int | None = None) -> subprocess.CompletedProcess:
    def cap() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.run([sys.executable, "-m", "mrgrid.cli", step, str(project), "--progress", "none", *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=600,
                          preexec_fn=cap if limit is not None else None)


def _copy(site: Path, dst: Path, remove: tuple[str, ...]) -> Path:
    shutil.copytree(site, dst)
    for rel in remove:
        p = dst / rel
        shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)
    return dst


@pytest.mark.parametrize("step", list(STEPS))
def test_a_step_out_of_space_stops_naming_the_file_and_resumes(step, site, tmp_path):
    if step == "bake":
        pytest.importorskip("bpy")
    remove, extra = STEPS[step]
    ref = _copy(site, tmp_path / "ref", remove)
    before = {p for p in ref.rglob("*") if p.is_file()}
    r = _mrgrid(step, ref, *extra)
    assert r.returncode == 0, r.stderr
    written = [p for p in ref.rglob("*") if p.is_file() and p not in before and "reports" not in p.parts]
    limit = max(p.stat().st_size for p in written) // 2

    p = _copy(site, tmp_path / "p", remove)
    r = _mrgrid(step, p, *extra, limit=limit)
    lines = [x for x in r.stderr.splitlines() if x.strip() and not x.startswith(("INFO", "WARNING"))]
    assert r.returncode == 1, r.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("mrgrid: error: "), r.stderr[-2000:]
    assert "no space left to write it" in lines[0] and str(p) in lines[0], lines[0]
    print(f"{step}: limit {limit} bytes: {lines[0]}")
    assert temporary_files(p) == []
    assert recorded_problems(p) == []

    r = _mrgrid(step, p, *extra)  # space freed: the run resumes
    assert r.returncode == 0, r.stderr[-2000:]
    want, got = output_digests(ref), output_digests(p)
    assert sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k)) == []
