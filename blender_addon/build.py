"""Package the extension with the wheels it needs: ``python -m blender_addon.build [--out DIR]``.

Steps: copy this package's add-on files into a staging folder; put there the wheels the
add-on imports at run time — ``mrgrid`` itself (built from this repository: the
``mrgrid`` and ``operators`` packages, pure Python), ``OpenEXR`` (the EXR files; binary,
one wheel per platform) and ``tqdm`` (progress bars; pure) — numpy ships with Blender;
write the manifest with ``wheels = [...]`` and ``platforms = [...]``; then build the zip
with Blender's own extension tool (``blender --command extension build``, or the same
tool run from the bpy module). Wheels come from ``--wheels-from DIR`` when given, else
``pip download`` from the package index (``pip wheel`` for mrgrid).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
ADDON_FILES = ("__init__.py", "props.py", "operators.py", "ui.py", "README.md")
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


def collect_wheels(dest: Path, platforms: list[str], wheels_from: Path | None) -> list[Path]:
    """The wheels into ``dest``: mrgrid (built here) and the third-party ones for ``platforms``."""
    dest.mkdir(parents=True, exist_ok=True)
    pip = [sys.executable, "-m", "pip"]
    subprocess.run([*pip, "wheel", "--no-deps", "-q", "-w", str(dest), str(REPO)], check=True)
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
        stage = Path(tmp) / "mrgrid"
        stage.mkdir()
        for f in ADDON_FILES:
            shutil.copy2(HERE / f, stage / f)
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
