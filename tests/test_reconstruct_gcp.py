"""Ground control points in ``mrgrid reconstruct`` (operators/reconstruct/gcp.py): triangulation, the weighted
fit, bad input, and the step on the synthetic project of ``test_reconstruct.py`` with noisy GPS.

Pure numpy parts run in milliseconds; the step tests use an existing EQUIRECTANGULAR model (seconds).
The tiny demo site's gate (≤ 1 m, ≤ 0.5° with GCPs) is in ``test_reconstruct_demo.py``.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from mrgrid.conventions import equirect_px_from_dirs
from mrgrid.errors import InputError
from operators.reconstruct.align import Sim3, umeyama
from operators.reconstruct.frames import colmap_pano_from_world
from operators.reconstruct.gcp import (
    GcpSet,
    load_gcps,
    read_gcp_csv,
    read_observations,
    triangulate_gcps,
    triangulate_rays,
)
from operators.reconstruct.gcp_fit import fit_with_gcps, weighted_umeyama
from operators.reconstruct.models import PanoPoseSfm

W, H = 512, 256
SFM_FROM_ENU = Sim3(0.08, np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]), np.array([1.0, -2.0, 0.5]))
GCPS_ENU = np.array([[3.0, 1.0, 0.0], [-30.0, -28.0, 0.4], [31.0, -35.0, -0.3], [36.0, 25.0, 0.2], [-30.0, 24.0, 0.0]])


def _rz(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _cameras(n: int = 8) -> list[tuple[np.ndarray, np.ndarray]]:
    """(world_from_pano, centre) in ENU on a loop at 50 m."""
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        out.append((_rz(a + 0.3), np.array([50 * np.cos(a), 50 * np.sin(a), 50 + 2 * np.sin(3 * a)])))
    return out


def _sfm_poses(cams) -> dict[str, PanoPoseSfm]:
    """The cameras in the SfM frame SFM_FROM_ENU, in pycolmap's pano convention."""
    return {f"c{i:03d}.png": PanoPoseSfm(colmap_pano_from_world(r) @ SFM_FROM_ENU.rotation.T, SFM_FROM_ENU.apply(c))
            for i, (r, c) in enumerate(cams)}


def _clicks(cams, points, sigma_px: float = 0.0, seed: int = 0) -> list[tuple[str, str, float, float]]:
    rng = np.random.default_rng(seed)
    rows = []
    for i, (r, c) in enumerate(cams):
        for j, p in enumerate(points):
            x, y = equirect_px_from_dirs(r.T @ (p - c), W, H) + rng.normal(0, sigma_px, 2) * (sigma_px > 0)
            rows.append((f"c{i:03d}.png", f"GCP{j + 1}", float(x) % W, float(np.clip(y, 0, H))))
    return rows


def _gcpset(points_enu, rows) -> GcpSet:
    from operators.reconstruct.gcp import GcpObservation

    names = [f"GCP{j + 1}" for j in range(len(points_enu))]
    g = GcpSet(None, None, names, np.zeros((len(names), 3)), size=(W, H))
    g.enu = {n: np.asarray(p, float) for n, p in zip(names, points_enu, strict=True)}
    g.observations = [GcpObservation(*row, line=k + 2) for k, row in enumerate(rows)]
    return g


# ----------------------------------------------------------------------------- triangulation


def test_rays_through_a_point_give_it_back():
    rng = np.random.default_rng(3)
    x = np.array([4.0, -7.0, 1.5])
    c = rng.uniform(-50, 50, (6, 3))
    got, res = triangulate_rays(c, (x - c) * rng.uniform(0.1, 3, (6, 1)))
    assert np.allclose(got, x, atol=1e-9) and np.all(res < 1e-9)


def test_parallel_rays_are_refused():
    c = np.array([[0.0, 0, 0], [0.0, 0.001, 0]])
    with pytest.raises(ValueError, match="parallel"):
        triangulate_rays(c, np.array([[1.0, 0, 0], [1.0, 0, 0]]))


def test_gcps_are_triangulated_in_the_sfm_frame_from_equirect_clicks():
    cams = _cameras()
    g = _gcpset(GCPS_ENU, _clicks(cams, GCPS_ENU))
    tri = triangulate_gcps(g, _sfm_poses(cams), (W, H))
    for t, p in zip(tri, GCPS_ENU, strict=True):
        assert t.why == "" and len(t.images) == len(cams)
        assert np.allclose(t.point, SFM_FROM_ENU.apply(p), atol=1e-9)
        assert np.all(t.ray_angles_px < 1e-6)


