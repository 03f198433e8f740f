"""The live-object study (``mrgrid evaluate P --live``): the viewer's live objects against Cycles.

For up to ``live_views`` objects of the dataset's ``live.json`` (one per model first), at scene
time ``live_time_s``: a camera looks at the object from the side square to the sun (so its sunny
and its shaded side both show), ``live_distance`` × its size away and 20° above; where the truth's
meshes hide it from there, from the other side, then higher (``CAMERA_PLACES``; the report's
``camera``). Cycles renders
the same model, imported by Blender's glTF importer at the same placement and animation time,
into the truth scene, standing on the truth's ground (``operators.demo_site.blender.live_reference``;
the dataset stands it on its proxy, and the lift between the two is reported). The viewer draws
the object alone (a per-view ``live.json`` beside hard links to the dataset's files), ``CONFIGS``:
lit and flat (its base colour under the probe's mean irradiance: no direction, sun or shadow)
raised as the reference is, and lit where the dataset puts it. FLIP, PSNR and SSIM are measured
over the model's pixels of the reference (``live/viewNN/strip.png``: the reference, then
``CONFIGS``), and the mean luminance of its sunward image half over its other half (split at the
object's centre) in each image. References are cached by key.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import atomic_path, sha256_file
from mrgrid.conventions.colour import LUMA, decode_srgb8
from mrgrid.errors import InputError
from mrgrid.metrics import region_metrics
from mrgrid.progress import Progress
from online_viewer.camera import Camera, world_from_cam_hpr
from operators.demo_site.figures import write_png

from .heights import table_cell
from .reference import srgb8, truth_blend

LINKED = ("manifest.json", "points", "lighting.json", "live")
"""The dataset's files a view's dataset links (and its mesh, whichever file the manifest names)."""
#: (label, the object raised onto the true ground as the reference is, flat shading)
CONFIGS = (("lit", True, False), ("flat", True, True), ("lit_on_proxy", False, False))


def _views(scene, options) -> list[dict[str, Any]]:
    from online_viewer.live.gltf import load_model
    from online_viewer.live.pose import pose, world_box

    chosen: list = []
    for o in scene.objects:  # one object of each model first, then the rest in order
        if o.model not in {c.model for c in chosen}:
            chosen.append(o)
    chosen += [o for o in scene.objects if o not in chosen]
    chosen = chosen[: options.live_views]
    out = []
    for o in chosen:
        world, at = o.placement(options.live_time_s)
        model = load_model(scene.model_path(o.model))
        w = world_box(pose(model, model.animation(o.animation), at), world)[:, :3]
        out.append({"object": o, "world": world, "time": at, "centre": w.mean(0), "box": (w.min(0), w.max(0)),
                    "size": float(np.linalg.norm(w.max(0) - w.min(0)))})
    return out


#: The camera's candidate places round an object: (side of the sun's vertical plane, elevation °), in order.
CAMERA_PLACES = ((1.0, 20.0), (-1.0, 20.0), (1.0, 40.0), (-1.0, 40.0), (1.0, 65.0), (-1.0, 65.0))


def _camera(v: dict[str, Any], sun: np.ndarray, options, hidden: Any = None) -> tuple[Camera, dict[str, float]]:
    """The camera square to the sun, 20° above: the first of ``CAMERA_PLACES`` from which ``hidden(eye, v)``
    (the share of the object's sight lines the truth blocks) is below ½, else the least blocked one; and
    where it is (side, elevation, hidden share) for the report."""
    side = np.cross([0.0, 0.0, 1.0], sun)
    side = side / max(np.linalg.norm(side), 1e-9) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0, 0])
    d = options.live_distance * v["size"]
    best = None
    for sign, el_deg in CAMERA_PLACES if hidden is not None else CAMERA_PLACES[:1]:
        el = math.radians(el_deg)
        eye = v["centre"] + d * (math.cos(el) * sign * side + math.sin(el) * np.array([0.0, 0.0, 1.0]))
        blocked = hidden(eye, v) if hidden is not None else 0.0
        if best is None or blocked < best[0]:
            best = (blocked, eye, {"side": sign, "elevation_deg": el_deg, "hidden_share": round(blocked, 3)})
        if blocked < 0.5:
            break
    eye = best[1]
    f = v["centre"] - eye
    heading, pitch = math.atan2(f[0], f[1]), math.asin(f[2] / np.linalg.norm(f))
    return Camera(eye, world_from_cam_hpr(heading, pitch), options.fov_y_deg), best[2]


def truth_sight(root: Path) -> Any:
    """``hidden(eye, v)``: the share of 9 points of object ``v`` (its centre and its upper box shrunk
    halfway, clear of its own ground) that the truth's real or virtual mesh hides from ``eye``."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from mrgrid import meshes

    rays = RayMeshIntersector(meshes.merge([meshes.load_mesh(root / "truth" / n)
                                            for n in ("real_mesh.ply", "virtual_mesh.ply")]))

    def hidden(eye: np.ndarray, v: dict[str, Any]) -> float:
        lo, hi = v["box"]
        c = 0.5 * (lo + hi)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (c[2], hi[2])])
        pts = np.vstack([c, c + 0.5 * (corners - c)])
        to = pts - eye
        dist = np.linalg.norm(to, axis=1)
        loc, idx, _ = rays.intersects_location(np.tile(eye, (len(pts), 1)), to / dist[:, None], multiple_hits=False)
        near = np.full(len(pts), np.inf)
        near[idx] = np.linalg.norm(loc - eye, axis=1)
        return float(np.mean(near < dist - 0.1 * v["size"]))

    return hidden


