"""Imports into the bake's scene: the real mesh, virtual models, capture poses, grid markers (imports bpy).

The collections and the rules that keep the artist's work are ``operators.bake.blender.scene``'s:
each import replaces only the objects mrgrid made from *the same file* (custom
properties ``mrgrid_role`` and ``mrgrid_source``); ``setup_project`` makes a scene ready
to bake a project without touching Lighting, the world's strength or rotation, or
anything else the artist made.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import bpy

from mrgrid.errors import InputError
from mrgrid.project import Project
from operators.bake.blender.scene import (
    CATCHER_ALBEDO,
    CATCHER_MATERIAL,
    REAL,
    ROLE,
    SOURCE,
    VIRTUAL,
    ensure_collections,
    tag,
)
from operators.bake.sources import VIRTUAL_SUFFIXES

GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME"}


def _layer_collection(lc: bpy.types.LayerCollection, col: bpy.types.Collection):
    if lc.collection == col:
        return lc
    for child in lc.children:
        found = _layer_collection(child, col)
        if found is not None:
            return found
    return None


@contextlib.contextmanager
def _active_collection(col: bpy.types.Collection):
    """Make ``col`` the active collection (importers put new objects there)."""
    vl = bpy.context.view_layer
    keep = vl.active_layer_collection
    lc = _layer_collection(vl.layer_collection, col)
    if lc is not None:
        vl.active_layer_collection = lc
    try:
        yield
    finally:
        with contextlib.suppress(ReferenceError, TypeError):
            vl.active_layer_collection = keep


def _legacy_op(addon: str, category: str, name: str):
    """An importer of a legacy add-on (Blender < 4: ``import_mesh.ply``), enabled on demand."""
    import addon_utils

    addon_utils.enable(addon, default_set=False)
    return getattr(getattr(bpy.ops, category), name)


def _has_op(op) -> bool:
    """Whether an operator exists (``bpy.ops`` makes up any name until it is called)."""
    try:
        op.get_rna_type()
    except (KeyError, AttributeError):
        return False
    return True


def _run_importer(path: Path) -> None:
    suffix = path.suffix.lower()
    fp = str(path)
    wm = bpy.ops.wm
    if suffix == ".ply":
        (wm.ply_import if _has_op(wm.ply_import) else _legacy_op("io_mesh_ply", "import_mesh", "ply"))(filepath=fp)
    elif suffix == ".obj":  # mesh files are in site ENU metres (Z up): keep their axes
        wm.obj_import(filepath=fp, forward_axis="Y", up_axis="Z")
    elif suffix in (".glb", ".gltf"):
        bpy.ops.import_scene.gltf(filepath=fp)  # glTF is Y-up by specification; the importer converts
    elif suffix == ".fbx":
        bpy.ops.import_scene.fbx(filepath=fp)
    elif suffix == ".stl":
        (wm.stl_import if _has_op(wm.stl_import) else _legacy_op("io_mesh_stl", "import_mesh", "stl"))(filepath=fp)
    else:
        raise InputError(path, f"unsupported format {suffix!r}")


def _import_into(col: bpy.types.Collection, path: Path) -> list[bpy.types.Object]:
    if not path.is_file():
        raise InputError(path, "file not found")
    before = set(bpy.data.objects)
    with _active_collection(col):
        try:
            _run_importer(path)
        except RuntimeError as exc:
            raise InputError(path, f"the importer failed: {str(exc).strip().splitlines()[-1]}") from None
    new = [ob for ob in bpy.data.objects if ob not in before]
    for ob in new:  # importers link to the active collection; make sure
        if col not in ob.users_collection:
            col.objects.link(ob)
        for other in list(ob.users_collection):
            if other != col:
                other.objects.unlink(ob)
    return new


def has_geometry(objects) -> bool:
    """True when any object carries renderable geometry (a mesh needs faces)."""
    for ob in objects:
        if ob.type == "MESH" and len(ob.data.polygons) > 0:
            return True
        if ob.type in GEOMETRY_TYPES - {"MESH"}:
            return True
    return False


def remove_objects(objects) -> None:
    for ob in list(objects):
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if data is not None and data.users == 0 and isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)


def _source_key(path: Path, project: Project | None) -> str:
    p = Path(path).resolve()
    if project is not None:
        with contextlib.suppress(ValueError):
            return p.relative_to(project.root.resolve()).as_posix()
    return str(p)


def catcher_material(mesh: bpy.types.Mesh) -> bpy.types.Material:
    """A diffuse material for a real mesh: its first colour attribute, else mid-grey."""
    attrs = getattr(mesh, "color_attributes", None)
    attr = attrs[0].name if attrs is not None and len(attrs) else None
    name = CATCHER_MATERIAL + (f"_{attr}" if attr else "")
    mat = bpy.data.materials.get(name)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(name)
    tag(mat, "material")
    if mat.node_tree is None:
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (CATCHER_ALBEDO, CATCHER_ALBEDO, CATCHER_ALBEDO, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    if attr:
        node = nt.nodes.new("ShaderNodeAttribute")
        node.attribute_type = "GEOMETRY"
        node.attribute_name = attr
        nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    return mat


def import_real_mesh(scene: bpy.types.Scene, path: Path, project: Project | None = None) -> list[bpy.types.Object]:
    """Import the real mesh into ``Real`` (replacing only a previous import of the same file)."""
    path = Path(path)
    col = ensure_collections(scene)[REAL]
    key = _source_key(path, project)
    remove_objects([ob for ob in col.all_objects if ob.get(ROLE) == "real_mesh" and ob.get(SOURCE) == key])
    new = _import_into(col, path)
    if not has_geometry(new):
        remove_objects(new)
        raise InputError(path, "has no geometry (no mesh with faces); the real mesh must be a surface")
    for ob in new:
        tag(ob, "real_mesh", key)
        if ob.type == "MESH":
            ob.is_shadow_catcher = True
            if len(ob.data.materials) == 0:
                ob.data.materials.append(catcher_material(ob.data))
    return new


def _append_blend(path: Path, into: bpy.types.Collection) -> list[bpy.types.Object]:
    """Append a .blend's top-level collections (or, without any, its objects) under ``into``."""
    try:
        with bpy.data.libraries.load(str(path), link=False) as (src, dst):
            dst.collections = list(src.collections)
    except OSError as exc:
        raise InputError(path, f"cannot read the .blend ({exc})") from None
    loaded = [c for c in dst.collections if c is not None]
    if loaded:
        nested = {child for c in loaded for child in c.children}
        for c in loaded:
            if c not in nested:
                into.children.link(c)
        return [ob for c in loaded for ob in c.all_objects]
    with bpy.data.libraries.load(str(path), link=False) as (src, dst):
        dst.objects = list(src.objects)
    obs = [ob for ob in dst.objects if ob is not None]
    for ob in obs:
        into.objects.link(ob)
    return obs