def test_one_observation_or_an_unregistered_capture_skips_the_gcp_and_says_why():
    cams = _cameras()
    rows = [r for r in _clicks(cams, GCPS_ENU) if r[1] != "GCP2" or r[0] == "c000.png"]
    poses = _sfm_poses(cams)
    del poses["c005.png"]
    tri = {t.name: t for t in triangulate_gcps(_gcpset(GCPS_ENU, rows), poses, (W, H))}
    assert tri["GCP2"].point is None and "1 usable observation" in tri["GCP2"].why
    assert tri["GCP1"].unregistered == 1 and len(tri["GCP1"].images) == len(cams) - 1


def test_a_misclicked_observation_is_dropped():
    cams = _cameras()
    rows = _clicks(cams, GCPS_ENU)
    k = next(i for i, r in enumerate(rows) if r == rows[0])
    rows[k] = (rows[k][0], rows[k][1], (rows[k][2] + 40) % W, rows[k][3])
    t = triangulate_gcps(_gcpset(GCPS_ENU, rows), _sfm_poses(cams), (W, H))[0]
    assert t.dropped == ["c000.png"] and np.allclose(t.point, SFM_FROM_ENU.apply(GCPS_ENU[0]), atol=1e-6)


# ----------------------------------------------------------------------------- the weighted fit


def test_weighted_umeyama_is_exact_and_equals_umeyama_with_equal_weights():
    rng = np.random.default_rng(3)
    src = rng.normal(0, 10, (7, 3))
    true = SFM_FROM_ENU.inverse()
    fit = weighted_umeyama(src, true.apply(src), rng.uniform(0.1, 5, 7))
    assert np.isclose(fit.scale, true.scale) and np.allclose(fit.rotation, true.rotation, atol=1e-9)
    assert np.allclose(fit.translation, true.translation, atol=1e-9)
    noisy = true.apply(src) + rng.normal(0, 1, src.shape)
    a, b = weighted_umeyama(src, noisy, np.full(7, 3.0)), umeyama(src, noisy)
    assert np.allclose(a.matrix(), b.matrix(), atol=1e-9)


def _fit(cams, gps_sigma: float, gcp_points_enu, seed: int = 1, **kw):
    rng = np.random.default_rng(seed)
    centres = np.array([c for _, c in cams])
    gps = centres + rng.normal(0, gps_sigma, centres.shape)
    src = SFM_FROM_ENU.apply(centres)
    g = _gcpset(gcp_points_enu, _clicks(cams, GCPS_ENU))  # clicks of the *true* targets
    tri = triangulate_gcps(g, _sfm_poses(cams), (W, H))
    gps_fit = umeyama(src, gps)
    return gps_fit, fit_with_gcps(tri, g.enu, src, gps, gps_fit, 0.05, 2.5, 1.0, **kw), src, centres


def test_exact_gcps_beat_noisy_gps_by_far():
    cams = _cameras()
    gps_fit, fit, src, centres = _fit(cams, 2.0, GCPS_ENU)
    err_gps = np.sqrt(np.mean(np.sum((gps_fit.apply(src) - centres) ** 2, 1)))
    err_gcp = np.sqrt(np.mean(np.sum((fit.sim3.apply(src) - centres) ** 2, 1)))
    assert err_gps > 0.5 and err_gcp < 0.05 * err_gps, (err_gps, err_gcp)
    assert fit.used == [f"GCP{j + 1}" for j in range(5)] and max(fit.residuals_m.values()) < 0.05
    from operators.reconstruct.frames import rotation_angle_deg

    assert rotation_angle_deg(fit.sim3.rotation, SFM_FROM_ENU.inverse().rotation) < 0.02


def test_noise_free_everything_is_recovered_exactly():
    cams = _cameras()
    _, fit, src, centres = _fit(cams, 0.0, GCPS_ENU)
    assert np.allclose(fit.sim3.apply(src), centres, atol=1e-6)


def test_a_wrongly_surveyed_gcp_is_rejected_and_a_check_point_held_out():
    cams = _cameras()
    survey = GCPS_ENU.copy()
    survey[2] += [4.0, 0, 0]
    _, fit, _, _ = _fit(cams, 2.0, survey, check={"GCP1"})
    assert "GCP3" in fit.rejected and "residual" in fit.rejected["GCP3"]
    assert fit.used == ["GCP2", "GCP4", "GCP5"] and fit.check_residuals_m["GCP1"] < 0.05


