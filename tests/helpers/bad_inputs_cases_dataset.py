"""Bad-input cases of the manifests (the online dataset's ``manifest.json``, the views' ``views.json``) and the
point files (through ``mrgrid validate``, their recorded size and SHA-256 updated so that the file itself is what
fails)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from tests.helpers.bad_inputs_base import Case, edit_json, garbage, truncate

MF = "manifest.json"
COLOUR, DEPTH = "points/p0001.mr.colour.png", "points/p0001.depth.png"


def _mf(edit):
    return lambda d: edit_json(d / MF, edit)


def _rerecord(ds: Path, rel: str) -> None:
    """Record ``rel``'s current size and SHA-256 in the manifest, as a packager would have."""
    data = (ds / rel).read_bytes()

    def walk(node):
        if isinstance(node, dict):
            if node.get("path") == rel:
                node.update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
    edit_json(ds / MF, walk)


def _replace_image(ds: Path, rel: str, array: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(array).save(ds / rel, format="PNG")
    _rerecord(ds, rel)


def _strip(ds: Path, rel: str, faces: int) -> None:
    """The colour strip with ``faces`` faces instead of 6 (S × faces·S)."""
    from PIL import Image

    with Image.open(ds / rel) as im:
        rgb = np.asarray(im.convert("RGB"))
    _replace_image(ds, rel, rgb[: rgb.shape[1] * faces])


def _depth8(ds: Path) -> None:
    from PIL import Image

    with Image.open(ds / DEPTH) as im:
        codes = np.asarray(im)
    _replace_image(ds, DEPTH, (codes >> 8).astype(np.uint8))


def _point(n: int, d: dict) -> dict:
    return next(p for p in d["points"] if p["index"] == n)


def _manifest_cases() -> list[Case]:
    c = "manifests"
    return [
        Case("manifest-not-json", "validate", c, MF, "cut in the middle", lambda d: truncate(d / MF),
             r"not valid JSON", MF, base="dataset"),
        Case("manifest-missing-field", "info", c, MF, "no site.origin_wgs84.lat_deg",
             _mf(lambda d: d["site"]["origin_wgs84"].pop("lat_deg")), r"site\.origin_wgs84\.lat_deg: missing field", MF,
             base="dataset"),
        Case("manifest-lon-out-of-range", "validate", c, MF, "site longitude 540°",
             _mf(lambda d: d["site"]["origin_wgs84"].update(lon_deg=540.0)), r"site\.origin_wgs84\.lon_deg", MF,
             base="dataset"),
        Case("manifest-face-size", "validate", c, MF, "face_size 0", _mf(lambda d: d.update(face_size=0)),
             r"face_size", MF, base="dataset"),
        Case("manifest-face-size-type", "info", c, MF, "face_size \"8\" (a string)", _mf(lambda d: d.update(face_size="8")),
             r"face_size", MF, base="dataset"),
        Case("manifest-depth-encoding", "info", c, MF, "an unknown depth encoding",
             _mf(lambda d: d["depth"].update(encoding="png99-magic")), r"depth\.encoding", MF, base="dataset"),
        Case("manifest-point-ijk", "validate", c, MF, "a point's ijk not that of its index",
             _mf(lambda d: _point(1, d).update(ijk=[0, 1, 0])), r"points\[1\]\.ijk", MF, base="dataset"),
        Case("manifest-point-position", "validate", c, MF, "a point's position off its grid point",
             _mf(lambda d: _point(1, d).update(position=[500.0, 0.0, 50.0])), r"points\[1\]\.position", MF,
             base="dataset"),
        Case("manifest-dotdot-path", "validate", c, MF, "a file path with ..",
             _mf(lambda d: _point(1, d)["variants"]["mr"]["colour"].update(path="points/../../x.png")),
             r"'\.\.' in 'points/\.\./\.\./x\.png' not allowed", MF, base="dataset"),
        Case("manifest-checksum", "validate", c, MF, "a point file's SHA-256 changed",
             _mf(lambda d: _point(2, d)["variants"]["real"]["colour"].update(sha256="0" * 64)),
             r"p0002\.real\.colour\.png: SHA-256 differs", "p0002.real.colour.png", base="dataset"),
        Case("manifest-missing-file", "validate", c, MF, "a point file deleted",
             lambda d: (d / "points/p0002.mr.colour.png").unlink(), r"p0002\.mr\.colour\.png: file missing",
             "p0002.mr.colour.png", base="dataset"),
        Case("views-index-face-size", "bake", c, "real_views/views.json", "face_size \"8\" (a string)",
             lambda p: edit_json(p / "real_views/views.json", lambda d: d.update(face_size="8")),
             r"face_size: expected a positive integer, got '8'", "views.json"),
        Case("views-index-other-grid", "package", c, "mr_views/views.json", "made for a 2 × 2 grid",
             lambda p: edit_json(p / "mr_views/views.json", lambda d: d["grid"].update(counts=[2, 2])),
             r"was made for another grid, face size or kind", "views.json"),
    ]


def _point_cases() -> list[Case]:
    c = "point files"
    return [
        Case("point-truncated-header", "validate", c, COLOUR, "cut inside the PNG header",
             lambda d: (truncate(d / COLOUR, 0.05), _rerecord(d, COLOUR)), r"not a readable image",
             "p0001.mr.colour.png", base="dataset"),
        Case("point-truncated", "validate", c, COLOUR, "cut to half its bytes",
             lambda d: (truncate(d / COLOUR), _rerecord(d, COLOUR)), r"truncated|not a readable|does not decode|cannot read",
             "p0001.mr.colour.png", base="dataset", cli_args=("--decode",)),
        Case("point-wrong-size", "validate", c, COLOUR, "a strip of 5 faces (S × 5S)", lambda d: _strip(d, COLOUR, 5),
             r"image is 8×40, expected 8×48", "p0001.mr.colour.png", base="dataset"),
        Case("point-depth-8-bit", "validate", c, DEPTH, "8-bit depth where png16-inverse needs 16 bits",
             _depth8, r"8-bit|16-bit|bit depth", "p0001.depth.png", base="dataset", cli_args=("--decode",)),
        Case("point-not-an-image", "validate", c, COLOUR, "text where the PNG was",
             lambda d: ((d / COLOUR).write_text("not a png\n"), _rerecord(d, COLOUR)), r"not a readable image",
             "p0001.mr.colour.png", base="dataset"),
        Case("view-truncated-package", "package", c, "mr_views/p00000.exr", "a baked view cut to half after baking",
             lambda p: truncate(p / "mr_views/p00000.exr"), r"p00000: mr: mr_views/p00000\.exr differs from the digest",
             "p00000.exr"),
    ]


#: ``mrgrid render`` of two frames over the dataset base (its path written by ``_with_path``).
RENDER = ("--path", "{root}/path.json", "--out", "{root}/frames", "--width", "32", "--height", "16")


def _with_path(make):
    """``make``, after writing the camera path ``RENDER`` reads into the dataset copy."""
    def run(ds: Path) -> None:
        import json

        key = {"heading_deg": 0.0, "pitch_deg": -10.0, "roll_deg": 0.0, "position": [0.0, 0.0, 50.0]}
        (ds / "path.json").write_text(json.dumps({"format": "mrgrid-camera-path", "version": "1.0", "fps": 2.0,
                                                  "keyframes": [{"t": 0.0, **key}, {"t": 0.5, **key}]}))
        make(ds)
    return run


def _mesh_cases() -> list[Case]:
    c = "meshes"
    return [
        Case("dataset-mesh-garbage", "render", c, "mesh.glb", "the proxy mesh replaced by random bytes (size and digest recorded)",
             _with_path(lambda d: (garbage(d / "mesh.glb"), _rerecord(d, "mesh.glb"))), r"cannot read mesh", "mesh.glb",
             base="dataset", cli_args=RENDER),
        Case("dataset-mesh-nan", "render", c, "mesh.glb", "the proxy mesh with NaN vertices",
             _with_path(_nan_mesh), r"not finite", "mesh.glb", base="dataset", cli_args=RENDER),
        Case("dataset-mesh-truncated", "render", c, "mesh.glb", "the proxy mesh cut to half (the manifest's size kept)",
             _with_path(lambda d: truncate(d / "mesh.glb")), r"size \d+ bytes but the manifest says", "mesh.glb",
             base="dataset", cli_args=RENDER),
    ]


def _nan_mesh(ds: Path) -> None:
    import trimesh

    mesh = trimesh.load(ds / "mesh.glb", force="mesh", process=False)
    v = np.array(mesh.vertices)
    v[0] = np.nan
    trimesh.Trimesh(v, mesh.faces, process=False).export(ds / "mesh.glb")
    _rerecord(ds, "mesh.glb")


def cases() -> list[Case]:
    return [*_manifest_cases(), *_point_cases(), *_mesh_cases()]
