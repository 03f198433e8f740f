"""The evaluation's by-height table of a 3D grid (``operators.evaluate.heights``)."""

import pytest

from operators.evaluate.heights import band, flip_by_height, height_markdown

LEVELS = (40.0, 60.0)


def _view(z, flip, near=None):
    m = {"method": {"all": {"flip": flip, "psnr_db": 20.0, "ssim": 0.5}, "virtual": {"flip": None, "psnr_db": None, "ssim": None}}}
    if near is not None:
        m["nearest"] = {"all": {"flip": near, "psnr_db": 18.0, "ssim": 0.4}, "virtual": {"flip": None, "psnr_db": None, "ssim": None}}
    return {"position": [0.0, 0.0, z], "metrics": m}


def test_bands_and_rows():
    assert [band(z, LEVELS) for z in (39.8, 45.0, 50.0, 59.0, 60.3, 30.0, 70.0)] == [
        "at level 40 m", "between 40 and 60 m, lower third", "between 40 and 60 m, middle third",
        "between 40 and 60 m, upper third", "at level 60 m", "below 40 m", "above 60 m"]
    rows = flip_by_height([_view(52.0, 0.2, 0.3), _view(48.0, 0.1, 0.25), _view(40.0, 0.05)], LEVELS)
    assert [r["band"] for r in rows] == ["at level 40 m", "between 40 and 60 m, middle third"]
    between = rows[1]
    assert between["views"] == 2 and between["heights_m"] == [48.0, 52.0]
    assert between["method"]["all_flip"] == pytest.approx(0.15) and between["nearest"]["all_flip"] == pytest.approx(0.275)
    assert between["method"]["virtual_flip"] is None and "nearest" not in rows[0]
    md = "\n".join(height_markdown(rows))
    assert "| between 40 and 60 m, middle third | 2 | 0.1500 | – | 20.00 | 0.2750 |" in md
    assert flip_by_height([_view(50.0, 0.2)], (50.0,)) is None and height_markdown(None) == []