def _remove_collection_tree(col: bpy.types.Collection) -> None:
    for child in list(col.children):
        _remove_collection_tree(child)
    remove_objects([ob for ob in col.objects if len(ob.users_collection) <= 1])
    bpy.data.collections.remove(col)


def import_virtual(scene: bpy.types.Scene, path: Path, project: Project | None = None) -> bpy.types.Collection:
    """Import a virtual model (.blend appended, glTF/FBX/OBJ imported) as ``Virtual/<name>``.

    A previous import of the same file is replaced; a model without geometry is an
    ``InputError`` and leaves nothing behind.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    if path.suffix.lower() not in VIRTUAL_SUFFIXES:
        raise InputError(path, f"unsupported format {path.suffix!r}; use one of {', '.join(VIRTUAL_SUFFIXES)}")
    virtual = ensure_collections(scene)[VIRTUAL]
    key = _source_key(path, project)
    for child in list(virtual.children):
        if child.get(ROLE) == "virtual_import" and child.get(SOURCE) == key:
            _remove_collection_tree(child)
    col = bpy.data.collections.new(path.stem)
    tag(col, "virtual_import", key)
    virtual.children.link(col)
    if path.suffix.lower() == ".blend":
        objects = _append_blend(path, col)
    else:
        objects = _import_into(col, path)
    if not has_geometry(objects):
        _remove_collection_tree(col)
        raise InputError(path, "the virtual model has no geometry (no mesh with faces, curve or text)")
    return col


def real_meshes(col: bpy.types.Collection) -> list[bpy.types.Object]:
    """The meshes with faces under ``col``."""
    return [ob for ob in col.all_objects if ob.type == "MESH" and len(ob.data.polygons) > 0]
