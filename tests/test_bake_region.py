"""The bake renders only the influence region: on a long-shadow scene (a sun lamp 10° high, a
box 6 m tall: a shadow over 30 m long, a ground 4 km wide) nothing outside the rendered rectangles differs from
the real view in a 1024-spp full-frame render by more than that render's own noise, the
region path's view equals the real view there bit for bit, and it is no worse than the
full-frame path at the same samples (Cycles, ``helpers/bake_synth.py``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mrgrid.grid import GridSpec
from mrgrid.views import read_view

pytestmark = pytest.mark.blender

S = 24
GROUND_HALF = 2000.0  # far ground beyond the box's reach
#: One point 40 m up, 25 m south of the box: the ground beyond the box's near field is in view.
HIGH = GridSpec(origin=(0.0, -15.0), spacing=(10.0, 10.0), counts=(1, 1), levels=(40.0,))
SUN_LAMP = 30.0  # a sun lamp (0.53° wide) low in the sky, instead of the synthetic sky's 18° disc
LOW_SUN = np.array([-0.3, 0.95, 0.0])
LOW_SUN[2] = math.tan(math.radians(10)) * np.linalg.norm(LOW_SUN[:2])
LOW_SUN /= np.linalg.norm(LOW_SUN)


def _rgb(project, kind: str = "mr_views"):
    return read_view(project.path(kind, "p00000.exr"))[0].astype(np.float64)


@pytest.fixture(scope="module")
def bakes(tmp_path_factory):
    pytest.importorskip("bpy")
    from helpers.bake_synth import make_project

    from operators.bake.bench_common import bake_copy
    from operators.bake.options import BakeOptions

    work = tmp_path_factory.mktemp("region")
    src = make_project(work / "src", size=S, sun=LOW_SUN, ground_half=GROUND_HALF, sun_lamp=SUN_LAMP, grid=HIGH)
    ref = dict(points="0", full_frame=True, samples=1024, denoise=False)
    out = {"src": src}
    for name, opts in {"ref0": BakeOptions(**ref, seed=0), "ref1": BakeOptions(**ref, seed=1),
                       "full": BakeOptions(points="0", full_frame=True), "region": BakeOptions(points="0")}.items():
        out[name], _, out[name + "_s"] = bake_copy(src, work, name, opts)
    return out


def test_outside_the_rendered_region_a_1024_spp_render_changes_nothing_beyond_its_noise(bakes, record_property):
    from helpers.bake_synth import point_truth

    from mrgrid.conventions import encode_srgb8, equirect_from_cube
    from mrgrid.metrics import flip_map
    from operators.bake.influence import rect_mask

    rec = json.loads(bakes["region"].path("mr_views", "views.json").read_text())["points"]["0"]
    rects = [tuple(r) if r is not None else None for r in rec["rects"]]
    rendered = rect_mask(rects, S)
    outside = ~rendered
    far_ground = outside & np.isfinite(read_view(bakes["src"].path("real_views", "p00000.exr"))[1])
    assert rects[4] is None and far_ground.sum() >= 48  # neither the sky face nor the far ground
    real = _rgb(bakes["src"], "real_views")
    ref0, ref1, region = _rgb(bakes["ref0"]), _rgb(bakes["ref1"]), _rgb(bakes["region"])
    # the region path passes the real view through outside its rectangles
    assert np.array_equal(region[outside], real[outside])
    # the long low-sun shadow lies inside
    shadow = point_truth(HIGH.position(0), S, LOW_SUN, GROUND_HALF).in_box_shadow
    assert shadow.sum() >= 10 and rendered[shadow].all()

    def ratio(where):
        change = np.abs(ref0 - real)[where].mean()
        noise = np.abs(ref0 - ref1)[where].mean() / math.sqrt(2)  # one render's noise
        return change / max(noise, 1e-12), change, noise

    r, change, noise = ratio(outside)
    assert r <= 1.25 or change < 1e-7, (r, change, noise)
    # the check can fail: counted with the shadow texels, the change is far beyond the noise
    r_clipped, _, _ = ratio(outside | shadow)
    assert r_clipped > 3 * max(r, 1.0)
    # and the region path is no worse than the full-frame one at the same samples
    e8 = lambda x: encode_srgb8(np.clip(equirect_from_cube(x, 4 * S, 2 * S, "nearest"), 0, 1))  # noqa: E731
    flip_full = float(flip_map(e8(ref0), e8(_rgb(bakes["full"]))).mean())
    flip_region = float(flip_map(e8(ref0), e8(region)).mean())
    assert flip_region <= flip_full + 2e-3
    line = (f"rendered {rendered.mean():.3f} of the texels; outside: change {change:.2e} vs noise {noise:.2e} "
            f"(ratio {r:.2f}; {r_clipped:.1f} with the shadow left out); FLIP vs 1024 spp: full frame "
            f"{flip_full:.4f}, region {flip_region:.4f}; s/point full {bakes['full_s']:.2f}, region {bakes['region_s']:.2f}")
    print(line)
    record_property("bake_region", line)
