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


# ----------------------------------------------------------------- lighting
def solar_direction(project: Project) -> np.ndarray | None:
    """Unit ENU vector towards the sun at the capture time, or None (no time, or pvlib missing)."""
    s = project.load().site
    if not s.capture_time_utc:
        return None
    try:
        from mrgrid.solar import parse_time, solar_position

        sp = solar_position(parse_time(s.capture_time_utc), s.lat_deg, s.lon_deg, s.height_m)
    except ImportError:
        return None
    return sp.direction if sp.elevation > 0 else None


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
