"""Streaming without GL: log depth, decoding, the LRU cache, bad files, neighbour blends, a 41 × 41 grid."""

from __future__ import annotations

import logging
import resource
import time

import numpy as np
import pytest

from mrgrid.grid import GridSpec
from online_viewer.dataset import ViewerDataset
from online_viewer.decode import decode_log_depth, decode_view, encode_log_depth
from online_viewer.replicate import replicate_dataset
from online_viewer.streaming import ViewCache, ViewKey, neighbourhood
from tests.helpers.synth_dataset import expected_strips, make_dataset

GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,))
FACE = 16


@pytest.fixture(scope="module")
def dataset_path(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("ds") / "ds", GRID, face_size=FACE, missing=(8,))


def test_log_depth_round_trip_is_within_half_a_step():
    near, far = 1.0, 4096.0
    d = np.exp(np.random.default_rng(1).uniform(np.log(near), np.log(far), 100000))
    back = decode_log_depth(encode_log_depth(d, near, far), near, far)
    step = (far / near) ** (1 / 253) - 1
    assert np.max(np.abs(back / d - 1)) <= step / 2 + 1e-6
    codes = encode_log_depth(np.array([0.1, 5000.0, np.inf]), near, far)
    assert codes.tolist() == [0, 254, 255] and np.isinf(decode_log_depth(codes[1:], near, far)).all()


def test_decoded_view_holds_the_srgb_codes_and_the_depth(dataset_path):
    ds = ViewerDataset.open(dataset_path)
    view = decode_view(*ds.point_files(4, "mr"), ds.manifest, (1.0, 4096.0))
    colour, depth = expected_strips(GRID, 4, FACE, "mr")
    from mrgrid.conventions import encode_srgb8

    assert view.shape == (6, FACE, FACE, 4) and view.dtype == np.uint8
    assert np.array_equal(view[..., :3].reshape(6 * FACE, FACE, 3), encode_srgb8(colour))
    d = decode_log_depth(view[..., 3], 1.0, 4096.0).reshape(6 * FACE, FACE)
    finite = np.isfinite(depth) & (depth < 4096)
    assert np.array_equal(np.isfinite(d), finite)
    assert np.max(np.abs(d[finite] / depth[finite] - 1)) < 0.018


def test_decode_processes_get_a_small_view_format_not_the_manifest(tmp_path, dataset_path):
    import pickle

    from online_viewer.decode import ViewFormat
    from online_viewer.options import ViewerOptions

    big = ViewerDataset.open(replicate_dataset(dataset_path, tmp_path / "big", (41, 41)).parent)
    fmt = ViewFormat.of(big.manifest)
    assert len(pickle.dumps(fmt)) < 1000 < 100 * 1000 < len(pickle.dumps(big.manifest))
    files = big.point_files(4, "mr")
    assert np.array_equal(decode_view(*files, fmt, (1.0, 4096.0)), decode_view(*files, big.manifest, (1.0, 4096.0)))
    assert ViewerOptions(decode_threads=3).decode_workers == 3 and ViewerOptions().decode_workers in (1, 2)


def test_blend_drops_missing_corners_and_renormalises(dataset_path):
    ds = ViewerDataset.open(dataset_path)
    mid = np.array([30.0, 30.0, 50.0])  # cell (1, 1): corners 4, 5, 7, 8; 8 is missing
    blend = dict(ds.blend(mid))
    assert set(blend) == {4, 5, 7} and sum(blend.values()) == pytest.approx(1.0)
    assert blend[4] == pytest.approx(1 / 3)
    assert dict(ds.blend(mid, usable=lambda i: i != 5)) == pytest.approx({4: 0.5, 7: 0.5})
    assert ds.blend(np.array([40.0, 40.0, 50.0])) == [(5, 1.0)] or ds.blend(np.array([40.0, 40.0, 50.0]))[0][0] in (5, 7)
    assert ds.blend(np.array([10.0, 10.0, 50.0]))[0][1] == pytest.approx(0.25)


def test_cache_decodes_in_the_background_and_stays_within_its_budget(dataset_path):
    ds = ViewerDataset.open(dataset_path)
    one = 6 * FACE * FACE * 4
    cache = ViewCache(ds, capacity_bytes=3 * one, depth_range=(1.0, 4096.0), threads=2)
    try:
        keys = [ViewKey(i, "mr") for i in range(8)]
        cache.prefetch(keys)
        assert cache.wait_idle(30)
        assert cache.stats.decoded == 8 and cache.stats.misses == 0
        assert cache.stats.bytes <= 3 * one and cache.stats.evicted == 5
        # two decode threads finish in either order, so which 3 stay resident may vary
        resident = [k for k in keys if cache.cached(k) is not None]
        assert len(resident) == 3
        gone = next(k for k in keys if k not in resident)
        assert cache.get(gone) is not None and cache.stats.misses == 1
    finally:
        cache.close()


