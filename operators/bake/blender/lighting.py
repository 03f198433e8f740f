"""The bake's lighting set-up: the world's environment chain and, once, a sun at the capture time."""

from __future__ import annotations

import math
from typing import Any

import bpy
import numpy as np
from mathutils import Vector

from mrgrid.errors import InputError
from mrgrid.project import Project
from operators.bake.blender.scene import (
    LIGHTING,
    LIGHTING_DONE_PROP,
    ensure_collections,
    ensure_world,
    find_env_node,
    tag,
)
from operators.bake.sun import solar_direction


# ----------------------------------------------------------------- lighting
def add_sun(col: bpy.types.Collection, direction: np.ndarray, strength: float,
            colour: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> bpy.types.Object:
    """A sun lamp shining from ``direction`` (unit ENU vector towards the sun)."""
    light = bpy.data.lights.new("mrgrid_sun", "SUN")
    light.energy = strength
    light.color = tuple(float(c) for c in colour)
    light.angle = math.radians(0.53)
    ob = bpy.data.objects.new("mrgrid_sun", light)
    ob.rotation_mode = "QUATERNION"
    ob.rotation_quaternion = Vector(direction.tolist()).to_track_quat("Z", "Y")  # lamp shines along -Z
    tag(ob, "sun")
    col.objects.link(ob)
    return ob


def setup_lighting(scene: bpy.types.Scene, project: Project | None = None, sun_strength: float = 0.0,
                   world_strength: float = 1.0, sun_colour: tuple[float, float, float] = (1.0, 1.0, 1.0),
                   sun_direction: tuple[float, float, float] | None = None) -> dict[str, Any]:
    """The world's environment chain (if missing) and, once, a sun at the capture time.

    The sun is added only the first time lighting is set up in this scene and only when
    ``sun_strength`` > 0 (the paper's artists added lights because the completed skies
    were too dark, §4.4, §7.5.2). Afterwards Lighting belongs to the artist.
    """
    had_env = find_env_node(scene.world) is not None
    ensure_world(scene, world_strength)
    lighting = ensure_collections(scene)[LIGHTING]
    added = []
    if not scene.get(LIGHTING_DONE_PROP):
        if sun_strength > 0 and project is not None:
            d = np.asarray(sun_direction, float) if sun_direction is not None else solar_direction(project)
            if d is None:
                raise InputError(project.settings_file, "cannot place the sun: no sky/sun.json from complete-sky, and no "
                                 "capture time (site.capture_time_utc), no solar-position library (pvlib) here, or "
                                 "the sun below the horizon; set sun_strength 0 for no sun")
            added.append(add_sun(lighting, d, sun_strength, sun_colour).name)
        scene[LIGHTING_DONE_PROP] = True
    return {"world": scene.world.name, "world_created": not had_env, "lights_added": added}


def scene_suns(scene: bpy.types.Scene) -> list[dict[str, Any]]:
    """The sun lamps that light ``scene``'s render: direction towards each (ENU = Blender world) and
    irradiance per channel (strength × colour), for the dataset's ``lighting.json``."""
    out = []
    for ob in scene.objects:
        if ob.type != "LIGHT" or ob.data.type != "SUN" or ob.hide_render:
            continue
        z = ob.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))
        d = np.array(z, float) / max(float(z.length), 1e-12)
        out.append({"name": ob.name, "direction": [float(x) for x in d],
                    "irradiance_rgb": [float(ob.data.energy) * float(c) for c in ob.data.color]})
    return out
