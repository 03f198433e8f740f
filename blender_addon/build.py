"""Package the extension with the wheels it needs: ``python -m blender_addon.build [--out DIR]``.

Steps: copy this package's add-on files into a staging folder; vendor the repository's
``mrgrid`` and ``operators`` packages (pure Python, with their shaders, schema and the
scene template) under the add-on's own namespace, ``<add-on>/_vendor/``, with every
import of them rewritten to a relative one (``vendor_source``); put there the third-party
wheels the add-on imports at run time — ``OpenEXR`` (the EXR files; binary, one wheel
per platform) and ``tqdm`` (progress bars; pure) — numpy ships with Blender; write the
manifest with ``wheels = [...]`` and ``platforms = [...]``; then build the zip with
Blender's own extension tool (``blender --command extension build``, or the same tool
run from the bpy module). Wheels come from ``--wheels-from DIR`` when given, else
``pip download`` from the package index.

Why vendored and not a wheel: Blender installs every extension's wheels into one shared
``site-packages``, where a top-level package named ``operators`` (ours) would clash with
any other add-on's. Vendored, the packaged extension adds no top-level module at all
(``bl_ext.<repo>.mrgrid._vendor.operators``); ``mrgrid.paths`` gives the code that
imports modules by name (the step registry) the namespace it runs under.
"""

from __future__ import annotations

import argparse
import ast
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
ADDON_FILES = ("__init__.py", "props.py", "common.py", "operators.py", "bake_operator.py", "ui.py", "README.md")
#: The repository's packages vendored under the add-on, and their data files.
VENDORED = ("mrgrid", "operators")
VENDOR_DIR = "_vendor"
VENDOR_DATA = ("*.glsl", "*.json")
#: Files outside the packages the vendored code reads (``mrgrid.paths``).
VENDOR_EXTRA = ("blend_templates/mrgrid_template.blend",)
#: Third-party wheels bundled (numpy comes with Blender).
THIRD_PARTY = ("openexr", "tqdm")
#: Blender platform name → pip platform tag of the binary wheels.
PLATFORMS = {"linux-x64": "manylinux_2_28_x86_64", "windows-x64": "win_amd64", "macos-arm64": "macosx_11_0_arm64",
             "macos-x64": "macosx_10_15_x86_64"}


def _pinned(name: str) -> str:
    """``name==version`` from constraints.txt, else the bare name."""
    text = (REPO / "constraints.txt").read_text() if (REPO / "constraints.txt").is_file() else ""
    m = re.search(rf"(?im)^{re.escape(name)}==([^\s;#]+)", text)
    return f"{name}=={m.group(1)}" if m else name


def vendor_source(text: str, levels: int, filename: str = "<source>") -> str:
    """``text`` with its absolute imports of the vendored packages made relative.

    ``levels`` is how many dots reach, from the file's package, the folder holding the
    vendored packages: the number of parts of the file's path below that folder
    (``mrgrid/dataset/io.py`` → 3). ``from mrgrid.x import y``
    → ``from ...mrgrid.x import y``; ``import mrgrid.x as z`` → ``from ...mrgrid import x as z``;
    a bare ``import mrgrid`` cannot be made relative and is an error.
    """
    lines = text.splitlines(keepends=True)
    edits = []
    for node in ast.walk(ast.parse(text, filename)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module.split(".")[0] in VENDORED:
            edits.append((node.lineno, re.compile(rf"\bfrom\s+{re.escape(node.module)}\b"),
                          f"from {'.' * levels}{node.module}"))
        elif isinstance(node, ast.Import) and any(a.name.split(".")[0] in VENDORED for a in node.names):
            a = node.names[0]
            if len(node.names) > 1 or not a.asname or "." not in a.name:
                raise ValueError(f"{filename}:{node.lineno}: write 'from {a.name.rpartition('.')[0] or a.name} import …' "
                                 "(a bare import of a vendored package cannot be made relative)")
            parent, _, leaf = a.name.rpartition(".")
            edits.append((node.lineno, re.compile(rf"\bimport\s+{re.escape(a.name)}\s+as\s+{a.asname}\b"),
                          f"from {'.' * levels}{parent} import {leaf} as {a.asname}"))
    for lineno, pattern, repl in edits:
        new, n = pattern.subn(repl, lines[lineno - 1], count=1)
        if n != 1:
            raise ValueError(f"{filename}:{lineno}: cannot rewrite the import on this line")
        lines[lineno - 1] = new
    return "".join(lines)


def vendor(dest: Path) -> list[Path]:
    """Copy ``VENDORED`` (sources rewritten, data files as they are) and ``VENDOR_EXTRA`` into ``dest``."""
    written = []
    for pkg in VENDORED:
        for src in sorted((REPO / pkg).rglob("*")):
            rel = src.relative_to(REPO)
            if "__pycache__" in rel.parts or not src.is_file():
                continue
            out = dest / rel
            if src.suffix == ".py":
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(vendor_source(src.read_text(encoding="utf-8"), len(rel.parts), str(rel)),
                               encoding="utf-8")
            elif any(src.match(p) for p in VENDOR_DATA):
                out.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, out)
            else:
                continue
            written.append(out)
    for rel in VENDOR_EXTRA:
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        written.append(Path(shutil.copy2(REPO / rel, dest / rel)))
    return written


