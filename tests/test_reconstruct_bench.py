"""``mrgrid bench reconstruct`` (operators/reconstruct/bench.py): its summary against #21's targets, and one
seed end to end on the session's tiny site (its SfM model reused: the later runs are alignments only)."""

from __future__ import annotations

import shutil

import pytest

from mrgrid.errors import InputError
from operators.reconstruct.bench import RUNS, TARGETS, _runs, _seeds, _summary, run_bench


def test_summary_is_the_median_and_worst_against_the_targets():
    rows = [{"centre_rmse_m": c, "rotation_deg": a, "registered": 8, "total": 8}
            for c, a in ((0.1, 0.05), (0.2, 0.15), (0.14, 0.08))]
    s = _summary(rows)
    assert s["centre_rmse_median_m"] == pytest.approx(0.14) and s["centre_rmse_worst_m"] == pytest.approx(0.2)
    assert s["rotation_median_deg"] == pytest.approx(0.08) and s["rotation_worst_deg"] == pytest.approx(0.15)
    assert s["meets"] == {k: True for k in TARGETS} and s["all_registered"]
    assert not _summary([{**rows[0], "registered": 7}])["all_registered"]
    assert _seeds("0-2,5") == [0, 1, 2, 5]
    assert _runs(None) == list(RUNS) and _runs("gcp_no_photo,gcp") == ["gcp", "gcp_no_photo"]
    with pytest.raises(InputError, match="gcp_nope"):
        _runs("gcp,gcp_nope")


#: The runs the suite makes (each photometric run is 25–60 s on 2 cores); the bench makes all eight. Left out
#: here, each covered by its own tests: GPS only (test_reconstruct_demo.py), the previous defaults (GCP rays and
#: the second pass off, the centres not fitted whole: test_reconstruct_photo.py), and the refined clicks'
#: comparison without the mesh (the same clicks, compared here with the mesh).
SUITE_RUNS = ["gcp", "gcp_no_photo", "gcp_refined", "gcp_no_mesh_refined"]


@pytest.mark.blender
def test_one_seed_on_the_tiny_site_with_and_without_each_refinement(tiny_run_project, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    shutil.move(tiny_run_project, work / "seed00")  # the session's tiny site is seed 0: reused, not made again
    result = run_bench([0], "tiny", work, runs=SUITE_RUNS)
    runs = {k: v["per_seed"][0] for k, v in result["runs"].items()}
    assert list(runs) == SUITE_RUNS
    assert all(r["gcp_used"] >= 3 for r in runs.values())
    assert runs["gcp"]["clicks_refined"] == runs["gcp_no_photo"]["clicks_refined"] == 0
    # the photometric refinement turns the captures closer to the truth (0.155° → 0.10° on this seed)
    assert runs["gcp"]["rotation_deg"] < 0.85 * runs["gcp_no_photo"]["rotation_deg"]
    assert runs["gcp_refined"]["clicks_refined"] >= 30 and runs["gcp_no_mesh_refined"]["clicks_refined"] >= 30
    # the refined clicks triangulate closer to the survey (0.40 → 0.21 m on this seed), and the poses follow
    # (0.138 → 0.077 m; over the ten seeds the median is 0.145 against 0.136 m: not the default)
    assert runs["gcp_refined"]["gcp_rmse_m"] < 0.8 * runs["gcp"]["gcp_rmse_m"]
    assert runs["gcp_refined"]["centre_rmse_m"] < runs["gcp"]["centre_rmse_m"]
    # the GCPs alone decide the frame (mesh alignment off): still within issue #21's worst-case targets
    assert runs["gcp_no_mesh_refined"]["centre_rmse_m"] < 0.3
    for r in runs.values():
        assert r["registered"] == r["total"] and 0 < r["centre_rmse_m"] < 5 and 0 < r["rotation_deg"] < 2
    print("bench reconstruct, seed 0:", runs)
