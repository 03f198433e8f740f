"""End to end: ``mrgrid reconstruct`` (pycolmap SfM) on the tiny demo site, checked against its truth.

The two tests take about 1 minute on 2 shared cores (up to 2 under load) on a copy of
the session's tiny demo site (generated once per session by ``tests/conftest.py``).

What is asserted: every panorama registers; the SfM alone is accurate (after the best
similarity onto the truth centres: < 0.25 m, < 0.5°, which also proves the pano-frame
convention); with the site's 5 ground control points the metric frame meets the issue #4
gate (centre RMSE ≤ 1.0 m, rotation ≤ 0.5°; measured 0.26 m, 0.10°), where the 8 GPS fixes
alone (σ = 2 m / 3 m) cannot (< 3 m, < 2.5°; measured 1.9 m, 1.2°: the true centres
themselves fitted to these fixes are 2.2 m, 2.0° off, see docs/reconstruct.md).
"""

from __future__ import annotations

import json
import shutil
import time

import pytest

from mrgrid.cli import main
from mrgrid.poses import PoseSet

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def tiny_site(tiny_site_master, tmp_path_factory):
    """A copy of the session's tiny demo site (tests/conftest.py), shared by this module's tests."""
    pytest.importorskip("pycolmap")
    root = tmp_path_factory.mktemp("recon") / "tiny"
    shutil.copytree(tiny_site_master.root, root)
    return root


def test_reconstruct_the_tiny_demo_site(tiny_site, capsys):
    t0 = time.monotonic()
    assert main(["reconstruct", str(tiny_site), "--progress", "none"]) == 0
    elapsed = time.monotonic() - t0
    r = json.loads((tiny_site / "reports" / "reconstruct.json").read_text())
    print(f"\nreconstruct on the tiny site: {elapsed:.1f} s\n" + (tiny_site / "reports" / "reconstruct.txt").read_text())
    assert r["registered"] == r["total"] == 8
    assert r["reprojection_error_px"] < 1.0
    sfm_alone = r["truth"]["after_best_fit_to_truth"]
    assert sfm_alone["centre_rmse_m"] < 0.25 and sfm_alone["rotation_err_max_deg"] < 0.5
    assert r["centre_rmse_m"] <= 1.0 and r["rotation_err_deg"] <= 0.5  # the gate of issue #4
    assert r["gps"]["outliers"] == []
    g = r["gcp"]
    assert g["used"] == 5 and g["rmse_m"] < 1.0 and set(g["residuals_m"]) == {f"GCP{i}" for i in range(1, 6)}
    poses = PoseSet.read(tiny_site / "reconstruction" / "poses.json")
    assert len(poses.registered()) == 8
    cams = json.loads((tiny_site / "reconstruction" / "cameras.json").read_text())
    assert sorted(v["look"] for v in cams["views"]) == ["+X", "+Y", "+Z", "-X", "-Y", "-Z"]
    # a re-run finds everything up to date; one with another GPS threshold reuses the SfM model (the photometric
    # refinement is left out of the runs that test something else: 25–40 s each)
    assert main(["reconstruct", str(tiny_site), "--progress", "none", "--max-gps-error-m", "8", "--no-photo-align"]) == 0
    r2 = json.loads((tiny_site / "reports" / "reconstruct.json").read_text())
    assert r2["model"]["source"] == "sfm" and r2["model"]["reused"]
    assert r2["seconds"] - r2["timings_s"].get("photo_s", 0.0) < 30  # no SfM stage ran again
    assert r["model"]["reused"] is False
    # GPS alone (GCPs ignored) is what 8 fixes allow
    assert main(["reconstruct", str(tiny_site), "--progress", "none", "--no-use-gcp", "--no-photo-align"]) == 0
    r3 = json.loads((tiny_site / "reports" / "reconstruct.json").read_text())
    assert r3["gcp"] is None and r3["centre_rmse_m"] < 3.0 and r3["rotation_err_deg"] < 2.5
    # one GCP surveyed 5 m off (north): left out of the fit and named, and the poses stay within issue #21's
    # worst-case targets (≤ 0.3 m, ≤ 0.2°). GCP5 here (0.14 m / 0.06° without it); which one is lost matters:
    # without GCP3 this seed's poses are 0.37 m off (docs/reconstruct.md, the check points)
    rows = (tiny_site / "inputs" / "gcp.csv").read_text().splitlines()
    name, lat, lon, h = rows[5].split(",")
    rows[5] = ",".join([name, f"{float(lat) + 5.0 / 110_950:.10f}", lon, h])
    (tiny_site / "inputs" / "gcp_moved.csv").write_text("\n".join(rows) + "\n")
    assert main(["reconstruct", str(tiny_site), "--progress", "none", "--gcp", "inputs/gcp_moved.csv"]) == 0
    r4 = json.loads((tiny_site / "reports" / "reconstruct.json").read_text())
    assert set(r4["gcp"]["rejected"]) == {name} and "residual" in r4["gcp"]["rejected"][name]
    assert f"GCP {name} not used: residual" in (tiny_site / "reports" / "reconstruct.txt").read_text()
    assert r4["centre_rmse_m"] <= 0.3 and r4["rotation_err_deg"] <= 0.2, (r4["centre_rmse_m"], r4["rotation_err_deg"])
    assert r4["gcp"]["delivered"]["points"][name]["mahalanobis"] > 5  # the delivered poses say so too


def test_an_existing_model_gives_the_same_poses(tiny_site, tmp_path):
    """The cube-rig model in the SfM frame and the equirect model in ENU, read back as existing models (the
    photometric refinement off in all three runs: it starts from the same poses either way)."""
    import numpy as np

    rec = tiny_site / "reconstruction"
    fast = ["--progress", "none", "--no-photo-align"]
    assert main(["reconstruct", str(tiny_site), *fast]) == 0
    before = PoseSet.read(rec / "poses.json").by_image()
    for name in ("sfm", "equirect"):
        shutil.copytree(rec / "colmap" / name, tmp_path / name)
        assert main(["reconstruct", str(tiny_site), *fast, "--existing-model", str(tmp_path / name)]) == 0
        after = PoseSet.read(rec / "poses.json").by_image()
        for image, pose in before.items():
            assert np.allclose(after[image].centre, pose.centre, atol=1e-3), (name, image)
            assert np.allclose(after[image].rotation, pose.rotation, atol=1e-5), (name, image)
        r = json.loads((tiny_site / "reports" / "reconstruct.json").read_text())
        assert r["model"]["source"].startswith("existing model") and r["registered"] == 8
