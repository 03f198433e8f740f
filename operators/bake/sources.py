"""Which files a bake imports into its scene: the real mesh and one file per virtual model (no bpy)."""

from __future__ import annotations

from pathlib import Path

from mrgrid.errors import InputError
from mrgrid.project import Project

REAL_MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".fbx", ".stl")
#: Formats of virtual models, in order of preference when one model comes in several.
VIRTUAL_SUFFIXES = (".blend", ".glb", ".gltf", ".fbx", ".obj")


def real_mesh_source(project: Project) -> Path | None:
    """The real mesh the other steps use (``mrgrid.meshes.real_mesh_path``: reconstruct's
    checked copy in the site frame first); else ``inputs/real_mesh.*`` in a format only
    Blender reads (FBX, STL); None when there is none."""
    from mrgrid.meshes import real_mesh_path

    try:
        return real_mesh_path(project)
    except InputError:
        pass
    for suffix in REAL_MESH_SUFFIXES:
        p = project.path("inputs", "real_mesh" + suffix)
        if p.is_file():
            return p
    return None


def virtual_sources(project: Project) -> list[Path]:
    """One file per model in ``inputs/virtual`` (a .blend preferred to an export of the same name)."""
    folder = project.path("virtual")
    if not folder.is_dir():
        return []
    best: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        s = p.suffix.lower()
        if p.is_file() and s in VIRTUAL_SUFFIXES:
            cur = best.get(p.stem)
            if cur is None or VIRTUAL_SUFFIXES.index(s) < VIRTUAL_SUFFIXES.index(cur.suffix.lower()):
                best[p.stem] = p
    return [best[k] for k in sorted(best)]