def _link(src: Path, dst: Path) -> None:
    """A hard link (a copy across file systems): the dataset refuses symbolic links out of its folder."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _view_dataset(online: Path, folder: Path, scene_dict: dict, obj, lift_m: float) -> Path:
    """A dataset of links to ``online``'s files whose live scene is ``obj`` alone, raised by ``lift_m``."""
    from mrgrid.dataset.io import read_manifest

    folder.mkdir(parents=True, exist_ok=True)
    mesh = read_manifest(online / "manifest.json").mesh
    for name in (*LINKED, *([mesh.file.path] if mesh is not None else [])):
        src, dst = online / name, folder / name
        if src.is_dir() and not dst.exists():
            shutil.copytree(src, dst, copy_function=_link)
        elif src.is_file() and not dst.exists():
            _link(src, dst)
    one = dict(scene_dict, objects=json.loads(json.dumps([o for o in scene_dict["objects"] if o.get("name") == obj.name][:1])))
    for o in one["objects"]:
        for p in o["path"]["points"] if "path" in o else [o["position"]]:
            p[2] += lift_m
    with atomic_path(folder / "live.json") as tmp:
        tmp.write_text(json.dumps(one), encoding="utf-8")
    return folder


def _reference(ev, v: dict[str, Any], cam: Camera, glb: Path, folder: Path) -> tuple[np.ndarray, np.ndarray, float]:
    o = ev.options
    key = hashlib.sha256(json.dumps([cam.position.tolist(), cam.world_from_cam.tolist(), v["world"].tolist(),
                                     v["time"], o.width, o.height, o.fov_y_deg, o.reference_samples,
                                     sha256_file(truth_blend(ev.project.root)), sha256_file(glb)]).encode()).hexdigest()
    path = folder / "reference.npz"
    if path.is_file() and not o.force:
        with np.load(path) as z:
            if str(z["key"]) == key:
                return z["rgb"], z["mask"], float(z["lift"])
    from operators.demo_site.blender.live_reference import render_live_reference

    hfov = math.degrees(2 * math.atan(math.tan(math.radians(o.fov_y_deg) / 2) * o.width / o.height))
    rgb, _, mask, lift = render_live_reference(ev.project.root, glb, v["world"], v["time"], cam.position, cam.forward,
                                         hfov, (o.width, o.height), o.reference_samples)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, rgb=rgb, mask=mask, lift=np.array(lift), key=np.array(key))
    return rgb, mask, lift


def _render(ctx, dataset: Path, cam: Camera, options, t: float, **settings) -> np.ndarray:
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.renderer import Renderer

    from .renders import viewer_options

    r = Renderer(ctx, ViewerDataset.open(dataset), viewer_options(options.width, options.height, options.fov_y_deg,
                                                                 live=True, **settings))
    target = offscreen_target(ctx, (options.width, options.height))
    try:
        r.render(cam, target, time_s=t)
        ctx.finish()
        return read_rgb(target)
    finally:
        r.release()
        target.release()


