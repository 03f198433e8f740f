"""``mrgrid export-web``: the browser viewer and one dataset as a static folder.

``OUT/`` holds the viewer's files (``index.html`` …) and ``OUT/data/`` the dataset: its
``manifest.json`` byte for byte and exactly the files it lists, plus the live scene's files
where present (``live_files``: ``live.json``, ``lighting.json``, the models), so any static
host (or ``python -m http.server``) serves it with no server code: the page loads
``data/manifest.json`` (and ``data/live.json``) relative to itself. The folder is built beside ``OUT`` under a
temporary name and renamed into place when complete; with ``overwrite`` the old ``OUT``
is replaced only then, so an interrupted export leaves the old folder (or none).
"""

from __future__ import annotations

import json
import os
import posixpath
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from mrgrid.atomic import TEMP_MARK
from mrgrid.dataset import (
    MANIFEST_FILE,
    ManifestError,
    manifest_file_refs,
    manifest_path,
    read_manifest,
    verify_files,
)
from mrgrid.dataset.schema import path_problem
from mrgrid.errors import InputError
from mrgrid.progress import Progress

DATA_DIR = "data"
LIVE_SCENE, LIGHTING = "live.json", "lighting.json"


@dataclass(frozen=True, kw_only=True)
class ExportWebOptions:
    """What ``mrgrid export-web`` may do."""

    overwrite: bool = False
    """Replace OUT when it exists and is not empty (only once the new folder is complete)."""
    verify: bool = True
    """Check every listed file's size and SHA-256 before exporting (refuse a damaged dataset)."""


def export_web(dataset: str | Path, out: str | Path, options: ExportWebOptions | None = None,
               assets: str | Path | None = None, progress: Progress | None = None) -> Path:
    """Write the static folder ``out`` (module docstring) for ``dataset``; returns ``out``.

    ``assets`` is the built viewer (default ``online_viewer/web/dist``). Raises
    ``InputError`` for an invalid dataset or a non-empty ``out`` without ``overwrite``."""
    options = options or ExportWebOptions()
    progress = progress or Progress.silent("export-web")
    manifest_file = manifest_path(dataset)
    manifest = read_manifest(manifest_file)
    root = manifest_file.parent
    if options.verify and (issues := verify_files(manifest, root, checksums=True, images=False)):
        raise ManifestError(issues)
    assets = _assets(assets)
    out = Path(out)
    _check_out(out, root, assets, options.overwrite)
    paths = sorted({ref.path for _, _, ref in manifest_file_refs(manifest)} | set(live_files(root)))
    progress.set_total(len(paths) + 2)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}{TEMP_MARK}-", dir=out.parent))
    try:
        shutil.copytree(assets, tmp, ignore=shutil.ignore_patterns(".*"), dirs_exist_ok=True)
        progress.advance(note="viewer")
        data = tmp / DATA_DIR
        data.mkdir(exist_ok=True)
        shutil.copy2(manifest_file, data / MANIFEST_FILE)
        progress.advance(note=MANIFEST_FILE)
        for rel in paths:
            _copy_listed(root, rel, data / rel)
            progress.advance()
        _move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def live_files(root: str | Path) -> list[str]:
    """The live objects' files beside the manifest (docs/live-objects.md) that exist, as safe
    relative paths: ``lighting.json``, ``live.json`` and the models it names (with a
    ``.gltf``'s relative buffers and images). A scene that does not parse gives only itself,
    so the viewer can say what is wrong with it."""
    root = Path(root)
    out = [name for name in (LIGHTING, LIVE_SCENE) if (root / name).is_file()]
    if LIVE_SCENE not in out:
        return out
    try:
        models = json.loads((root / LIVE_SCENE).read_text(encoding="utf-8")).get("models") or {}
        refs = [m for m in models.values() if isinstance(m, str)]
    except (OSError, ValueError, AttributeError):
        return out
    for rel in refs:
        out += _model_files(root, rel)
    return sorted(set(out))


def _model_files(root: Path, rel: str) -> list[str]:
    if path_problem(rel) is not None or not (root / rel).is_file():
        return []
    found = [rel]
    if rel.lower().endswith(".gltf"):
        try:
            doc = json.loads((root / rel).read_text(encoding="utf-8"))
            uris = [d.get("uri") for d in (doc.get("buffers") or []) + (doc.get("images") or [])]
        except (OSError, ValueError, AttributeError):
            return found
        for uri in uris:
            if isinstance(uri, str) and not uri.startswith("data:"):
                p = posixpath.normpath(posixpath.join(posixpath.dirname(rel), unquote(uri)))
                if path_problem(p) is None and (root / p).is_file():
                    found.append(p)
    return found


def _assets(assets: str | Path | None) -> Path:
    if assets is None:
        from online_viewer.web_assets import web_dist

        return web_dist()
    assets = Path(assets).resolve()
    if not (assets / "index.html").is_file():
        raise InputError(assets, "no index.html here (not a built web viewer)")
    return assets


def _check_out(out: Path, root: Path, assets: Path, overwrite: bool) -> None:
    """Refuse an OUT that is a file, is non-empty without ``overwrite``, or overlaps the inputs."""
    real = out.resolve()
    for name, src in (("dataset", root.resolve()), ("web viewer", assets)):
        if src.is_relative_to(real) or real.is_relative_to(src):
            raise InputError(out, f"overlaps the {name} folder {src}: choose an OUT outside it")
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise InputError(out, "exists and is not empty: pass --overwrite to replace it")


def _copy_listed(root: Path, rel: str, target: Path) -> None:
    src = root / rel
    if not src.is_file():
        raise InputError(src, "listed in the manifest but missing")
    if not src.resolve().is_relative_to(root.resolve()):
        raise InputError(src, "resolves outside the dataset folder (symbolic link)")
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, target)


def _move_into_place(tmp: Path, out: Path) -> None:
    """Rename the finished ``tmp`` onto ``out``; an existing ``out`` goes only after that."""
    os.chmod(tmp, 0o755)  # mkdtemp makes 0700; the export is for a web server to read
    if not out.exists():
        os.replace(tmp, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}{TEMP_MARK}-old-", dir=out.parent))
    os.replace(out, old / "old")
    try:
        os.replace(tmp, out)
    except BaseException:
        os.replace(old / "old", out)
        old.rmdir()
        raise
    shutil.rmtree(old, ignore_errors=True)
