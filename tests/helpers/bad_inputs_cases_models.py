"""Bad-input cases of the models and settings: real meshes, virtual models, project.json, CLI options."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tests.helpers.bad_inputs_base import (
    Case,
    edit_json,
    empty_ply,
    garbage,
    text_file,
    transform_ply,
)

MESH, VIRT, PJ = "inputs/real_mesh.ply", "inputs/virtual", "project.json"


def _nan_vertex(v: np.ndarray) -> np.ndarray:
    v = v.copy()
    v[7, 2] = np.nan
    return v


def _virtual(p: Path, name: str, make) -> None:
    """Replace the virtual model by ``name`` made by ``make(path)``."""
    (p / VIRT / "palace.glb").unlink()
    make(p / VIRT / name)


def _gltf_no_geometry(path: Path) -> None:
    path.write_text(json.dumps({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
                                "nodes": [{"name": "empty"}]}), encoding="utf-8")


def _glb_scaled(path: Path, scale: float) -> None:
    import trimesh

    m = trimesh.load(path, force="mesh", process=False)
    m.apply_scale(scale)
    path.write_bytes(m.export(file_type="glb"))


def _mesh_cases() -> list[Case]:
    c = "meshes"
    return [
        Case("mesh-empty", "reconstruct", c, MESH, "a valid PLY with no vertex or face",
             lambda p: empty_ply(p / MESH), r"holds no triangles", "real_mesh.ply"),
        Case("mesh-points-only", "simplify", c, MESH, "vertices but no faces",
             lambda p: transform_ply(p / MESH, lambda v: v, faces=False), r"holds no triangles", "real_mesh.ply"),
        Case("mesh-nan-vertex", "resample", c, MESH, "one vertex with a NaN coordinate",
             lambda p: transform_ply(p / MESH, _nan_vertex), r"NaN or infinite vertex coordinates", "real_mesh.ply"),
        Case("mesh-wrong-units", "resample", c, MESH, "in kilometres (800 m of terrain is 0.8 units)",
             lambda p: transform_ply(p / MESH, lambda v: v / 1000), r"spans only .* wrong units \(kilometres\?\)",
             "real_mesh.ply"),
        Case("mesh-absurd-size", "simplify", c, MESH, "in millimetres (800 km across)",
             lambda p: transform_ply(p / MESH, lambda v: v * 1000), r"spans 800 km, more than a site's 100 km",
             "real_mesh.ply"),
        Case("mesh-wrong-frame", "bake", c, MESH, "moved 5 km east (another frame's origin)",
             lambda p: transform_ply(p / MESH, lambda v: v + [5000.0, 0, 0]), r"beside the grid .* wrong frame or units",
             "real_mesh.ply"),
        Case("mesh-not-a-mesh", "bake", c, MESH, "random bytes", lambda p: garbage(p / MESH),
             r"not a readable mesh", "real_mesh.ply"),
    ]


def _virtual_cases() -> list[Case]:
    c = "virtual models"
    return [
        Case("virtual-blend-not-blend", "bake", c, f"{VIRT}/x.blend", "a text file named .blend",
             lambda p: text_file(p / VIRT / "x.blend", "not a blend file\n"), r"not a Blender file", "x.blend"),
        Case("virtual-blend-unexported", "simplify", c, f"{VIRT}/x.blend", "a .blend with no glTF export beside it",
             lambda p: text_file(p / VIRT / "x.blend", "BLENDER-v500\n"), r"\.blend files need Blender to read; export",
             "x.blend"),
        Case("virtual-glb-not-gltf", "simplify", c, f"{VIRT}/palace.glb", "random bytes",
             lambda p: garbage(p / VIRT / "palace.glb"), r"not a readable mesh", "palace.glb"),
        Case("virtual-gltf-no-geometry", "bake", c, f"{VIRT}/palace.gltf", "a glTF scene of one empty node",
             lambda p: _virtual(p, "palace.gltf", _gltf_no_geometry), r"holds no triangles", "palace.gltf"),
        Case("virtual-gltf-not-json", "simplify", c, f"{VIRT}/palace.gltf", "a .gltf that is not JSON",
             lambda p: _virtual(p, "palace.gltf", text_file), r"not a readable mesh", "palace.gltf"),
        Case("virtual-glb-absurd-size", "bake", c, f"{VIRT}/palace.glb", "scaled to 12 000 km tall",
             lambda p: _glb_scaled(p / VIRT / "palace.glb", 1e6), r"spans 12,000 km", "palace.glb"),
    ]


def _pj(edit):
    return lambda p: edit_json(p / PJ, edit)


def _site(d: dict) -> dict:
    return d["site"]["origin_wgs84"]


def _project_cases() -> list[Case]:
    c, f = "project.json", "project.json"
    return [
        Case("project-not-json", "resample", c, f, "truncated JSON", lambda p: (p / PJ).write_text('{"format": "mrg'),
             r"not valid JSON", f),
        Case("project-format", "package", c, f, "format is not mrgrid-project", _pj(lambda d: d.update(format="x")),
             r"format: expected 'mrgrid-project'", f),
        Case("project-version", "simplify", c, f, "version 9.0", _pj(lambda d: d.update(version="9.0")),
             r"version: unsupported version '9\.0'", f),
        Case("project-lat-out-of-range", "complete-sky", c, f, "site latitude 95°",
             _pj(lambda d: _site(d).update(lat_deg=95.0)), r"site\.origin_wgs84\.lat_deg: .*within ±90, got 95", f),
        Case("project-lon-out-of-range", "reconstruct", c, f, "site longitude −181°",
             _pj(lambda d: _site(d).update(lon_deg=-181)), r"site\.origin_wgs84\.lon_deg: .*within ±180, got -181", f),
        Case("project-lat-wrong-type", "bake", c, f, "site latitude as a string",
             _pj(lambda d: _site(d).update(lat_deg="34.69")), r"lat_deg: expected a finite number .*got '34\.69'", f),
        Case("project-bad-time", "complete-sky", c, f, "capture time 'yesterday noon'",
             _pj(lambda d: d["site"].update(capture_time_utc="yesterday noon")),
             r"site\.capture_time_utc: expected an ISO 8601 time", f),
        Case("project-grid-counts", "resample", c, f, "grid counts [0, 3]", _pj(lambda d: d["grid"].update(counts=[0, 3])),
             r"grid\.counts: counts must be ≥ 1", f),
        Case("project-grid-spacing", "bake", c, f, "grid spacing [20, 0]",
             _pj(lambda d: d["grid"].update(spacing=[20.0, 0.0])), r"grid\.spacing: spacing must be > 0", f),
        Case("project-grid-levels", "package", c, f, "levels [50, 30] (not increasing)",
             _pj(lambda d: d["grid"].update(levels=[50.0, 30.0])), r"grid\.levels: levels must increase strictly", f),
        Case("project-grid-missing", "simplify", c, f, "no grid.origin", _pj(lambda d: d["grid"].pop("origin")),
             r"grid\.origin: missing field", f),
        Case("project-unknown-option", "resample", c, f, "steps.resample.face_sise (a typo)",
             _pj(lambda d: d["steps"]["resample"].update(face_sise=8)), r"unknown option\(s\) \['face_sise'\]", f),
        Case("project-option-wrong-type", "simplify", c, f, "steps.simplify.target_ratio = \"half\"",
             _pj(lambda d: d["steps"].update(simplify={"target_ratio": "half"})), r"target_ratio: invalid value 'half'", f),
        Case("project-option-out-of-range", "bake", c, f, "steps.bake.samples = 0",
             _pj(lambda d: d["steps"].update(bake={"samples": 0})), r"samples: must be ≥ 1, got 0", f),
        Case("project-steps-not-object", "complete-sky", c, f, "steps is a list", _pj(lambda d: d.update(steps=[])),
             r"steps: expected an object of objects", f),
    ]


def _cli_cases() -> list[Case]:
    c = "CLI options"
    return [
        Case("cli-resample-face-size", "resample", c, "--face-size 0", "face size 0",
             lambda p: None, r"resample option face_size: expected 4 … 8192, got 0", "face_size", ("--face-size", "0")),
        Case("cli-resample-points", "resample", c, "--points 99", "a grid point beyond the 9 of the grid",
             lambda p: None, r"resample option points: expected indices 0 … 8", "points", ("--points", "99")),
        Case("cli-bake-samples", "bake", c, "--samples -1", "negative samples",
             lambda p: None, r"samples: must be ≥ 1, got -1", "samples", ("--samples", "-1")),
        Case("cli-bake-points", "bake", c, "--points 5-99", "a range beyond the grid",
             lambda p: None, r"points: .*99", "points", ("--points", "5-99")),
        Case("cli-package-colour-quality", "package", c, "--colour-quality 101", "WebP quality above 100",
             lambda p: None, r"package option colour_quality: expected 0 … 100, got 101", "colour_quality",
             ("--colour-quality", "101")),
        Case("cli-simplify-target-ratio", "simplify", c, "--target-ratio 0", "keep no triangle",
             lambda p: None, r"simplify option target_ratio: expected 0 < ratio ≤ 1, got 0", "target_ratio",
             ("--target-ratio", "0")),
        Case("cli-complete-sky-zenith", "complete-sky", c, "--max-zenith-deg 270", "beyond 180°",
             lambda p: None, r"complete-sky option max_zenith_deg: expected 0 < degrees ≤ 180", "max_zenith_deg",
             ("--max-zenith-deg", "270")),
        Case("cli-reconstruct-features", "reconstruct", c, "--max-features 10", "fewer than 100 features",
             lambda p: None, r"reconstruct option max_features: expected at least 100, got 10", "max_features",
             ("--max-features", "10")),
        Case("cli-demo-site-aspect", "demo-site", c, "--width 100 --height 30", "captures not 2:1",
             lambda p: None, r"width: equirectangular captures are 2:1 .*got 100×30", "width",
             ("--width", "100", "--height", "30")),
        Case("cli-demo-site-exists", "demo-site", c, "--out PROJECT", "a project is there already (no --overwrite)",
             lambda p: None, r"project\.json: already exists; choose another --out or pass --overwrite", "project.json"),
        Case("cli-resample-face-size-text", "resample", c, "--face-size big", "not an integer (argparse)",
             lambda p: None, r"argument --face-size: invalid int value: 'big'", "--face-size", ("--face-size", "big"),
             exit_code=2),
        Case("cli-bake-device", "bake", c, "--device quantum", "not one of the choices (argparse)",
             lambda p: None, r"argument --device: invalid choice: 'quantum'", "--device", ("--device", "quantum"),
             exit_code=2),
    ]


def cases() -> list[Case]:
    return [*_mesh_cases(), *_virtual_cases(), *_project_cases(), *_cli_cases()]