def stage_addon(stage: Path) -> Path:
    """The add-on's files and the vendored packages in ``stage`` (the extension's source folder)."""
    stage.mkdir(parents=True, exist_ok=True)
    for f in ADDON_FILES:
        if f.endswith(".py"):
            text = vendor_source((HERE / f).read_text(encoding="utf-8"), 1, f)
            (stage / f).write_text(text.replace("from .mrgrid", f"from .{VENDOR_DIR}.mrgrid")
                                   .replace("from .operators", f"from .{VENDOR_DIR}.operators"), encoding="utf-8")
        else:
            shutil.copy2(HERE / f, stage / f)
    (stage / VENDOR_DIR).mkdir(exist_ok=True)
    (stage / VENDOR_DIR / "__init__.py").write_text(
        '"""mrgrid\'s own packages, vendored under the add-on (blender_addon/build.py)."""\n', encoding="utf-8")
    vendor(stage / VENDOR_DIR)
    return stage


def collect_wheels(dest: Path, platforms: list[str], wheels_from: Path | None) -> list[Path]:
    """The third-party wheels for ``platforms`` into ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    pip = [sys.executable, "-m", "pip"]
    for name in THIRD_PARTY:
        if wheels_from is not None:
            for w in wheels_from.glob(f"{name.replace('-', '_')}-*.whl"):
                shutil.copy2(w, dest)
            for w in wheels_from.glob(f"{name.capitalize()}-*.whl"):
                shutil.copy2(w, dest)
            continue
        for plat in platforms:
            subprocess.run([*pip, "download", "--no-deps", "--only-binary=:all:", "--python-version", "3.11",
                            "--platform", PLATFORMS[plat], "-q", "-d", str(dest), _pinned(name)], check=True)
    return sorted(dest.glob("*.whl"))


def write_manifest(src: Path, dest: Path, wheels: list[Path], platforms: list[str]) -> Path:
    """The repository's manifest plus ``wheels`` and ``platforms``."""
    text = src.read_text(encoding="utf-8")
    listing = ",\n".join(f'  "./wheels/{w.name}"' for w in wheels)
    plats = ", ".join(f'"{p}"' for p in platforms)
    head, sep, tail = text.partition("[permissions]")
    out = head.rstrip() + f"\n\nplatforms = [{plats}]\nwheels = [\n{listing},\n]\n\n" + sep + tail
    dest.write_text(out, encoding="utf-8")
    return dest


def extension_tool() -> list[str]:
    """Blender's extension command: a ``blender`` binary, else its script inside the bpy module."""
    blender = shutil.which("blender")
    if blender:
        out = subprocess.run([blender, "--version"], capture_output=True, text=True).stdout
        m = re.search(r"Blender (\d+)\.(\d+)", out)
        if m and (int(m.group(1)), int(m.group(2))) >= (4, 2):  # `--command extension` is 4.2+
            return [blender, "--command", "extension"]
    import bpy

    tool = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    return [sys.executable, str(tool)]


def build(out_dir: Path, platforms: list[str], wheels_from: Path | None = None) -> Path:
    """Build ``mrgrid-<version>.zip`` into ``out_dir``; returns its path."""
    with tempfile.TemporaryDirectory(prefix="mrgrid-ext-") as tmp:
        stage = stage_addon(Path(tmp) / "mrgrid")
        wheels = collect_wheels(stage / "wheels", platforms, wheels_from)
        write_manifest(HERE / "blender_manifest.toml", stage / "blender_manifest.toml", wheels, platforms)
        out_dir.mkdir(parents=True, exist_ok=True)
        subprocess.run([*extension_tool(), "build", "--source-dir", str(stage), "--output-dir", str(out_dir)],
                       check=True)
    return max(out_dir.glob("mrgrid-*.zip"), key=lambda p: p.stat().st_mtime)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m blender_addon.build", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(REPO / "dist"), help="output folder of the .zip (default dist/)")
    p.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                   help="platform(s) to bundle binary wheels for (default linux-x64; repeat for more)")
    p.add_argument("--wheels-from", help="take the third-party wheels from this folder instead of downloading")
    a = p.parse_args(argv)
    zip_path = build(Path(a.out), a.platform or ["linux-x64"], Path(a.wheels_from) if a.wheels_from else None)
    print(f"built {zip_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
