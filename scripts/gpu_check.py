"""One prepared run of the GPU numbers (paper Table II, resample speed, a Cycles GPU bake); prints one JSON object.

    .venv/bin/python scripts/gpu_check.py [--size full|tiny] [--project DEMO] [--out DIR]
    scripts/gpu_check.sh [...]      # the same after installing everything (a bare machine)

Parts, each a ``mrgrid`` command in its own process with its own time limit, so that one
that fails (no GPU backend, a driver error) leaves the others' numbers and says why:

1. ``viewer``: two datasets written by ``scripts/viewer_bench_dataset.py`` (no Cycles): the
   demo site's 5 × 5 grid and a 41 × 41 grid over it; ``mrgrid bench viewer`` on each at
   1280 × 720 and 3840 × 2160: IBR + simplified, IBR + full, simple + simplified, simple +
   full fps and the ratios, with the GL renderer string (moderngl through EGL: the GPU's
   driver where there is one, llvmpipe otherwise).
2. ``resample``: ``mrgrid bench resample --only speed`` (6 × 512² faces, k = 16).
3. ``bake``: ``mrgrid bench bake`` of a few grid points at 512² on ``--device auto`` (OptiX,
   else CUDA, HIP …, else the CPU) next to the same points on the CPU: seconds per point
   and FLIP between the two.
4. ``web_viewer``: the web viewer's fps in headless Chromium, when the web viewer exists.

``--size tiny`` makes every part small (16² faces, 320 × 180 and 640 × 360, one bake point):
how the default test suite runs this script on a CPU machine. ``--size full`` is the real
check (about 6–8 minutes on a GPU machine; far longer on 2 CPU cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

SIZES = {
    "full": {"face_size": 512, "resolutions": [(1280, 720), (3840, 2160)], "frames": 240, "full_frames": 48,
             "rounds": 3, "bake_face_size": 512, "bake_points": "0-2", "resample_quick": False},
    "tiny": {"face_size": 16, "resolutions": [(320, 180), (640, 360)], "frames": 8, "full_frames": 2,
             "rounds": 1, "bake_face_size": 16, "bake_points": "0", "resample_quick": True},
}
VIEWER_KEYS = ("ibr_simplified_fps", "ibr_full_fps", "simple_simplified_fps", "simple_full_fps",
               "ibr_to_simple_simplified", "ibr_to_simple_full", "renderer", "points", "peak_rss_mb")


def _mrgrid(*args: str) -> list[str]:
    return [sys.executable, "-m", "mrgrid.cli", *args]


def run_json(cmd: list[str], timeout_s: float) -> dict[str, Any]:
    """Run ``cmd`` (prints one JSON object on stdout); its object, or ``{"error": …}`` naming what failed."""
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout_s:.0f} s", "command": " ".join(cmd[2:])}
    seconds = round(time.monotonic() - t0, 1)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"error": f"exit {r.returncode}: {tail}", "command": " ".join(cmd[2:]), "seconds": seconds}
    text = r.stdout[r.stdout.find("{"):]
    try:
        out = json.loads(text)
    except json.JSONDecodeError:
        return {"error": "no JSON on stdout", "command": " ".join(cmd[2:]), "seconds": seconds}
    out["seconds"] = seconds
    return out


def machine() -> dict[str, Any]:
    out: dict[str, Any] = {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()}
    smi = shutil.which("nvidia-smi")
    if smi:
        r = subprocess.run([smi, "--query-gpu=name,driver_version,memory.total", "--format=csv,noheader"],
                           capture_output=True, text=True)
        out["gpus"] = [line.strip() for line in r.stdout.splitlines() if line.strip()]
    return out


def viewer_part(size: dict[str, Any], work: Path) -> dict[str, Any]:
    ds = work / "ds"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "viewer_bench_dataset.py"), str(ds), "--size", "small",
                        "--face-size", str(size["face_size"]), "--replicate", "41"],
                       cwd=ROOT, capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        return {"error": f"dataset: exit {r.returncode}: {(r.stderr.strip().splitlines() or [''])[-1]}"}
    out: dict[str, Any] = {"dataset_seconds": round(time.monotonic() - t0, 1), "face_size": size["face_size"]}
    full = work / "ds-full_mesh.glb"
    for label, folder in (("5x5", ds), ("41x41", work / "ds-41x41")):
        for w, h in size["resolutions"]:
            res = run_json(_mrgrid("bench", "viewer", str(folder), "--full-mesh", str(full), "--width", str(w),
                                   "--height", str(h), "--frames", str(size["frames"]),
                                   "--full-frames", str(size["full_frames"]), "--rounds", str(size["rounds"]),
                                   "--json"), timeout_s=900)
            out[f"{label}_{w}x{h}"] = {k: res[k] for k in (*VIEWER_KEYS, "seconds", "error") if k in res}
    return out


def resample_part(size: dict[str, Any]) -> dict[str, Any]:
    args = ["bench", "resample", "--only", "speed", "--json", "--face-size", "512", "--k-best", "16"]
    res = run_json(_mrgrid(*args, *(["--quick"] if size["resample_quick"] else [])), timeout_s=900)
    keep = ("seconds_per_point", "min_seconds_per_point", "speed", "error", "seconds")
    return {k: res[k] for k in keep if k in res}


def bake_part(size: dict[str, Any], project: Path | None) -> dict[str, Any]:
    args = ["bench", "bake", "--face-size", str(size["bake_face_size"]), "--points", size["bake_points"],
            "--no-table", "--device", "auto", "--compare-device", "cpu", "--json"]
    if project is not None:
        args += ["--project", str(project)]
    res = run_json(_mrgrid(*args), timeout_s=1800)
    if "error" in res:
        return res
    cmp = res.get("compare", {})
    gpu_s, cpu_s = res.get("seconds_per_point"), cmp.get("seconds_per_point")
    return {"face_size": res.get("face_size"), "points": res.get("points"),
            "auto": {"cycles_device": res.get("cycles_device"), "seconds_per_point": gpu_s,
                     "first_point_seconds": res.get("first_point_seconds")},
            "cpu": {"cycles_device": cmp.get("cycles_device"), "seconds_per_point": cpu_s,
                    "first_point_seconds": cmp.get("first_point_seconds")},
            "speedup_auto_vs_cpu": (cpu_s / gpu_s) if gpu_s and cpu_s else None,
            "flip_auto_vs_cpu": cmp.get("flip_mean"), "seconds": res.get("seconds")}


def web_part() -> dict[str, Any]:
    web = ROOT / "online_viewer" / "web"
    if not (web / "package.json").is_file():
        return {"skipped": "no web viewer in this checkout (online_viewer/web/)"}
    return {"skipped": "the web viewer has no fps bench yet"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--size", choices=sorted(SIZES), default="full", help="full = the real check; tiny = a smoke run")
    p.add_argument("--project", type=Path, help="a demo project for the bake part (default: generate a tiny one)")
    p.add_argument("--out", type=Path, help="also write gpu_check.json here")
    p.add_argument("--parts", default="viewer,resample,bake,web", help="comma-separated subset of the parts")
    a = p.parse_args(argv)
    size, parts = SIZES[a.size], set(a.parts.split(","))
    t0 = time.monotonic()
    result: dict[str, Any] = {"size": a.size, "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="mrgrid-gpu-check-") as tmp:
        if "viewer" in parts:
            result["viewer"] = viewer_part(size, Path(tmp))
        if "resample" in parts:
            result["resample"] = resample_part(size)
        if "bake" in parts:
            result["bake"] = bake_part(size, a.project)
        if "web" in parts:
            result["web_viewer"] = web_part()
    result["seconds"] = round(time.monotonic() - t0, 1)
    text = json.dumps(result, indent=2)
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "gpu_check.json").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
