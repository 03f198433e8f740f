"""Per-capture exposure (``inputs/exposure.csv``): 8-bit captures exposed so that the sky does not clip
are brought back to radiance by every reader (complete-sky, the sun estimate, raw resampling);
the demo site's auto exposure; bad files are errors naming file, line and column."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from mrgrid.conventions import decode_srgb8
from mrgrid.errors import InputError
from mrgrid.images import read_exposures


def test_read_exposures_and_its_errors(tmp_path):
    f = tmp_path / "exposure.csv"
    assert read_exposures(f) == {}
    f.write_text("image,exposure_stops\ninputs/captures/c000.png,-2\ninputs/captures/c001.png,0.5\n")
    assert read_exposures(f) == {"inputs/captures/c000.png": -2.0, "inputs/captures/c001.png": 0.5}
    f.write_text("image,exposure_stops\ninputs/captures/c000.png,bright\n")
    with pytest.raises(InputError, match=r"exposure.csv: exposure_stops: line 2: expected a number of stops"):
        read_exposures(f)
    f.write_text("image,exposure_stops\ninputs/captures/c000.png,nan\n")
    with pytest.raises(InputError, match="line 2"):
        read_exposures(f)
    f.write_text("image,ev\nx,1\n")
    with pytest.raises(InputError, match="expected the columns image,exposure_stops"):
        read_exposures(f)


def test_capture_readers_divide_by_the_exposure(tmp_path):
    from operators.complete_sky.inputs import read_capture
    from operators.resample.captures import CaptureRef, CaptureSet, CaptureSource, load_capture

    codes = np.full((8, 16, 3), 120, np.uint8)
    png = tmp_path / "c.png"
    Image.fromarray(codes).save(png)
    lin = decode_srgb8(codes)
    rgb, sat = read_capture(png, 250, stops=-2.0)
    np.testing.assert_allclose(rgb, 4 * lin, rtol=1e-6)
    assert not sat.any()
    ref = CaptureRef("c.png", png, np.eye(3), np.zeros(3), stops=-2.0)
    caps = CaptureSet([ref], CaptureSource.RAW, (16, 8), None, [], [png])
    np.testing.assert_allclose(load_capture(ref, caps, 16)[..., :3], 4 * lin, rtol=2e-3)


@pytest.mark.blender
def test_auto_exposure_keeps_the_sky_from_clipping():
    pytest.importorskip("bpy")
    from operators.demo_site.blender.capture import auto_stops, finish_capture

    h, w = 32, 64
    lin = np.full((h, w, 3), 0.2, np.float32)
    lin[: h // 2] = 3.0  # a sky three times white
    lin[h // 4, 5] = 1e4  # the sun's disc (below the vehicle's mask) may clip
    stops = auto_stops(lin)
    assert stops == -2.0  # 3 × 2^-2 = 0.75 ≤ 0.95; one stop less would clip
    assert auto_stops(np.full((h, w, 3), 0.5, np.float32)) == 0.0  # never brightens
    png = finish_capture(lin, 60.0, stops)
    sky = png[h // 4 - 2: h // 2].copy()
    assert sky[2, 5].min() == 255
    sky[2, 5] = 0
    assert sky.max() < 255  # the rest of the sky is not clipped
