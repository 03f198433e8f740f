"""GPS file parsing and validation, and WGS84 → ENU (pyproj, checked against pycolmap)."""

from __future__ import annotations

import numpy as np
import pytest

from mrgrid.errors import InputError
from operators.reconstruct.gps import enu_from_wgs84, read_gps_csv

HEADER = "image,lat_deg,lon_deg,height_m,time_utc\n"
CAPS = [f"inputs/captures/c{i:03d}.png" for i in range(4)]


def _rows(n: int = 4) -> list[str]:
    return [f"{CAPS[i]},34.69{i},135.80{i},150.{i},2025-04-30T20:50:4{i}Z\n" for i in range(n)]


def _write(tmp_path, text: str):
    p = tmp_path / "gps.csv"
    p.write_text(text, encoding="utf-8")
    return p


def test_reads_the_demo_layout(tmp_path):
    t = read_gps_csv(_write(tmp_path, HEADER + "".join(_rows())), CAPS)
    assert [f.image for f in t.fixes] == CAPS and not t.rejected
    assert t.fixes[2].lat_deg == pytest.approx(34.692) and t.fixes[2].line == 4
    assert t.times[CAPS[0]] == "2025-04-30T20:50:40Z"
    assert t.lla().shape == (4, 3)


def test_bare_file_names_and_no_time_column(tmp_path):
    text = "image,lat_deg,lon_deg,height_m\n" + "".join(f"c{i:03d}.png,34.6,135.8,10\n" for i in range(3))
    t = read_gps_csv(_write(tmp_path, text), CAPS)
    assert [f.image for f in t.fixes] == CAPS[:3] and t.fixes[0].time_utc is None


@pytest.mark.parametrize(("text", "match"), [
    ("image,lat_deg,lon_deg\nx,1,2\n", r"gps.csv: header: missing column\(s\) height_m"),
    (HEADER + "inputs/captures/c000.png,abc,135.8,10,\n", r"gps.csv: lat_deg: line 2: expected a number, got 'abc'"),
    (HEADER + "inputs/captures/c999.png,34.6,135.8,10,\n", r"gps.csv: image: line 2: 'inputs/captures/c999.png' is not among"),
    (HEADER + "".join(_rows(3)) + _rows(1)[0], r"image: line 5: .* is listed again \(first on line 2\)"),
    (HEADER + "inputs/captures/c000.png,34.6,135.8,10,yesterday\n", r"time_utc: line 2: expected an ISO 8601 time"),
    (HEADER, r"gps.csv: no GPS rows after the header"),
])
def test_broken_files_name_the_line_and_field(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_gps_csv(_write(tmp_path, text), CAPS)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="GPS file not found"):
        read_gps_csv(tmp_path / "gps.csv", CAPS)


def test_nan_empty_and_out_of_range_fixes_are_rejected_and_named(tmp_path):
    rows = _rows()
    rows[1] = f"{CAPS[1]},nan,135.8,10,\n"
    rows[2] = f"{CAPS[2]},34.6,,10,\n"
    rows[3] = f"{CAPS[3]},95.0,135.8,10,\n"
    text = HEADER + "".join(rows) + "".join(f"c{i}.png,34.6,135.8,10,\n" for i in range(4, 6))
    caps = CAPS + ["inputs/captures/c4.png", "inputs/captures/c5.png"]
    t = read_gps_csv(_write(tmp_path, text), caps)
    assert set(t.rejected) == {CAPS[1], CAPS[2], CAPS[3]}
    assert "lat_deg is nan" in t.rejected[CAPS[1]] and "lon_deg is empty" in t.rejected[CAPS[2]]
    assert "beyond ±90" in t.rejected[CAPS[3]]
    assert [f.image for f in t.fixes] == [CAPS[0], *caps[4:]]


def test_fewer_than_three_usable_fixes(tmp_path):
    rows = _rows(3)
    rows[2] = f"{CAPS[2]},NaN,135.8,10,\n"
    with pytest.raises(InputError, match=r"2 usable GPS fix\(es\), at least 3 .* rejected: c002.png \(line 4: lat_deg is NaN\)"):
        read_gps_csv(_write(tmp_path, HEADER + "".join(rows)), CAPS)


def test_enu_basics():
    o = (34.69, 135.8, 100.0)
    enu = enu_from_wgs84(np.array([o, (34.69 + 1e-4, 135.8, 100.0), (34.69, 135.8 + 1e-4, 100.0),
                                   (34.69, 135.8, 150.0)]), *o)
    assert np.allclose(enu[0], 0, atol=1e-6)
    assert enu[1][1] == pytest.approx(11.09, abs=0.02) and abs(enu[1][0]) < 1e-6  # 1e-4° north ≈ 11.09 m
    assert enu[2][0] == pytest.approx(9.15, abs=0.02) and abs(enu[2][1]) < 1e-3
    assert np.allclose(enu[3], [0, 0, 50], atol=1e-6)


def test_enu_agrees_with_pycolmap_gpstransform():
    pycolmap = pytest.importorskip("pycolmap")
    rng = np.random.default_rng(0)
    lla = np.column_stack([34.69 + rng.uniform(-0.01, 0.01, 50), 135.8 + rng.uniform(-0.01, 0.01, 50),
                           rng.uniform(0, 500, 50)])
    ours = enu_from_wgs84(lla, 34.69, 135.8, 100.0)
    theirs = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84).ellipsoid_to_enu(lla, 34.69, 135.8, 100.0)
    assert np.abs(ours - theirs).max() < 1e-6
