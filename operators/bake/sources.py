"""Which files a bake imports into its scene: the real mesh and one file per virtual model (no bpy)."""

from __future__ import annotations

from pathlib import Path

from mrgrid.errors import InputError
from mrgrid.project import Project

REAL_MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".fbx", ".stl")
#: Formats of virtual models, in order of preference when one model comes in several.
VIRTUAL_SUFFIXES = (".blend", ".glb", ".gltf", ".fbx", ".obj")
#: How a .blend file starts: plain, gzip-compressed, or zstd-compressed (Blender ≥ 3.0).
BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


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


def check_sources(project: Project, grid) -> None:
    """Read and check what the bake imports, before Blender starts: the real mesh (when trimesh reads its
    format: readable, triangles, finite, in metres where the grid is: ``mrgrid.meshes.check_site_mesh``), each
    glTF/OBJ virtual model (readable, with triangles, of a site's size) and each .blend's header; an
    ``InputError`` names the file."""
    from mrgrid import meshes

    real = real_mesh_source(project)
    if real is not None and real.suffix.lower() in meshes.MESH_SUFFIXES:
        meshes.check_site_mesh(meshes.load_mesh(real), real, grid)
    for path in virtual_sources(project):
        suffix = path.suffix.lower()
        if suffix == ".blend":
            with open(path, "rb") as fh:
                head = fh.read(len(BLEND_MAGIC[0]))
            if not head.startswith(BLEND_MAGIC):
                raise InputError(path, "not a Blender file (no BLENDER header, nor a gzip or zstd compressed one)")
        elif suffix in meshes.MESH_SUFFIXES:
            meshes.check_site_mesh(meshes.load_mesh(path), path)
