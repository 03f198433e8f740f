"""``run_simplify`` and ``simplify_status``: step ``simplify`` as ``mrgrid run``, the CLI and the add-on call it (see the package's docstring)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrgrid import meshes
from mrgrid.atomic import sha256_file, write_json
from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus

if TYPE_CHECKING:
    pass
from operators.simplify.decimate import simplify_meshes
from operators.simplify.options import MESH_FILE, STATE_FILE, STEP, SimplifyOptions


# --------------------------------------------------------------------------- inputs
def find_inputs(project: Project, options: SimplifyOptions) -> dict[str, list[Path]]:
    """{"real": [file], "virtual": [files]} the step would read; InputError when a part is absent."""
    out: dict[str, list[Path]] = {"real": [], "virtual": []}
    if options.include_real:
        try:
            out["real"] = [meshes.real_mesh_path(project)]
        except InputError as exc:
            raise InputError(exc.path, f"{exc.message}; pass --no-include-real to simplify the "
                             "virtual model alone") from None
    if options.include_virtual:
        out["virtual"] = _virtual_files(project.path("virtual"))
    return out


def _virtual_files(folder: Path) -> list[Path]:
    files = sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []
    readable = [p for p in files if p.suffix.lower() in meshes.MESH_SUFFIXES]
    stems = {p.stem for p in readable}
    for p in files:
        if p.suffix.lower() in meshes.NEEDS_EXPORT and p.stem not in stems:
            meshes.load_mesh(p)  # raises the "export it as glTF" error naming the file
    if not readable:
        raise InputError(folder, "no virtual model (.glb, .gltf, .obj, .ply); "
                                 "pass --no-include-virtual to simplify the real mesh alone")
    return readable


def fingerprint(files: list[Path], options: SimplifyOptions) -> str:
    """SHA-256 over the options and the input files' contents."""
    h = hashlib.sha256(json.dumps(options_to_dict(options), sort_keys=True).encode())
    for f in files:
        h.update(f.name.encode() + sha256_file(f).encode())
    return h.hexdigest()


# --------------------------------------------------------------------------- the step
def _current_state(project: Project, fp: str) -> dict[str, Any] | None:
    state_path, mesh_path = project.path("online", STATE_FILE), project.path("online", MESH_FILE)
    try:
        state = json.loads(state_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if state.get("fingerprint") != fp or not mesh_path.is_file() or sha256_file(mesh_path) != state.get("mesh_sha256"):
        return None
    return state


def simplify_status(project: Project, options: SimplifyOptions) -> StepStatus:
    """Complete when online/mesh.glb exists and was made from the current inputs and options."""
    try:
        files = [p for v in find_inputs(project, options).values() for p in v]
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    state = _current_state(project, fingerprint(files, options))
    if state is None:
        return StepStatus(False, "online/mesh.glb missing or stale")
    t = state["triangles"]
    return StepStatus(True, f"{t['simplified']} triangles ({t['ratio']:.2%} of {t['merged']})")


def run_simplify(project: Project, options: SimplifyOptions, progress: Progress) -> StepResult:
    """Merge, decimate, measure and write online/mesh.glb (module docstring)."""
    options.validate()
    inputs = find_inputs(project, options)
    files = [p for v in inputs.values() for p in v]
    fp = fingerprint(files, options)
    mesh_path = project.path("online", MESH_FILE)
    progress.set_total(len(files) + 3)
    state = _current_state(project, fp)
    if state is None:
        grid = project.load().grid
        parts = {}
        for kind, paths in inputs.items():  # every part read and checked before anything is written
            parts[kind] = []
            for p in paths:
                parts[kind].append(meshes.load_mesh(p))
                meshes.check_site_mesh(parts[kind][-1], p, grid if kind == "real" else None)
                progress.advance(note=p.name)
        mesh, report = simplify_meshes(parts, options, progress, grid)
        meshes.write_glb(mesh_path, mesh)
        rel = {k: [p.relative_to(project.root).as_posix() for p in v] for k, v in inputs.items()}
        state = {"fingerprint": fp, "mesh_sha256": sha256_file(mesh_path), "inputs": rel, **report,
                 "source": _source(rel, report), "options": options_to_dict(options)}
        write_json(project.path("online", STATE_FILE), state)
    else:
        progress.advance(len(files) + 3, note="up to date")
    report = {k: v for k, v in state.items() if k != "fingerprint"}
    return StepResult(STEP, outputs=[mesh_path, project.path("online", STATE_FILE)], report=report)


def _source(rel: dict[str, list[str]], report: dict[str, Any]) -> str:
    parts = " + ".join(k for k, v in rel.items() if v)
    t = report["triangles"]
    return (f"simplify: {parts} ({t['merged']} triangles), quadric decimation to "
            f"{t['ratio']:.2%} ({t['simplified']} triangles)")


def read_state(project: Project) -> dict[str, Any] | None:
    """online/simplify.json as written by the step (the package step copies its source line)."""
    try:
        return json.loads(project.path("online", STATE_FILE).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
