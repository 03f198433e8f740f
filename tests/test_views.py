"""Offline grid-point view files and the views.json index (done = file matches digest)."""

import numpy as np
import pytest

from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.views import ViewIndex, read_view, write_view


def _cube(s=8, seed=0):
    rng = np.random.default_rng(seed)
    rgb = rng.uniform(0, 4, (6, s, s, 3)).astype(np.float32)
    depth = rng.uniform(1, 500, (6, s, s)).astype(np.float32)
    depth[4] = np.inf  # the sky face
    return rgb, depth


def test_view_roundtrip_keeps_depth_exact_and_inf(tmp_path):
    rgb, depth = _cube()
    alpha = np.linspace(0, 1, 6 * 64).reshape(6, 8, 8)
    write_view(tmp_path / "p00000.exr", rgb, depth, extra={"A": alpha})
    r, d, extra = read_view(tmp_path / "p00000.exr")
    np.testing.assert_allclose(r, rgb, rtol=1e-3)  # half float
    np.testing.assert_array_equal(d, depth)  # float32: exact, +inf kept
    np.testing.assert_allclose(extra["A"], alpha, atol=1e-3)


def test_index_done_only_when_digest_matches(tmp_path):
    grid = GridSpec((0, 0), (10, 10), (2, 2), (50,))
    idx = ViewIndex.open(tmp_path, "real", grid, 8)
    assert idx.missing() == [0, 1, 2, 3]
    rgb, depth = _cube()
    write_view(idx.path(1), rgb, depth)
    assert not idx.is_done(1)  # written but not recorded
    idx.record(1, seconds=1.5)
    again = ViewIndex.open(tmp_path, "real", grid, 8)
    assert again.missing() == [0, 2, 3] and again.points[1]["seconds"] == 1.5
    data = bytearray(idx.path(1).read_bytes())
    data[-10] ^= 0xFF  # corrupt one byte, same size
    idx.path(1).write_bytes(bytes(data))
    assert again.missing() == [0, 1, 2, 3]
    with pytest.raises(InputError, match="another grid"):
        ViewIndex.open(tmp_path, "real", GridSpec((0, 0), (10, 10), (3, 3), (50,)), 8)


def test_read_view_names_bad_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_view(tmp_path / "p00007.exr")
    (tmp_path / "bad.exr").write_bytes(b"not an exr")
    with pytest.raises(InputError, match="bad.exr"):
        read_view(tmp_path / "bad.exr")
