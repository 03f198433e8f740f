"""``mrgrid reconstruct`` as a step, without SfM: an existing EQUIRECTANGULAR model of known poses.

A synthetic project (8 tiny captures on a loop at 50 m, GPS made from the true centres
with pyproj's inverse, a ground mesh) and a COLMAP model written in an arbitrary SfM
frame; the step must recover the true poses, name bad GPS fixes, report unregistered
captures and refuse bad meshes. The SfM path itself is ``test_reconstruct_demo.py``.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mrgrid.errors import InputError, MrgridError
from mrgrid.grid import GridSpec
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.progress import Progress
from mrgrid.project import Project, ProjectSettings, Site
from operators.reconstruct.align import Sim3
from operators.reconstruct.frames import colmap_pano_from_world
from operators.reconstruct.icp import MeshAlign
from operators.reconstruct.options import ReconstructOptions
from operators.reconstruct.step import reconstruct_status, run_reconstruct

pycolmap = pytest.importorskip("pycolmap")
trimesh = pytest.importorskip("trimesh")

W, H = 64, 32
N = 8
ORIGIN = (34.69, 135.8, 100.0)
SFM_FROM_ENU = Sim3(0.08, np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]), np.array([1.0, -2.0, 0.5]))


def _rz(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _truth() -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for i in range(N):
        a = 2 * np.pi * i / N
        centre = np.array([45 * np.cos(a), 45 * np.sin(a), 50 + 2 * np.sin(3 * a)])
        out.append((_rz(a + 0.3) @ _rx(0.02 * np.cos(i)), centre))
    return out


def _wgs84_from_enu(enu: np.ndarray) -> np.ndarray:
    from pyproj import Transformer

    lat0, lon0, h0 = ORIGIN
    t = Transformer.from_pipeline(
        "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat0} +lon_0={lon0} +h_0={h0}")
    lon, lat, h = t.transform(enu[:, 0], enu[:, 1], enu[:, 2], direction="INVERSE")
    return np.column_stack([lat, lon, h])


def _write_gps(project: Project, enu: np.ndarray, override: dict[int, tuple] | None = None) -> None:
    lla = _wgs84_from_enu(enu)
    with open(project.path("inputs", "gps.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["image", "lat_deg", "lon_deg", "height_m", "time_utc"])
        for i, (lat, lon, h) in enumerate(lla):
            row = (override or {}).get(i, (f"{lat:.10f}", f"{lon:.10f}", f"{h:.4f}"))
            w.writerow([f"inputs/captures/c{i:03d}.png", *row, f"2025-04-30T20:50:{i:02d}Z"])


def _write_model(path, truth, skip: tuple[int, ...] = ()) -> None:
    """An EQUIRECTANGULAR model in the SfM frame, with ground points observed by every image."""
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera.create_from_model_id(camera_id=1, model=pycolmap.CameraModelId.EQUIRECTANGULAR,
                                               focal_length=0.0, width=W, height=H)
    rec.add_camera_with_trivial_rig(cam)
    rng = np.random.default_rng(0)
    ground_enu = np.column_stack([rng.uniform(-60, 60, 30), rng.uniform(-60, 60, 30), np.zeros(30)])
    ground = SFM_FROM_ENU.apply(ground_enu)
    poses = {}
    for i, (r, c) in enumerate(truth):
        if i in skip:
            continue
        rot = colmap_pano_from_world(r) @ SFM_FROM_ENU.rotation.T  # pano_from_sfm-world
        t = -rot @ SFM_FROM_ENU.apply(c)
        poses[i + 1] = pycolmap.Rigid3d(pycolmap.Rotation3d(rot), t.reshape(3, 1))
        kps = np.asarray(cam.img_from_cam(ground @ rot.T + t))
        rec.add_image_with_trivial_frame(
            pycolmap.Image(name=f"c{i:03d}.png", keypoints=kps, camera_id=1, image_id=i + 1), poses[i + 1])
    for k, xyz in enumerate(ground):
        track = pycolmap.Track()
        for image_id in poses:
            track.add_element(image_id, k)
        rec.add_point3D(xyz, track, np.array([128, 128, 128], np.uint8))
    rec.update_point_3d_errors()
    path.mkdir(parents=True)
    rec.write_binary(path)


@pytest.fixture
def project(tmp_path):
    from PIL import Image

    settings = ProjectSettings("t", Site(*ORIGIN, "2025-04-30T20:51:00Z"), GridSpec((-40, -40), (40, 40), (3, 3)))
    p = Project(tmp_path / "p").create(settings)
    p.path("captures").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    for i in range(N):
        Image.fromarray(rng.integers(0, 255, (H, W, 3), dtype=np.uint8)).save(p.path("captures", f"c{i:03d}.png"))
    mask = np.zeros((H, W), np.uint8)
    mask[:5] = 255
    Image.fromarray(mask).save(p.path("inputs", "mask.png"))
    truth = _truth()
    _write_gps(p, np.array([c for _, c in truth]))
    PoseSet([PanoPose(f"inputs/captures/c{i:03d}.png", r, c) for i, (r, c) in enumerate(truth)],
            source="truth").write(p.path("truth", "poses.json"))
    _write_model(tmp_path / "model", truth)
    return p, truth, tmp_path / "model"


def _run(p: Project, model, **kw):
    opts = ReconstructOptions(existing_model=model, **kw)
    return run_reconstruct(p, opts, Progress.silent()), opts


def test_recovers_the_true_poses_and_writes_every_output(project):
    p, truth, model = project
    res, opts = _run(p, model)
    poses = PoseSet.read(p.path("reconstruction", "poses.json"))
    assert len(poses.registered()) == N
    for pano, (r, c) in zip(poses.panoramas, truth, strict=True):
        assert np.allclose(pano.rotation, r, atol=1e-6) and np.allclose(pano.centre, c, atol=1e-4)
        assert pano.time_utc.startswith("2025-04-30T20:50:")
    r = res.report
    for key in ("registered", "total", "reprojection_error_px", "centre_rmse_m", "rotation_err_deg", "seconds"):
        assert key in r
    assert (r["registered"], r["total"]) == (N, N)
    assert r["centre_rmse_m"] < 1e-3 and r["rotation_err_deg"] < 1e-3
    assert r["reprojection_error_px"] < 1e-3
    assert r["gps"]["outliers"] == [] and r["gps"]["residual_rmse_inliers_m"] < 1e-3
    rec = p.path("reconstruction")
    for rel in ("cameras.json", "points.ply", "state.json", "colmap/equirect/images.bin"):
        assert (rec / rel).is_file(), rel
    enu = pycolmap.Reconstruction(rec / "colmap" / "equirect")
    assert np.abs(np.array([q.xyz for q in enu.points3D.values()])[:, 2]).max() < 1e-4  # ground at z = 0 in ENU
    assert "8/8 panoramas registered" in p.path("reports", "reconstruct.txt").read_text()
    assert reconstruct_status(p, opts).complete


def test_status_goes_stale_when_an_input_changes(project):
    p, truth, model = project
    _, opts = _run(p, model)
    enu = np.array([c for _, c in truth]) + [0.5, 0, 0]
    _write_gps(p, enu)
    st = reconstruct_status(p, opts)
    assert not st.complete and "stale" in st.detail


def test_a_one_km_gps_outlier_and_a_nan_fix_are_named_and_left_out(project):
    p, truth, model = project
    enu = np.array([c for _, c in truth])
    enu[2] += [1000.0, 0, 0]
    _write_gps(p, enu, override={5: ("nan", "135.8", "150")})
    res, _ = _run(p, model)
    g = res.report["gps"]
    assert g["outliers"] == ["inputs/captures/c002.png"]
    assert list(g["rejected"]) == ["inputs/captures/c005.png"] and "nan" in g["rejected"]["inputs/captures/c005.png"]
    assert res.report["centre_rmse_m"] < 1e-3  # the rest are exact
    text = p.path("reports", "reconstruct.txt").read_text()
    assert "GPS outliers (not used): c002.png" in text and "c005.png: line 7: lat_deg is nan" in text


def test_fewer_than_three_fixes(project):
    p, truth, model = project
    _write_gps(p, np.array([c for _, c in truth]), override={i: ("", "", "") for i in range(2, N)})
    with pytest.raises(InputError, match=r"gps.csv: 2 usable GPS fix\(es\), at least 3"):
        _run(p, model)


def test_unregistered_panoramas_are_reported_and_the_rest_kept(project, tmp_path):
    p, truth, _ = project
    _write_model(tmp_path / "partial", truth, skip=(3, 6))
    res, _ = _run(p, tmp_path / "partial")
    assert (res.report["registered"], res.report["total"]) == (6, 8)
    assert res.report["unregistered"] == ["inputs/captures/c003.png", "inputs/captures/c006.png"]
    poses = PoseSet.read(p.path("reconstruction", "poses.json"))
    assert [q.registered for q in poses.panoramas] == [i not in (3, 6) for i in range(N)]
    assert "not registered: c003.png, c006.png" in p.path("reports", "reconstruct.txt").read_text()


def test_too_few_registered_for_the_metric_frame(project, tmp_path):
    p, truth, _ = project
    _write_model(tmp_path / "two", truth, skip=tuple(range(2, N)))
    with pytest.raises(MrgridError, match=r"2/8 panoramas registered, fewer than min_registered = 3; not registered: c002"):
        _run(p, tmp_path / "two")
    with pytest.raises(MrgridError, match=r"only 2 registered panorama\(s\) have a usable GPS fix"):
        _run(p, tmp_path / "two", min_registered=1)


def _ground_mesh(scale: float = 1.0) -> trimesh.Trimesh:
    g = np.linspace(-150, 150, 31)
    x, y = np.meshgrid(g, g)
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)]) * scale
    i = np.arange(30)
    a = (i[:, None] * 31 + i[None, :]).ravel()
    f = np.vstack([np.column_stack([a, a + 1, a + 31]), np.column_stack([a + 1, a + 32, a + 31])])
    return trimesh.Trimesh(v, f, process=False)


def test_mesh_import_site_frame_and_millimetres(project):
    p, _, model = project
    _ground_mesh().export(p.path("inputs", "real_mesh.ply"))
    res, _ = _run(p, model, mesh_align=MeshAlign.VERTICAL)
    m = res.report["mesh"]
    assert m["frame_in_file"] == "site" and m["sparse_to_mesh_median_m"]["site"] < 1e-3
    assert p.path("reconstruction", "real_mesh.ply").is_file()
    assert res.report["centre_rmse_m"] < 0.05  # the refinement keeps an already exact alignment
    photo = res.report["photo_align"]  # random-noise captures do not show the mesh: nothing kept, and why
    assert not photo["accepted"] and ("do not match the mesh" in photo["why"] or "no better" in photo["why"])
    assert "photometric refinement not kept" in p.path("reports", "reconstruct.txt").read_text()
    _ground_mesh(1000.0).export(p.path("inputs", "real_mesh.ply"))
    with pytest.raises(InputError, match="real_mesh.ply: implausible extent.*millimetres"):
        _run(p, model)


def test_captures_wider_than_the_photometric_limit_are_reduced_with_their_mask(project, monkeypatch):
    import operators.reconstruct.photo as photo
    import operators.reconstruct.step as step

    p, _, model = project
    _ground_mesh().export(p.path("inputs", "real_mesh.ply"))
    seen = {}
    real = photo.refine_photometric

    def spy(names, rotations, centres, lum, valid, mesh, settings, **kw):
        seen["lum"], seen["valid"] = {x.shape for x in lum}, {(v.shape, v.dtype) for v in valid}
        seen["settings"] = settings
        return real(names, rotations, centres, lum, valid, mesh, settings, **kw)

    monkeypatch.setattr(step, "PHOTO_MAX_WIDTH", W // 2)
    monkeypatch.setattr(photo, "refine_photometric", spy)
    res, _ = _run(p, model, photo_fit_position=False, photo_highpass_px=0.5)
    assert seen["lum"] == {(H // 2, W // 2)} and seen["valid"] == {((H // 2, W // 2), np.dtype(bool))}
    assert res.report["photo_align"] is not None
    # the options reach the refinement
    assert (seen["settings"].fit_position, seen["settings"].highpass_px, seen["settings"].parameters()) == (False, 0.5, 4)


def test_cameras_json_describes_the_panorama_camera(project):
    p, _, model = project
    _run(p, model)
    cams = json.loads(p.path("reconstruction", "cameras.json").read_text())
    assert cams["panorama_camera"] == {"model": "EQUIRECTANGULAR", "width": W, "height": H}
    assert cams["views"] == []  # an equirect model has no virtual views


def test_an_unreadable_capture_is_named(project, tmp_path):
    pytest.importorskip("cv2")
    from operators.reconstruct.rig import cube_rig, make_processor

    p, _, _ = project
    bad = p.path("captures", "c003.png")
    bad.write_bytes(b"not a png")
    proc = make_processor(cube_rig(64), p.path("captures"), tmp_path / "work", None)
    proc.process("c000.png")
    assert len(list((tmp_path / "work" / "images").rglob("*.png"))) == 6
    with pytest.raises(InputError, match=r"c003.png: not a readable image"):
        proc.process("c003.png")


def test_bad_options_name_the_option(project):
    p, _, model = project
    with pytest.raises(InputError, match="reconstruct option max_gps_error_m"):
        _run(p, model, max_gps_error_m=0.0)
    with pytest.raises(InputError, match="existing model: not a folder"):
        _run(p, p.root / "nowhere")


def test_views_exposed_for_the_sky_are_brightened_for_sift_and_never_darkened():
    from operators.reconstruct.rig import CONTRAST_WHITE, normalise_contrast

    rng = np.random.default_rng(0)
    dark = rng.integers(0, 40, (32, 32, 3)).astype(np.uint8)
    keep = np.ones((32, 32), bool)
    keep[:, :4] = False
    dark[:, :4] = 255  # the masked vehicle is bright: it must not set the gain
    out = normalise_contrast(dark, keep)
    top = np.percentile(out[keep].max(-1), 99)
    assert abs(top - CONTRAST_WHITE) <= 8
    ratio = out[keep].astype(float) / np.maximum(dark[keep], 1)
    assert np.median(ratio[dark[keep] > 10]) == pytest.approx(CONTRAST_WHITE / np.percentile(dark[keep].max(-1), 99),
                                                             rel=0.05)  # one gain: the contrast SIFT sees
    bright = rng.integers(0, 256, (32, 32, 3)).astype(np.uint8)
    assert np.array_equal(normalise_contrast(bright, keep), bright)  # already spans the range
    assert np.array_equal(normalise_contrast(dark, np.zeros_like(keep)), dark)  # nothing kept: unchanged


@pytest.mark.parametrize("content, why", [
    (b"", "not a readable mesh|holds no triangles"),
    (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
     b"element face 1\nproperty list uchar int vertex_indices\nend_header\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     "has NaN or infinite vertex"),
])
def test_a_broken_mesh_stops_the_step_before_sfm_writes_anything(project, content, why):
    p, _, _ = project
    p.path("inputs", "real_mesh.ply").write_bytes(content)
    with pytest.raises(InputError, match=rf"real_mesh.ply: ({why})"):
        run_reconstruct(p, ReconstructOptions(), Progress.silent())  # SfM would run: no existing model
    rec = p.path("reconstruction")
    assert not rec.exists() or not any(rec.rglob("*")), sorted(rec.rglob("*"))