# ----------------------------------------------------------------------------- bad input


def _write(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


GOOD_GCP = [("A", "34.69", "135.80", "100.0"), ("B", "34.6901", "135.8001", "100.2")]


@pytest.mark.parametrize("row,match", [
    (("B", "nan", "135.8", "100"), r"gcp.csv: lat_deg: line 3: lat_deg is nan"),
    (("B", "34.69", "abc", "100"), r"gcp.csv: lon_deg: line 3: expected a number, got 'abc'"),
    (("B", "34.69", "135.8", ""), r"gcp.csv: height_m: line 3: height_m is empty"),
    (("A", "34.69", "135.8", "100"), r"gcp.csv: name: line 3: GCP 'A' is listed again \(first on line 2\)"),
    (("B", "95", "135.8", "100"), r"gcp.csv: lat_deg: line 3: lat_deg = 95 is beyond"),
])
def test_bad_gcp_rows_name_the_file_line_and_field(tmp_path, row, match):
    path = _write(tmp_path / "gcp.csv", ["name", "lat_deg", "lon_deg", "height_m"], [GOOD_GCP[0], row])
    with pytest.raises(InputError, match=match):
        read_gcp_csv(path)


def test_a_missing_gcp_column_is_named(tmp_path):
    path = _write(tmp_path / "gcp.csv", ["name", "lat_deg", "lon_deg"], [("A", "1", "2")])
    with pytest.raises(InputError, match=r"gcp.csv: header: missing column\(s\) height_m"):
        read_gcp_csv(path)


CAPS = ["inputs/captures/c000.png", "inputs/captures/c001.png"]


@pytest.mark.parametrize("row,match", [
    (("c009.png", "A", "10", "10"), r"gcp_observations.csv: image: line 3: 'c009.png' is not among the captures"),
    (("c001.png", "Z", "10", "10"), r"gcp_observations.csv: gcp: line 3: GCP 'Z' is not in the GCP file"),
    (("c001.png", "A", "600", "10"), r"gcp_observations.csv: x_px: line 3: x_px = 600 is outside the image \(0 … 512\)"),
    (("c001.png", "A", "10", "-1"), r"gcp_observations.csv: y_px: line 3: y_px = -1 is outside the image"),
    (("c001.png", "A", "NaN", "10"), r"gcp_observations.csv: x_px: line 3: x_px is NaN"),
    (("c000.png", "A", "11", "10"), r"gcp_observations.csv: gcp: line 3: A in c000.png is listed again"),
])
def test_bad_observation_rows_name_the_file_line_and_field(tmp_path, row, match):
    path = _write(tmp_path / "gcp_observations.csv", ["image", "gcp", "x_px", "y_px"],
                  [("inputs/captures/c000.png", "A", "10.5", "20.25"), row])
    with pytest.raises(InputError, match=match):
        read_observations(path, CAPS, ["A", "B"], (W, H))


def test_load_gcps_converts_the_survey_to_enu(tmp_path):
    gcp = _write(tmp_path / "gcp.csv", ["name", "lat_deg", "lon_deg", "height_m"], GOOD_GCP)
    obs = _write(tmp_path / "obs.csv", ["image", "gcp", "x_px", "y_px"], [("c001.png", "B", "1", "2")])
    g = load_gcps(gcp, obs, CAPS, (W, H), (34.69, 135.80, 100.0))
    assert np.allclose(g.enu["A"], 0, atol=1e-6) and g.enu["B"][1] > 10 and abs(g.enu["B"][2] - 0.2) < 0.01
    assert g.observations[0].image == "inputs/captures/c001.png"


# ----------------------------------------------------------------------------- the step


@pytest.fixture
def step_project(tmp_path):
    """test_reconstruct's synthetic project (64 × 32 captures, exact model) with GPS σ 2 m and 5 GCPs."""
    pytest.importorskip("pycolmap")
    import test_reconstruct as tr

    from mrgrid.grid import GridSpec
    from mrgrid.poses import PanoPose, PoseSet
    from mrgrid.project import Project, ProjectSettings, Site

    settings = ProjectSettings("t", Site(*tr.ORIGIN, "2025-04-30T20:51:00Z"), GridSpec((-40, -40), (40, 40), (3, 3)))
    p = Project(tmp_path / "p").create(settings)
    p.path("captures").mkdir(parents=True, exist_ok=True)
    from PIL import Image

    rng = np.random.default_rng(3)
    for i in range(tr.N):
        Image.fromarray(rng.integers(0, 255, (tr.H, tr.W, 3), dtype=np.uint8)).save(p.path("captures", f"c{i:03d}.png"))
    Image.fromarray(np.zeros((tr.H, tr.W), np.uint8)).save(p.path("inputs", "mask.png"))
    truth = tr._truth()
    centres = np.array([c for _, c in truth])
    tr._write_gps(p, centres + np.random.default_rng(7).normal(0, [2, 2, 3], centres.shape))
    PoseSet([PanoPose(f"inputs/captures/c{i:03d}.png", r, c) for i, (r, c) in enumerate(truth)],
            source="truth").write(p.path("truth", "poses.json"))
    tr._write_model(tmp_path / "model", truth)
    lla = tr._wgs84_from_enu(GCPS_ENU)
    _write(p.path("inputs", "gcp.csv"), ["name", "lat_deg", "lon_deg", "height_m"],
           [(f"GCP{j + 1}", f"{a:.10f}", f"{b:.10f}", f"{c:.4f}") for j, (a, b, c) in enumerate(lla)])
    rows = []
    for i, (r, c) in enumerate(truth):
        for j, q in enumerate(GCPS_ENU):
            x, y = equirect_px_from_dirs(r.T @ (q - c), tr.W, tr.H)
            rows.append((f"inputs/captures/c{i:03d}.png", f"GCP{j + 1}", f"{x:.6f}", f"{y:.6f}"))
    _write(p.path("inputs", "gcp_observations.csv"), ["image", "gcp", "x_px", "y_px"], rows)
    return p, tmp_path / "model"


def _run(p, model, **kw):
    from mrgrid.progress import Progress
    from operators.reconstruct.options import ReconstructOptions
    from operators.reconstruct.step import run_reconstruct

    return run_reconstruct(p, ReconstructOptions(existing_model=model, **kw), Progress.silent()).report


def test_the_step_uses_gcps_and_reports_them(step_project):
    p, model = step_project
    without = _run(p, model, use_gcp=False)
    r = _run(p, model, gcp_check="GCP5")
    assert without["gcp"] is None and without["centre_rmse_m"] > 0.5
    assert r["centre_rmse_m"] < 0.02 and r["rotation_err_deg"] < 0.02, r["centre_rmse_m"]
    g = r["gcp"]
    assert g["used"] == 4 and g["used_names"] == ["GCP1", "GCP2", "GCP3", "GCP4"] and g["rmse_m"] < 0.02
    assert set(g["residuals_m"]) == {"GCP1", "GCP2", "GCP3", "GCP4"}
    assert g["check_points"] == ["GCP5"] and g["check_rmse_m"] < 0.02
    # every GCP triangulated again from the poses as delivered, the check point too
    d = g["delivered"]
    assert set(d["residuals_m"]) == {"GCP1", "GCP2", "GCP3", "GCP4", "GCP5"} and d["check_rmse_m"] < 0.02
    assert d["rmse_m"] == pytest.approx(g["rmse_m"], abs=0.01)  # no refinement after the GCP fit here
    # and what to expect of each: its rays' triangulation with the clicks' σ, and the survey's σ (0.05 m)
    assert all(0.05 <= v["sigma_m"] < 0.5 and np.isfinite(v["mahalanobis"]) for v in d["points"].values())
    assert d["points"]["GCP5"]["residual_m"] == pytest.approx(d["residuals_m"]["GCP5"])
    u = g["uncertainty"]  # the GCP fit's covariance, propagated (operators/reconstruct/uncertainty.py)
    assert u["centre_sigma_m"] and all(k.startswith("inputs/captures/c") for k in u["centre_sigma_m"])
    # the survey σ (gcp_sigma_m 0.05 m) over a 60 m spread bounds it: ≈ 0.15°, ≈ 0.2 m at the cameras 80 m off
    assert all(0 < v < 0.5 for v in u["centre_sigma_m"].values()) and 0 < u["rotation_sigma_deg"] < 0.3
    assert set(u["check_points"]) == {"GCP5"} and np.isfinite(u["check_points"]["GCP5"]["mahalanobis"])
    for key in ("registered", "total", "reprojection_error_px", "centre_rmse_m", "rotation_err_deg", "seconds"):
        assert key in r
    text = p.path("reports", "reconstruct.txt").read_text()
    assert "GCP: 4 of 5 used (40 observations)" in text and "GCP check points" in text
    assert "GCPs from the delivered poses: RMS" in text


def test_missing_or_bad_gcp_files_name_the_file(step_project):
    p, model = step_project
    obs = p.path("inputs", "gcp_observations.csv")
    obs.rename(p.path("inputs", "elsewhere.csv"))
    with pytest.raises(InputError, match=r"gcp_observations.csv: GCP observations not found.*give both or neither"):
        _run(p, model)
    with pytest.raises(InputError, match=r"nothere.csv: .*reconstruct option gcp"):
        _run(p, model, gcp=p.root / "nothere.csv")
    r = _run(p, model, gcp_observations="inputs/elsewhere.csv")
    assert r["gcp"]["used"] == 5
    with pytest.raises(InputError, match=r"reconstruct option gcp_check.*unknown GCP\(s\) GCP9"):
        _run(p, model, gcp_observations="inputs/elsewhere.csv", gcp_check="GCP9")


def test_the_clicks_refinement_reports_every_click_and_bad_widths_are_named(step_project):
    """The step's plumbing of gcp_target_m (the refinement itself: test_reconstruct_gcp_refine.py). The
    synthetic captures are noise without targets, so most clicks are kept, each named with why."""
    p, model = step_project
    r = _run(p, model, gcp_target_m=2.5)
    ref = r["gcp"]["refinement"]
    assert ref["target_m"] == 2.5 and len(ref["clicks"]) == 40 and ref["refined"] + len(ref["kept"]) == 40
    assert all(k["why"] for k in ref["kept"]) and {c["gcp"] for c in ref["clicks"]} == {f"GCP{i}" for i in range(1, 6)}
    assert "GCP clicks refined to the targets' centres (2.5 m targets)" in p.path("reports", "reconstruct.txt").read_text()
    assert _run(p, model)["gcp"]["refinement"] is None  # 0 = no width given: the clicks as they are
    for bad in (-1.0, float("nan")):
        with pytest.raises(InputError, match="reconstruct option gcp_target_m"):
            _run(p, model, gcp_target_m=bad)


def test_the_anisotropic_fit_discounts_the_triangulations_vertical_noise():
    """GCPs triangulated from steep rays with angular noise: weighting each by its covariance
    (gcp_aniso) recovers the similarity better than one isotropic σ per GCP, over many draws."""
    from operators.reconstruct.align import Sim3
    from operators.reconstruct.gcp import triangulate_rays
    from operators.reconstruct.gcp_aniso import point_information, refine_anisotropic
    from operators.reconstruct.gcp_fit import weighted_umeyama

    rng = np.random.default_rng(3)
    truth = Sim3(2.0, np.eye(3), np.array([5.0, -3.0, 1.0]))
    gcps = np.array([[-30, -25, 0], [35, -20, 1], [30, 30, -1], [-25, 35, 0.5], [0, 0, 2]], float)  # ENU
    cams = np.array([[x, y, 45.0] for x in (-30, 0, 30) for y in (-30, 0, 30)])
    sigma = 0.004  # radians
    err_iso, err_aniso = [], []
    for _ in range(100):
        pts, infos = [], []
        for g in gcps:
            dirs = g[None] - cams
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            noisy = dirs + rng.normal(0, sigma, dirs.shape)
            src_c = truth.inverse().apply(cams)  # the rays in the SfM frame
            src_d = noisy @ truth.rotation  # rotation only (directions)
            x, _ = triangulate_rays(src_c, src_d)
            pts.append(x)
            infos.append(point_information(src_c, src_d, x, sigma))
        pts = np.array(pts)
        iso = weighted_umeyama(pts, gcps, np.ones(len(gcps)))
        aniso = refine_anisotropic(iso, pts, gcps, infos, 0.02, np.zeros((0, 3)), np.zeros((0, 3)), 2.5)[0]
        probe = np.array([[0.0, 0.0, 50.0], [60.0, 60.0, 45.0]])  # camera-like points away from the GCPs
        err_iso.append(np.linalg.norm(iso.apply(truth.inverse().apply(probe)) - probe, axis=1).mean())
        err_aniso.append(np.linalg.norm(aniso.apply(truth.inverse().apply(probe)) - probe, axis=1).mean())
    assert np.mean(err_aniso) < 0.95 * np.mean(err_iso), (np.mean(err_aniso), np.mean(err_iso))
