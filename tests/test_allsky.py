"""All Sky Model and CIE sky against docs/conventions.md §3.2's reference values; solar position; EXR helper."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid.errors import InputError
from mrgrid.exr import exr_size, read_exr, read_exr_rgb, write_exr
from mrgrid.solar import parse_time, solar_position
from operators.complete_sky.allsky import (
    CIE_TYPES,
    allsky_coefficients,
    allsky_relative_luminance,
    cie_relative_luminance,
    dir_from_zenith_azimuth,
    relative_luminance,
    sky_index_grid,
)

#: docs/conventions.md §3.2: a, b, c, d, e at Si = 0, 1, 2 (three significant decimals).
REFERENCE = {
    0.0: (2.873, -0.905, 0.0, -0.263, 0.002),
    1.0: (-0.221, -0.666, 4.736, -2.253, 0.097),
    2.0: (-1.007, -0.354, 10.02, -3.014, 0.451),
}


@pytest.mark.parametrize("si", sorted(REFERENCE))
def test_coefficients_match_the_reference_values(si):
    got = allsky_coefficients(si)
    for name, value, want in zip("abcde", (got.a, got.b, got.c, got.d, got.e), REFERENCE[si], strict=True):
        assert value == pytest.approx(want, abs=5.1e-4 if abs(want) < 10 else 5e-3), name


@pytest.mark.parametrize("cie_type, want", [(1, 0.8325846), (12, 0.4544524)])
def test_cie_reference_geometry(cie_type, want):
    # Element at Z = 45°, azimuth 180°; sun at Zs = 30°, azimuth 0 (colour-science doctests).
    got = cie_relative_luminance(math.radians(45), math.pi, math.radians(30), 0.0, cie_type)
    assert float(got) == pytest.approx(want, abs=1e-7)


def test_si_2_is_close_to_cie_type_12():
    zen, az = np.meshgrid(np.radians(np.arange(0, 89, 3)), np.radians(np.arange(0, 360, 10)))
    dirs = dir_from_zenith_azimuth(zen, az)
    sun = dir_from_zenith_azimuth(math.radians(40), math.radians(120))
    a = allsky_relative_luminance(dirs, sun, 2.0)
    b = relative_luminance(dirs, sun, CIE_TYPES[12])
    assert np.max(np.abs(a - b) / b) < 0.08


def test_search_grid_is_the_papers():
    grid = sky_index_grid(0.1)
    assert len(grid) == 21 and grid[0] == 0.0 and grid[-1] == 2.0 and 1.3 in grid


def test_out_of_range_sky_index_is_refused():
    with pytest.raises(ValueError, match="sky index"):
        allsky_coefficients(2.1)
    with pytest.raises(ValueError, match="CIE types"):
        cie_relative_luminance(0.1, 0.0, 0.5, 0.0, 99)



@settings(max_examples=60, deadline=None)
@given(si=st.floats(0.0, 2.0), sun_zenith=st.floats(0.0, 1.5), sun_az=st.floats(0, 2 * math.pi),
       zen=st.floats(0.0, 1.57), az=st.floats(0, 2 * math.pi), turn=st.floats(0, 2 * math.pi))
def test_unit_at_zenith_finite_and_invariant_under_turns(si, sun_zenith, sun_az, zen, az, turn):
    sun = dir_from_zenith_azimuth(sun_zenith, sun_az)
    assert float(allsky_relative_luminance(np.array([0.0, 0.0, 1.0]), sun, si)) == pytest.approx(1.0)
    d = dir_from_zenith_azimuth(zen, az)
    value = float(allsky_relative_luminance(d, sun, si))
    assert math.isfinite(value) and value > 0
    # Only the angle between element and sun (and the elevations) matter: turning both about +Z keeps L.
    turned = float(allsky_relative_luminance(dir_from_zenith_azimuth(zen, az + turn),
                                             dir_from_zenith_azimuth(sun_zenith, sun_az + turn), si))
    assert turned == pytest.approx(value, rel=1e-9)


def test_below_the_horizon_stays_finite():
    sun = dir_from_zenith_azimuth(0.5, 0.0)
    below = dir_from_zenith_azimuth(np.radians([90, 100, 180]), 0.0)
    assert np.all(np.isfinite(allsky_relative_luminance(below, sun, 1.0)))


def test_solar_position_at_the_tropic_at_solstice_noon_is_overhead():
    # June solstice 2024, 20:51 UTC; solar noon at longitude 0 is ≈ 12:02 UTC.
    sp = solar_position(parse_time("2024-06-20T12:02:00Z"), 23.44, 0.0)
    assert math.degrees(sp.elevation) > 89.0
    assert sp.direction[2] == pytest.approx(math.sin(sp.elevation))


def test_solar_direction_is_enu():
    # Morning in Nara: the sun is in the east (x > 0), azimuth between 60° and 120° in May.
    sp = solar_position(parse_time("2026-05-01T22:30:00Z"), 34.69, 135.80)
    assert sp.direction[0] > 0.8 and 60 < math.degrees(sp.azimuth) < 120
    assert np.linalg.norm(sp.direction) == pytest.approx(1.0)


def test_time_without_zone_is_refused():
    with pytest.raises(ValueError, match="no time zone"):
        parse_time("2026-05-01T02:30:00")
    assert parse_time("2026-05-01T11:30:00+09:00") == parse_time("2026-05-01T02:30:00Z")


def test_exr_roundtrip_and_errors(tmp_path):
    rgb = (np.random.default_rng(0).random((4, 6, 3)) * 100).astype(np.float32)
    write_exr(tmp_path / "f.exr", rgb, half=False, header={"note": "x"})
    assert np.array_equal(read_exr_rgb(tmp_path / "f.exr"), rgb) and exr_size(tmp_path / "f.exr") == (6, 4)
    write_exr(tmp_path / "h.exr", {"Y": rgb[..., 0], "count": rgb[..., 1]})
    chans = read_exr(tmp_path / "h.exr")
    assert sorted(chans) == ["Y", "count"]
    assert np.allclose(chans["Y"], rgb[..., 0], rtol=1e-3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.exr", "h.exr"]  # no temporary left
    (tmp_path / "bad.exr").write_bytes(b"v/1\x01" + b"junk" * 20)
    with pytest.raises(InputError, match="bad.exr: not a readable OpenEXR"):
        read_exr(tmp_path / "bad.exr")
    with pytest.raises(InputError, match="missing channel"):
        read_exr_rgb(tmp_path / "h.exr")
    with pytest.raises(ValueError, match="expected"):
        write_exr(tmp_path / "x.exr", np.zeros((2, 2, 5)))
