"""The bake's Blender scene: template structure, world, lighting, checks (imports bpy; imports in ``bake_import``).

Collections (the template's, ``blend_templates/mrgrid_template.blend``):

- ``Real``: the dense real mesh, every mesh in it a shadow catcher;
- ``Virtual``: the virtual model(s), rendered as they are;
- ``Lighting``: the artist's lights — never modified by mrgrid once it exists;
- ``Grid``: the grid-point markers and the bake camera; ``Captures``: capture poses.

The world ``mrgrid_world``: Texture Coordinate (Generated) → Mapping ``mrgrid_mapping``
(the artist's rotation) → Environment Texture ``mrgrid_env`` (the bake puts the grid
point's real view there) → Background ``mrgrid_background`` (the artist's strength).

Rules that keep the artist's work (paper §4.4, §7.5.2: lighting is edited by hand):
everything mrgrid creates carries the custom property ``mrgrid_role``; re-running a
set-up or an import replaces only objects with that role *and* the same source file,
creates only what is missing, never changes the Lighting collection after its first
set-up, nor the strength or rotation of an existing world, and never saves the .blend
unless asked.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import bpy

from mrgrid.atomic import atomic_path
from mrgrid.errors import InputError
from mrgrid.paths import BLEND_TEMPLATE
from mrgrid.project import Project

REAL, VIRTUAL, LIGHTING, GRID, CAPTURES = "Real", "Virtual", "Lighting", "Grid", "Captures"
COLLECTIONS = (REAL, VIRTUAL, LIGHTING, GRID, CAPTURES)
ROLE, SOURCE = "mrgrid_role", "mrgrid_source"
WORLD, ENV_NODE, MAPPING_NODE, BACKGROUND_NODE = "mrgrid_world", "mrgrid_env", "mrgrid_mapping", "mrgrid_background"
CAMERA = "mrgrid_camera"
CATCHER_MATERIAL = "mrgrid_real_catcher"
#: Scene custom properties: the project folder, and "Lighting was set up once".
PROJECT_PROP, LIGHTING_DONE_PROP = "mrgrid_project", "mrgrid_lighting_done"


TEMPLATE = BLEND_TEMPLATE


#: Grey albedo of a real mesh without colours (photographic mid-grey).
CATCHER_ALBEDO = 0.18


# ----------------------------------------------------------------- files
def open_blend(path: Path) -> None:
    """Open ``path`` as the current file (no UI)."""
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)


def open_template() -> None:
    """Start from the template; without its file (an installed wheel) or when this Blender cannot
    read it (it is saved by Blender 5.0), the same content is built in memory."""
    if TEMPLATE.is_file():
        try:
            open_blend(TEMPLATE)
            return
        except RuntimeError as exc:
            print(f"mrgrid: cannot open the template ({str(exc).strip()}); building it in memory")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    build_template(bpy.context.scene)


def save_blend(path: Path) -> Path:
    """Save the current file as ``path`` atomically (compressed, relative paths)."""
    path = Path(path)
    bpy.context.preferences.filepaths.save_version = 0
    with atomic_path(path) as tmp:
        os.unlink(tmp)
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, compress=True, relative_remap=True)
    return path


# ----------------------------------------------------------------- structure
def tag(idblock: Any, role: str, source: str | None = None) -> None:
    idblock[ROLE] = role
    if source is not None:
        idblock[SOURCE] = source


def ensure_collections(scene: bpy.types.Scene) -> dict[str, bpy.types.Collection]:
    """The five collections, created (and linked under the scene) only where missing."""
    out = {}
    for name in COLLECTIONS:
        col = bpy.data.collections.get(name)
        if col is None:
            col = bpy.data.collections.new(name)
            tag(col, "collection")
        if col not in _all_children(scene.collection):
            scene.collection.children.link(col)
        out[name] = col
    return out


def _all_children(col: bpy.types.Collection) -> list[bpy.types.Collection]:
    return list(col.children_recursive)


def collection(scene: bpy.types.Scene, name: str) -> bpy.types.Collection | None:
    """The scene's collection ``name`` (anywhere under the scene), or None."""
    col = bpy.data.collections.get(name)
    if col is None or (col not in _all_children(scene.collection)):
        return None
    return col


def ensure_camera(scene: bpy.types.Scene) -> bpy.types.Object:
    """The bake camera ``mrgrid_camera``: 90° square perspective, far clipping for a site."""
    cam = bpy.data.objects.get(CAMERA)
    if cam is None or cam.type != "CAMERA":
        cam = bpy.data.objects.new(CAMERA, bpy.data.cameras.new(CAMERA))
        tag(cam, "camera")
        grid = collection(scene, GRID) or scene.collection
        grid.objects.link(cam)
    cam.data.type = "PERSP"
    cam.data.angle = math.pi / 2
    cam.data.sensor_fit = "AUTO"
    cam.data.shift_x = cam.data.shift_y = 0.0
    cam.data.clip_start, cam.data.clip_end = 0.05, 50000.0
    return cam


def _node_tree(world: bpy.types.World) -> bpy.types.NodeTree:
    if world.node_tree is None:  # Blender < 5 creates worlds without nodes
        world.use_nodes = True
    return world.node_tree


def find_env_node(world: bpy.types.World | None):
    """The world's Environment Texture node named ``mrgrid_env``, or None."""
    if world is None or world.node_tree is None:
        return None
    node = world.node_tree.nodes.get(ENV_NODE)
    return node if node is not None and node.bl_idname == "ShaderNodeTexEnvironment" else None