def _halves(img: np.ndarray, mask: np.ndarray, cam: Camera, sun: np.ndarray) -> float | None:
    """Mean luminance of the object's sunward image half over its other half."""
    lum = decode_srgb8(np.asarray(img, np.uint8)) @ LUMA
    cols = np.nonzero(mask.any(axis=0))[0]
    if len(cols) < 4:
        return None
    mid = 0.5 * (cols[0] + cols[-1])
    right = np.arange(mask.shape[1])[None, :] > mid
    sunward = right if float(cam.world_from_cam[:, 0] @ sun) > 0 else ~right
    a, b = lum[mask & sunward], lum[mask & ~sunward]
    return float(a.mean() / max(b.mean(), 1e-9)) if len(a) and len(b) else None


def run_live(ev, ctx, progress: Progress) -> dict[str, Any]:
    """Measure every chosen live object (module docstring); the report's ``live`` section."""
    from mrgrid.dataset.lighting import read_lighting
    from online_viewer.live.scene import read_scene

    online = ev.project.path("online")
    if not (online / "live.json").is_file():
        raise InputError(online / "live.json", "--live needs a dataset with live objects (inputs/live/scene.json)")
    scene, lighting = read_scene(online / "live.json"), read_lighting(online / "lighting.json")
    if lighting.sun is None:
        raise InputError(online / "lighting.json", "--live needs the bake's sun (lighting.json has none)")
    sun = np.asarray(lighting.sun.direction, float)
    scene_dict = json.loads((online / "live.json").read_text(encoding="utf-8"))
    rows = []
    hidden = truth_sight(ev.project.root)
    for k, v in enumerate(_views(scene, ev.options)):
        o = v["object"]
        folder = ev.out / "live" / f"view{k:02d}"
        cam, place = _camera(v, sun, ev.options, hidden)
        ref, mask, lift = _reference(ev, v, cam, scene.model_path(o.model), folder)
        if mask.sum() < 20:
            raise InputError(folder, f"the reference of {o.name} shows only {int(mask.sum())} of its pixels")
        ref8 = srgb8(ref)
        strip = [ref8]
        row = {"object": o.name, "model": o.model, "camera": place, "pixels": int(mask.sum()), "proxy_height_error_m": -lift,
               "reference_halves": _halves(ref8, mask, cam, sun)}
        for label, on_truth, flat in CONFIGS:
            ds = _view_dataset(online, folder / ("ground" if on_truth else "proxy"), scene_dict, o, lift if on_truth else 0.0)
            img = _render(ctx, ds, cam, ev.options, ev.options.live_time_s, live_flat=flat)
            m = region_metrics(ref8, img, {"object": mask})["object"]
            row[label] = {**m, "halves": _halves(img, mask, cam, sun)}
            strip.append(img)
        write_png(folder / "strip.png", np.hstack(strip))  # reference, then CONFIGS' order
        rows.append(row)
        progress.advance(note=f"live {o.name}")
    return {"time_s": ev.options.live_time_s, "views": rows}


def live_markdown(live: dict[str, Any]) -> list[str]:
    """The report.md section of the live-object study."""
    lines = ["## Live objects against Cycles", "",
             f"Scene time {live['time_s']:g} s; FLIP / PSNR / SSIM over each object's pixels of the reference; "
             "'halves': mean luminance of its sunward image half over the other.", "",
             "'proxy Δz': the proxy's ground under the object minus the true ground (the reference stands on the latter).", "",
             "'lit' and 'flat' stand on the true ground as the reference does; 'on proxy' where the dataset puts it.", "",
             "| object | pixels | proxy Δz (m) | FLIP lit | FLIP flat | FLIP lit on proxy | PSNR lit (dB) | PSNR flat (dB) "
             "| halves: Cycles | lit | flat |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    f = table_cell
    for r in live["views"]:
        lines.append(f"| {r['object']} | {r['pixels']} | {f(r['proxy_height_error_m'], 2)} | {f(r['lit']['flip'])} | {f(r['flat']['flip'])} | "
                     f"{f(r['lit_on_proxy']['flip'])} | "
                     f"{f(r['lit']['psnr_db'], 2)} | {f(r['flat']['psnr_db'], 2)} | {f(r['reference_halves'], 2)} | "
                     f"{f(r['lit']['halves'], 2)} | {f(r['flat']['halves'], 2)} |")
    return lines