def test_bad_files_are_warned_once_and_skipped(dataset_path, tmp_path, caplog):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset_path.parent, root)
    bad = root / "points/p0004.mr.colour.png"
    bad.write_bytes(b"not a png".ljust(bad.stat().st_size, b"\0"))  # the manifest's size, not a PNG
    (root / "points/p0005.depth.png").unlink()
    ds = ViewerDataset.open(root)
    cache = ViewCache(ds, 1 << 24, (1.0, 4096.0), threads=1)
    try:
        with caplog.at_level(logging.WARNING, logger="mrgrid.viewer"):
            for _ in range(3):
                assert cache.get(ViewKey(4, "mr")) is None
                assert cache.get(ViewKey(5, "mr")) is None
                assert cache.get(ViewKey(3, "mr")) is not None
        warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
        assert len(warnings) == 2, warnings
        assert "p0004.mr.colour.png" in warnings[0] and "cannot read PNG" in warnings[0]
        assert "p0005.depth.png" in warnings[1] and "file missing" in warnings[1]
        blend = dict(ds.blend(np.array([25.0, 25.0, 50.0]), usable=lambda i: not cache.is_bad(ViewKey(i, "mr"))))
        assert set(blend) == {7} and blend[7] == pytest.approx(1.0)  # 4, 5 bad, 8 missing
    finally:
        cache.close()


def test_checksums_at_view_time_skip_a_file_that_decodes_but_is_not_the_manifests(dataset_path, tmp_path, caplog):
    import json
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset_path.parent, root)
    m = json.loads((root / "manifest.json").read_text())
    point = next(p for p in m["points"] if p["index"] == 4)
    point["variants"]["mr"]["colour"]["sha256"] = "0" * 64  # the file was replaced by another of its size
    (root / "manifest.json").write_text(json.dumps(m))
    ds = ViewerDataset.open(root, validate="none")
    for checksums, readable in ((False, True), (True, False)):
        cache = ViewCache(ds, 1 << 24, (1.0, 4096.0), threads=1, checksums=checksums)
        try:
            with caplog.at_level(logging.WARNING, logger="mrgrid.viewer"):
                assert (cache.get(ViewKey(4, "mr")) is not None) is readable
                assert cache.get(ViewKey(3, "mr")) is not None
        finally:
            cache.close()
    (warning,) = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert "p0004.mr.colour.png" in warning and "SHA-256 differs from the manifest" in warning


def test_neighbourhood_lists_the_cell_first_then_ahead_then_the_ring(dataset_path):
    ds = ViewerDataset.open(dataset_path)
    keys = neighbourhood(ds, np.array([5.0, 5.0, 50.0]), np.array([20.0, 0.0, 0.0]), "mr", lookahead_s=1.0)
    idx = [k.index for k in keys]
    assert idx[:4] == [0, 1, 3, 4] and 2 in idx and 8 not in idx  # 8 is missing
    assert len(idx) == len(set(idx))


def test_a_41x41_grid_opens_without_reading_point_files_and_streams_within_budget(dataset_path, tmp_path):
    big = replicate_dataset(dataset_path, tmp_path / "big", (41, 41))
    t0 = time.perf_counter()
    ds = ViewerDataset.open(big)
    open_s = time.perf_counter() - t0
    small_t0 = time.perf_counter()
    ViewerDataset.open(dataset_path)
    small_s = time.perf_counter() - small_t0
    print(f"open: 41x41 {open_s:.3f} s, 3x3 {small_s:.3f} s (validation of the 41x41 in the background)")
    assert len(ds.manifest.points) == 1681 - 0 and ds.validation is not None
    one = 6 * FACE * FACE * 4
    cache = ViewCache(ds, capacity_bytes=40 * one, depth_range=(1.0, 4096.0), threads=2)
    try:
        lo, hi = ds.grid.bounds()
        for t in np.linspace(0, 1, 60):
            p = lo + (hi - lo) * np.array([t, 0.5 + 0.3 * np.sin(6 * t), 0.0])
            cache.prefetch(neighbourhood(ds, p, (hi - lo) * [1.0, 0, 0], "mr", lookahead_s=0.05))
            for i, _ in ds.blend(p):
                assert cache.get(ViewKey(i, "mr")) is not None
        assert cache.wait_idle(30)
        print(f"decoded {cache.stats.decoded} of 1681 views; peak cache {cache.stats.peak_bytes / one:.0f} views; "
              f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
        assert cache.stats.peak_bytes <= 40 * one
        assert cache.stats.decoded < 400
    finally:
        cache.close()
    ds.opened.set()  # the background validation waits for the first frame
    ds.validation.join(60)