def _add_env_chain(nt: bpy.types.NodeTree, background) -> None:
    """TexCoord → Mapping → Environment Texture → ``background``'s Color."""
    coord = nt.nodes.new("ShaderNodeTexCoord")
    coord.name = coord.label = "mrgrid_texcoord"
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.name = mapping.label = MAPPING_NODE
    mapping.vector_type = "POINT"
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.name = env.label = ENV_NODE
    env.interpolation = "Linear"
    env.projection = "EQUIRECTANGULAR"
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    nt.links.new(env.outputs["Color"], background.inputs["Color"])
    x, y = background.location
    coord.location, mapping.location, env.location = (x - 700, y), (x - 500, y), (x - 300, y)


def new_world(strength: float = 1.0) -> bpy.types.World:
    """A world ``mrgrid_world`` with the environment chain at ``strength``."""
    w = bpy.data.worlds.new(WORLD)
    tag(w, "world")
    nt = _node_tree(w)
    nt.nodes.clear()
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.name = bg.label = BACKGROUND_NODE
    bg.inputs["Strength"].default_value = strength
    out = nt.nodes.new("ShaderNodeOutputWorld")
    out.location = (300, 0)
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    _add_env_chain(nt, bg)
    return w


def _output_background(nt: bpy.types.NodeTree):
    """The Background node feeding the active World Output, or None."""
    for node in nt.nodes:
        if node.bl_idname == "ShaderNodeOutputWorld" and node.is_active_output and node.inputs["Surface"].is_linked:
            src = node.inputs["Surface"].links[0].from_node
            if src.bl_idname == "ShaderNodeBackground":
                return src
    return None


def ensure_world(scene: bpy.types.Scene, strength: float = 1.0) -> bpy.types.World:
    """A world with an ``mrgrid_env`` node, without touching an existing world's strength or rotation.

    No world: a new ``mrgrid_world`` at ``strength``. A world without the node whose
    Background Color is free: the chain is inserted there (its strength is kept). A world
    whose Background Color is driven by something else is the artist's own sky: InputError.
    """
    w = scene.world
    if find_env_node(w) is not None:
        return w
    if w is None:
        scene.world = new_world(strength)
        return scene.world
    nt = _node_tree(w)
    bg = _output_background(nt)
    if bg is None or bg.inputs["Color"].is_linked:
        raise InputError(None, f"world {w.name!r} has no Environment Texture node named {ENV_NODE!r} and its "
                         "Background colour is driven by other nodes; add such a node (the bake puts the real "
                         "view there) or assign another world")
    _add_env_chain(nt, bg)
    return w


def configure_defaults(scene: bpy.types.Scene) -> None:
    """Render defaults of the template (the artist may change them; the bake sets only its options)."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.max_bounces, c.diffuse_bounces, c.glossy_bounces = 6, 3, 3
    c.transmission_bounces, c.volume_bounces, c.transparent_max_bounces = 4, 0, 8
    c.caustics_reflective = c.caustics_refractive = False
    c.sample_clamp_indirect = 10.0
    scene.render.film_transparent = True
    scene.render.use_persistent_data = True
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.unit_settings.system = "METRIC"


def build_template(scene: bpy.types.Scene, rename: bool = True) -> None:
    """The template's content in ``scene`` (see ``blend_templates/make_template.py``).

    Also the first set-up of an artist's own file (``rename=False``): what exists is kept.
    """
    if rename:
        scene.name = "mrgrid"
    ensure_collections(scene)
    ensure_world(scene)
    ensure_camera(scene)
    scene.camera = bpy.data.objects[CAMERA]
    configure_defaults(scene)
    scene.render.resolution_x = scene.render.resolution_y = 64
    scene.render.resolution_percentage = 100


# ----------------------------------------------------------------- real meshes


def mark_shadow_catchers(col: bpy.types.Collection) -> list[bpy.types.Object]:
    """Every mesh under ``col`` becomes a shadow catcher; returns those meshes."""
    meshes = [ob for ob in col.all_objects if ob.type == "MESH"]
    for ob in meshes:
        if not ob.is_shadow_catcher:
            ob.is_shadow_catcher = True
    return meshes


# ----------------------------------------------------------------- set-up
def project_of_scene(scene: bpy.types.Scene) -> Project | None:
    """The project recorded in the scene, or the folder of the open .blend if it holds project.json."""
    rec = scene.get(PROJECT_PROP)
    if rec:
        p = Path(bpy.path.abspath(rec))
        if (p / "project.json").is_file():
            return Project(p)
    if bpy.data.filepath:
        folder = Path(bpy.data.filepath).parent
        if (folder / "project.json").is_file():
            return Project(folder)
    return None


def set_project(scene: bpy.types.Scene, project: Project) -> None:
    scene[PROJECT_PROP] = str(project.root.resolve())


def check_scene(scene: bpy.types.Scene) -> list[bpy.types.Object]:
    """The real meshes to bake against; ``InputError`` when the scene is not set up."""
    real = collection(scene, REAL)
    if real is None:
        raise InputError(bpy.data.filepath or None, f"the scene has no {REAL!r} collection; run "
                         "'Set up project' (it adds the template's collections)")
    meshes = [ob for ob in mark_shadow_catchers(real) if len(ob.data.polygons) > 0]
    if not meshes:
        raise InputError(bpy.data.filepath or None, f"the {REAL!r} collection has no mesh with faces; "
                         "import the real mesh first")
    if collection(scene, VIRTUAL) is None:
        raise InputError(bpy.data.filepath or None, f"the scene has no {VIRTUAL!r} collection; run 'Set up project'")
    if find_env_node(scene.world) is None:
        raise InputError(bpy.data.filepath or None, f"the world has no {ENV_NODE!r} Environment Texture node; "
                         "run 'Set up lighting'")
    return meshes
