"""The package step's lighting and live scene (docs/live-objects.md).

- ``lighting.json``, always: the sun the bake lit the virtual model with (``dataset_sun``: the
  one a bake sets up from the template, or the artist's .blend's strongest sun lamp, which
  the bake records in ``reports/bake.json``) and every point's irradiance probe
  (``mrgrid.dataset.lighting.write_lighting``).
- ``live.json`` and ``live/``, when the project has ``inputs/live/scene.json`` (its model
  paths relative to that folder): its models are checked (each loads; each named animation
  exists) and copied to the dataset's ``live/``, and the points of objects with
  ``"snap_to_ground": true`` are dropped onto the dataset's simplified mesh (what the viewers
  draw: feet, shadows and occlusion then agree with the IBR frame).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_bytes, write_json
from mrgrid.dataset.lighting import Sun, write_lighting
from mrgrid.errors import InputError
from mrgrid.jsonio import read_json
from mrgrid.project import Project

log = logging.getLogger("mrgrid.package")

SCENE = ("live", "scene.json")
#: Where the models go in the dataset, relative to its folder.
DATASET_MODELS = "live"


def dataset_sun(project: Project) -> Sun | None:
    """The sun the bake lit with: with the template, the one it sets up (``resolve_sun`` of the project's
    bake options); with the artist's .blend, its strongest sun lamp as the last bake recorded it."""
    from mrgrid.steps import step
    from operators.bake.options import blend_path
    from operators.bake.sun import resolve_sun, solar_direction

    options = step("bake").options_for(project)
    if blend_path(project, options).is_file():
        return _recorded_sun(project)
    sun = resolve_sun(project, options)
    direction = sun.direction if sun.direction is not None else solar_direction(project)
    if sun.strength <= 0 or direction is None:
        return None
    source = sun.source.replace(f"{project.root}/", "").replace(str(project.root), ".")  # the same for a copy
    return Sun(tuple(float(x) for x in direction), tuple(sun.strength * c for c in sun.colour), source)  # type: ignore[arg-type]


def _recorded_sun(project: Project) -> Sun | None:
    try:
        lamps = read_json(project.report_path("bake")).get("sun_lamps")
    except (InputError, OSError, AttributeError):
        lamps = None
    if not isinstance(lamps, list) or not lamps:
        log.warning("package: no sun lamp recorded by the bake of the artist's .blend (reports/bake.json); "
                    "lighting.json has no sun: live objects get no sunlight or shadows until the bake runs again")
        return None
    best = max(lamps, key=lambda d: max(d["irradiance_rgb"]))
    if len(lamps) > 1:
        log.warning("package: the bake's scene has %d sun lamps; lighting.json keeps the strongest, %s",
                    len(lamps), best.get("name"))
    return Sun(tuple(best["direction"]), tuple(best["irradiance_rgb"]), f"the bake's sun lamp {best.get('name')}")


def lighting_stale(project: Project, out_dir: Path) -> str | None:
    """Why the dataset's lighting or live scene is out of date, or None."""
    if not (out_dir / "lighting.json").is_file():
        return "no lighting.json"
    scene, live = project.path(*SCENE), out_dir / "live.json"
    if scene.is_file() and (not live.is_file() or live.stat().st_mtime < scene.stat().st_mtime):
        return "inputs/live/scene.json changed since the dataset was packaged"
    if not scene.is_file() and live.is_file():
        return "inputs/live/scene.json was removed"
    return None


def package_lighting(project: Project, out_dir: Path, manifest) -> list[Path]:
    """Write ``lighting.json`` and the live scene into ``out_dir``; the files written."""
    outputs = [write_lighting(out_dir, manifest, dataset_sun(project))]
    outputs += package_live(project, out_dir, manifest)
    return outputs


def package_live(project: Project, out_dir: Path, manifest) -> list[Path]:
    """Copy the project's live scene into the dataset (module docstring); [] without one."""
    from online_viewer.live.gltf import load_scene_models
    from online_viewer.live.scene import parse_scene

    src = project.path(*SCENE)
    if not src.is_file():
        (out_dir / "live.json").unlink(missing_ok=True)
        return []
    scene = parse_scene(read_json(src), src)
    for name, rel in scene.models.items():
        if not scene.model_path(name).is_file() or Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise InputError(src, f"models.{name}: {rel} is not a file in {src.parent}")
    load_scene_models(scene)
    written = []
    for name, rel in list(scene.models.items()):
        data = scene.model_path(name).read_bytes()
        scene.models[name] = f"{DATASET_MODELS}/{Path(rel).as_posix()}"
        dst = out_dir / scene.models[name]
        if not dst.is_file() or dst.read_bytes() != data:
            dst.parent.mkdir(parents=True, exist_ok=True)
            write_bytes(dst, data)
        written.append(dst)
    _snap(scene, out_dir, manifest, src)
    written.append(write_json(out_dir / "live.json", scene.to_dict()))
    return written


def _snap(scene, out_dir: Path, manifest, src: Path) -> None:
    """Heights from the dataset's simplified mesh: the geometry the viewers draw, so an object's feet,
    its shadow and what hides it agree with the IBR frame (the real ground can be a metre off it)."""
    from online_viewer.dataset import load_mesh
    from online_viewer.live.scene import snap_to_ground

    todo = [o for o in scene.objects if o.snap_to_ground]
    if not todo:
        return
    if manifest.mesh is None:
        raise InputError(src, "objects ask for snap_to_ground but the dataset has no mesh (packaged with --no-mesh)")
    mesh = load_mesh(out_dir / manifest.mesh.file.path)
    for o in todo:
        o.points = snap_to_ground(np.asarray(o.points, float), mesh.positions, mesh.faces)
        o.snap_to_ground = False
