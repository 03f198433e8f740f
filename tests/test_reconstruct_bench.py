"""``mrgrid bench reconstruct`` (operators/reconstruct/bench.py): its summary against #21's targets, and one
seed end to end on the session's tiny site (its SfM model reused: the later runs are alignments only)."""

from __future__ import annotations

import shutil

import pytest

from operators.reconstruct.bench import TARGETS, _seeds, _summary, run_bench


def test_summary_is_the_median_and_worst_against_the_targets():
    rows = [{"centre_rmse_m": c, "rotation_deg": a, "registered": 8, "total": 8}
            for c, a in ((0.1, 0.05), (0.2, 0.15), (0.14, 0.08))]
    s = _summary(rows)
    assert s["centre_rmse_median_m"] == pytest.approx(0.14) and s["centre_rmse_worst_m"] == pytest.approx(0.2)
    assert s["rotation_median_deg"] == pytest.approx(0.08) and s["rotation_worst_deg"] == pytest.approx(0.15)
    assert s["meets"] == {k: True for k in TARGETS} and s["all_registered"]
    assert not _summary([{**rows[0], "registered": 7}])["all_registered"]
    assert _seeds("0-2,5") == [0, 1, 2, 5]


@pytest.mark.blender
def test_one_seed_on_the_tiny_site_gps_only_and_with_gcps(tiny_run_project, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    shutil.move(tiny_run_project, work / "seed00")  # the session's tiny site is seed 0: reused, not made again
    result = run_bench([0], "tiny", work)
    runs = {k: v["per_seed"][0] for k, v in result["runs"].items()}
    assert list(runs) == ["gps_only", "gcp", "gcp_no_photo", "gcp_photo_unanchored", "gcp_photo_heights", "gcp_refined",
                          "gcp_no_mesh", "gcp_no_mesh_refined"]
    assert runs["gps_only"]["gcp_used"] == 0 and all(runs[k]["gcp_used"] >= 3 for k in list(runs)[1:])
    assert runs["gcp"]["clicks_refined"] == runs["gcp_no_mesh"]["clicks_refined"] == runs["gcp_no_photo"]["clicks_refined"] == 0
    # the photometric refinement turns the captures closer to the truth (0.155° → 0.10° on this seed)
    assert runs["gcp"]["rotation_deg"] < 0.85 * runs["gcp_no_photo"]["rotation_deg"]
    # fitting the whole centres on the captures' texture places them closer (0.187 → 0.145 m on the bench's seed 0)
    assert runs["gcp"]["centre_rmse_m"] < 0.85 * runs["gcp_photo_heights"]["centre_rmse_m"]
    # the GCP rays and the second pass on the centres are for larger captures (small: 0.164 → 0.098 m); on tiny
    # they change little (0.145 → 0.138 m on this seed, the ten seeds' median 0.135 → 0.136 m)
    assert runs["gcp"]["centre_rmse_m"] < 1.1 * runs["gcp_photo_unanchored"]["centre_rmse_m"]
    assert runs["gcp"]["centre_rmse_m"] != runs["gcp_photo_unanchored"]["centre_rmse_m"]
    assert runs["gcp_refined"]["clicks_refined"] >= 30 and runs["gcp_no_mesh_refined"]["clicks_refined"] >= 30
    # the refined clicks triangulate closer to the survey, and the GCPs alone then give a better frame
    assert runs["gcp_no_mesh_refined"]["gcp_rmse_m"] < runs["gcp_no_mesh"]["gcp_rmse_m"]
    assert runs["gcp_no_mesh_refined"]["centre_rmse_m"] < runs["gcp_no_mesh"]["centre_rmse_m"]
    for r in runs.values():
        assert r["registered"] == r["total"] and 0 < r["centre_rmse_m"] < 5 and 0 < r["rotation_deg"] < 2
    print("bench reconstruct, seed 0:", runs)
