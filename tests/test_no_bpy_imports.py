"""Every module outside the Blender side imports with bpy and pycolmap unimportable.

Pure maths and formats never import bpy. A module that drives Blender lives in a
``blender/`` package and declares it by importing ``bpy`` at its top level; such a module
may fail to import here, but only because of bpy. Everything in ``mrgrid/`` and
``online_viewer/`` must import, so the viewer installs and runs without either.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mrgrid", "online_viewer", "operators")

PROBE = r"""
import importlib, importlib.abc, json, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("bpy", "pycolmap", "bmesh", "mathutils"):
            raise ImportError(f"{name} blocked by test")
sys.meta_path.insert(0, Block())
out = {}
for mod in json.loads(sys.argv[1]):
    try:
        importlib.import_module(mod)
        out[mod] = "ok"
    except Exception as exc:
        out[mod] = f"{type(exc).__name__}: {exc}"
print(json.dumps(out))
"""


def _modules():
    mods = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = f.relative_to(ROOT).with_suffix("")
            if rel.name == "__main__":
                continue  # runs the command line when imported
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods[".".join(parts)] = f
    return mods


def _imports_bpy_at_top(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        if any(n.split(".")[0] in ("bpy", "bmesh", "mathutils") for n in names):
            return True
    return False


def test_every_non_blender_module_imports_without_bpy_and_pycolmap():
    mods = _modules()
    assert "mrgrid.conventions" in mods or "mrgrid.grid" in mods
    res = subprocess.run([sys.executable, "-c", PROBE, json.dumps(sorted(mods))],
                         capture_output=True, text=True, cwd=ROOT, check=True)
    result = json.loads(res.stdout.strip().splitlines()[-1])
    bad = []
    for mod, status in result.items():
        if status == "ok":
            continue
        bpy_driver = ".blender." in mod and _imports_bpy_at_top(mods[mod])
        if not (bpy_driver and "blocked by test" in status):
            bad.append(f"{mod}: {status}")
    assert not bad, "modules that must import without bpy/pycolmap failed:\n" + "\n".join(bad)
    print(f"{sum(s == 'ok' for s in result.values())}/{len(result)} modules import without bpy/pycolmap")
