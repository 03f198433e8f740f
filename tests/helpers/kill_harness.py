"""Crash consistency, measured: run the pipeline's writing steps with SIGKILLs at random moments.

``kill_run(project, plan, seed)`` runs each phase of ``plan`` (a step's command line and how many
kills it gets) as a subprocess of ``mrgrid … --progress lines``. An attempt is killed, with its
whole process group (Blender, Dask workers), at a random moment: mostly a random time after a
random share of its progress events (so kills land inside the work on any machine speed), sometimes
during start-up, and sometimes aimed at a write: the moment a new temporary file shows up after
the event (the project's folders polled every few hundred microseconds). After each kill the harness records whether a write was in flight (a temporary
file of ``mrgrid.atomic`` that was not there before the attempt) and checks that nothing the project
records as done is wrong (``recorded_problems``). Once a phase's kills are spent its command runs to
completion; a later phase starts from whatever the killed ones left.

``output_digests(root)`` is what must come out identical to an uninterrupted run: the SHA-256 of
every file but ``logs/``, ``reports/`` and the lock, JSON files first stripped of the keys that
hold wall times and dates (``VOLATILE_KEYS``). ``temporary_files(root)`` must be empty at the end.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.atomic import TEMP_MARK, sha256_file

ROOT = Path(__file__).resolve().parents[2]
#: Keys whose values are wall times, dates or run ids: they differ between any two runs (``farm_run``: the
#: id of the farm run that baked a point, recorded so that its result is taken once).
VOLATILE_KEYS = frozenset({"seconds", "timings_s", "created_utc", "started_utc", "farm_run"})
#: Folders and files that are not outputs (logs, timing reports, the lock while held).
NOT_OUTPUTS = ("logs", "reports", ".mrgrid-lock", "evaluation")
#: Outputs not compared bit for bit: COLMAP's binary model (``reconstruction/colmap/``) is not
#: bit-reproducible when a killed multi-threaded mapper starts again; what the pipeline takes from it
#: (``reconstruction/poses.json``, the points, everything downstream) is compared.
NOT_COMPARED = ("reconstruction/colmap/",)
#: Share of kills sent during start-up (before the first progress event) instead of inside the work.
STARTUP_SHARE = 0.15
#: Share of kills aimed at a write: sent the moment a new temporary file appears after the event.
WRITE_SHARE = 0.4


@dataclass(frozen=True)
class Phase:
    """One command of the run and the kills it gets."""

    name: str
    """A label (the step's name; ``farm-bake`` for the farm)."""
    argv: tuple[str, ...]
    """``mrgrid`` arguments, ``{project}`` for the project folder."""
    kills: int
    """Kills to send before the command is let finish."""
    finish: bool = True
    """Run the command to completion after its kills (off: the next phase resumes what they left)."""


@dataclass
class Kill:
    phase: str
    after_event: int | None
    """The progress event (done count) it followed; None for a start-up kill."""
    delay_s: float
    mid_write: bool
    temporaries: int


@dataclass
class KillReport:
    kills: list[Kill] = field(default_factory=list)
    finished_early: dict[str, int] = field(default_factory=dict)
    """Attempts that ended on their own before their kill moment, per phase."""
    problems: list[str] = field(default_factory=list)
    """What ``recorded_problems`` found after any kill (must stay empty)."""
    seconds: float = 0.0

    def summary(self) -> dict:
        per: dict[str, dict[str, int]] = {}
        for k in self.kills:
            row = per.setdefault(k.phase, {"kills": 0, "mid_write": 0})
            row["kills"] += 1
            row["mid_write"] += int(k.mid_write)
        return {"kills": len(self.kills), "mid_write": sum(k.mid_write for k in self.kills),
                "startup_kills": sum(k.after_event is None for k in self.kills), "per_phase": per,
                "finished_before_the_kill": self.finished_early, "problems": self.problems,
                "seconds": round(self.seconds, 1)}


def default_plan(kills: int = 2, reconstruct_kills: int = 1) -> list[Phase]:
    """Every writing step, ``kills`` each (reconstruct, whose SfM starts again after each, ``reconstruct_kills``),
    the bake split between ``mrgrid bake`` and the farm (which resumes it)."""
    return [
        Phase("reconstruct", ("reconstruct", "{project}"), reconstruct_kills),
        Phase("complete-sky", ("complete-sky", "{project}"), kills),
        Phase("resample", ("resample", "{project}"), kills),
        Phase("bake", ("bake", "{project}"), kills, finish=False),
        Phase("farm-bake", ("farm", "bake", "{project}", "--local", "1"), kills),
        Phase("bake-finish", ("bake", "{project}"), 0),
        Phase("simplify", ("simplify", "{project}"), kills),
        Phase("package", ("package", "{project}"), kills),
    ]


def kill_run(project: Path, plan: list[Phase], seed: int, timeout_s: float = 900.0) -> KillReport:
    """Run ``plan`` on ``project`` with its kills (module docstring); raises when a final run fails."""
    rng = np.random.default_rng(seed)
    report, t0 = KillReport(), time.monotonic()
    for phase in plan:
        argv = [a.replace("{project}", str(project)) for a in phase.argv]
        landed = 0
        while landed < phase.kills:
            kill = _attempt(project, argv, phase.name, rng, timeout_s)
            if kill is None:
                report.finished_early[phase.name] = report.finished_early.get(phase.name, 0) + 1
                break  # the step is complete: its remaining kills have nothing to land on
            report.kills.append(kill)
            landed += 1
            report.problems += [f"after kill {len(report.kills)} ({phase.name}): {p}" for p in recorded_problems(project)]
        r = _mrgrid(argv, timeout_s) if phase.finish else None
        if r is not None and r.returncode != 0:
            raise AssertionError(f"{phase.name} failed after its kills:\n{r.stderr[-3000:]}")
    report.seconds = time.monotonic() - t0
    return report


def _mrgrid(argv: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mrgrid.cli", *argv, "--progress", "none"], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout_s)


def _attempt(project: Path, argv: list[str], name: str, rng: np.random.Generator,
             timeout_s: float) -> Kill | None:
    """One attempt killed at a random moment; None when it finished first."""
    before = set(temporary_files(project))
    startup = rng.random() < STARTUP_SHARE
    share = float(rng.random())  # the kill follows the first event with done ≥ share × total
    delay = float(rng.uniform(0.0, 2.0 if startup else 0.4))
    at_write = not startup and rng.random() < WRITE_SHARE
    proc = subprocess.Popen([sys.executable, "-m", "mrgrid.cli", *argv, "--progress", "lines"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    events: queue.Queue = queue.Queue()
    threading.Thread(target=_read_events, args=(proc.stderr, events), daemon=True).start()
    deadline, after = time.monotonic() + timeout_s, None
    while not startup:
        try:
            done, total = events.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty as exc:
            raise AssertionError(f"{name}: no progress within {timeout_s} s") from exc
        if done is None:  # the stream ended: the process exits
            proc.wait()
            return None
        if done >= int(share * total):
            after = done
            break
    if at_write:
        delay = _wait_for_a_write(project, before, proc, 5.0)
    else:
        time.sleep(delay)
    if proc.poll() is not None:
        return None
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    new = [p for p in temporary_files(project) if p not in before]
    return Kill(name, after, delay, bool(new), len(new))


def _wait_for_a_write(project: Path, before: set[str], proc: subprocess.Popen, limit_s: float) -> float:
    """Poll the project's folders until a temporary file not in ``before`` appears (or the process ends,
    or ``limit_s`` passes); the seconds waited."""
    t0 = walked = time.monotonic()
    folders = [Path(d) for d, _, _ in os.walk(project)]
    while time.monotonic() - t0 < limit_s and proc.poll() is None:
        for folder in folders:
            try:
                names = os.listdir(folder)
            except OSError:
                continue
            if any(TEMP_MARK in n and (folder / n).relative_to(project).as_posix() not in before for n in names):
                return time.monotonic() - t0
        if time.monotonic() - walked > 0.5:
            folders, walked = [Path(d) for d, _, _ in os.walk(project)], time.monotonic()  # folders made since
    return time.monotonic() - t0


def _read_events(stream, events: queue.Queue) -> None:
    """Put (done, total) for every ``… done=N total=M …`` progress line; (None, 0) at the end."""
    for line in stream:
        fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
        if "done" in fields and "total" in fields:
            try:
                events.put((int(fields["done"]), int(fields["total"])))
            except ValueError:
                pass
    events.put((None, 0))


# --------------------------------------------------------------------------- what is checked
def temporary_files(root: Path) -> list[str]:
    """Relative paths of every temporary file or folder (``TEMP_MARK``) under ``root``."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        for name in [*dirnames, *filenames]:
            if TEMP_MARK in name:
                out.append((Path(dirpath) / name).relative_to(root).as_posix())
    return sorted(out)


def output_digests(root: Path) -> dict[str, str]:
    """{relative path: SHA-256} of every output file; JSON stripped of ``VOLATILE_KEYS`` first."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if here == root:
            dirnames[:] = [d for d in dirnames if d not in NOT_OUTPUTS]
        for name in filenames:
            p = here / name
            rel = p.relative_to(root).as_posix()
            if rel in NOT_OUTPUTS or TEMP_MARK in name or rel.startswith(NOT_COMPARED):
                continue
            if p.suffix == ".json":
                text = json.dumps(_strip(json.loads(p.read_text(encoding="utf-8"))), sort_keys=True)
                out[rel] = hashlib.sha256(text.encode()).hexdigest()
            else:
                out[rel] = sha256_file(p)
    return out


def _strip(node):
    if isinstance(node, dict):
        return {k: _strip(v) for k, v in node.items() if k not in VOLATILE_KEYS}
    if isinstance(node, list):
        return [_strip(v) for v in node]
    return node


def recorded_problems(root: Path) -> list[str]:
    """Records that claim a file the file does not match: views indexes, the package state, the
    manifest, the simplified mesh's state (each a step's "done" record)."""
    problems: list[str] = []
    for folder in ("real_views", "mr_views"):
        index = _json(root / folder / "views.json", problems)
        for n, rec in (index or {}).get("points", {}).items():
            problems += _mismatch(root / folder / rec["file"], rec["sha256"], f"{folder} point {n}")
    state = _json(root / "online" / "package.json", problems)
    for n, rec in (state or {}).get("points", {}).items():
        for rel, digest in rec.get("files", {}).items():
            problems += _mismatch(root / "online" / rel, digest, f"package point {n}")
    manifest = root / "online" / "manifest.json"
    if manifest.is_file():
        from mrgrid.dataset import read_manifest, verify_files

        problems += [str(i) for i in verify_files(read_manifest(root / "online"), root / "online", images=False)]
    simplified = _json(root / "online" / "simplify.json", problems)
    if simplified:
        problems += _mismatch(root / "online" / "mesh.glb", simplified["mesh_sha256"], "simplify")
    return problems


def _mismatch(path: Path, digest: str, what: str) -> list[str]:
    if not path.is_file():
        return [f"{what}: recorded {path.name} is missing"]
    return [] if sha256_file(path) == digest else [f"{what}: {path.name} differs from its record"]


def _json(path: Path, problems: list[str]):
    """The record's JSON; None when there is none; a record that does not parse is a problem (torn)."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        problems.append(f"{path.name}: unreadable record ({exc})")
        return None
