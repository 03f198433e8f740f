"""Differential rendering on the demo site: the palace baked into the real view at a grid point.

The site is the ``tiny`` preset with 3 small captures and no figures (the bake reads the
survey mesh, the palace and, here, the truth scene only). The real view at the centre
grid point comes from the truth scene without the palace (``render_reference`` "real",
what resample approximates); the truth MR view (``render_reference`` "mr": the palace
standing in the true scene) and the palace alone ("virtual") give the checks.
"""

from __future__ import annotations

import numpy as np
import pytest

from mrgrid.conventions import encode_srgb8
from mrgrid.progress import Progress
from mrgrid.views import read_view

pytestmark = pytest.mark.blender

S = 16
POINT = 4  # the centre of the 3 × 3 grid, above the palace compound


@pytest.fixture(scope="module")
def demo(tmp_path_factory, request):
    pytest.importorskip("bpy")
    import operators.demo_site.run as demo_run
    from operators.demo_site import preset, run_demo_site

    mp = pytest.MonkeyPatch()
    request.addfinalizer(mp.undo)
    mp.setattr(demo_run, "_write_figures", lambda project, plan: [])  # 1 min of top-view render, not needed here
    root = tmp_path_factory.mktemp("bake_demo") / "site"
    run_demo_site(root, preset("tiny", n_captures=3, width=64, height=32, samples=1, texture_px=256))
    from mrgrid.project import Project
    from operators.bake.bench_common import reference_real_views
    from operators.bake.blender.render import run_bake_headless
    from operators.bake.options import BakeOptions
    from operators.demo_site.blender.reference import render_reference

    project = Project(root)
    reference_real_views(project, S, samples=32, points=[POINT])
    # The artist's light (paper §4.4): a cube view cannot carry the sun (0.5°, 2e5 × the sky, lost at
    # 16² and beyond half-float range), so the IBL alone is far too dark; add the sun the truth had.
    import bpy

    from operators.bake.bench_common import artist_blend

    artist_blend(project)
    pos = project.load().grid.position(POINT)
    truth_mr = render_reference(root, pos, what="mr", layout="cube", size=S, samples=32)
    virtual = render_reference(root, pos, what="virtual", layout="cube", size=S, samples=4, denoise=False)
    res = run_bake_headless(project, BakeOptions(points=str(POINT), samples=16), Progress.silent())
    print(f"demo-site bake of point {POINT}: {res.report['seconds_per_point']:.2f} s ({S}² faces, 16 spp); "
          f"sun lamp {bpy.data.lights['mrgrid_sun'].energy:.1f} W/m²")
    return project, truth_mr, virtual


def test_palace_differential_rendering_on_the_demo_site(demo, record_property):
    from operators.bake.composite import dilate

    project, (truth_rgb, _), (_, virt_d) = demo
    mr, mr_d, ex = read_view(project.path("mr_views", f"p{POINT:05d}.exr"))
    real, real_d, _ = read_view(project.path("real_views", f"p{POINT:05d}.exr"))
    alpha = ex["A"]
    factor = np.stack([ex[f"shadow.{c}"] for c in "RGB"], axis=-1)
    e8 = lambda x: encode_srgb8(np.clip(x, 0, 1)).astype(int)  # noqa: E731
    # where the palace shadows real ground: darker by the factor, and the truth agrees it is darker
    shadow = (alpha == 0) & np.isfinite(real_d) & (factor.mean(-1) < 0.8)
    assert shadow.sum() >= 5
    added = mr[shadow] - real[shadow] * factor[shadow]
    assert added.min() > -2e-3 * real[shadow].max() and np.median(added / real[shadow]) < 0.05
    assert np.all(mr[shadow].sum(-1) < real[shadow].sum(-1))
    truth_ratio = float(np.median(truth_rgb[shadow].sum(-1) / real[shadow].sum(-1)))
    assert truth_ratio < 0.9
    # far from any virtual influence: unchanged after 8-bit encoding
    influence = (alpha > 0) | np.any(factor != 1, axis=-1) | np.isfinite(virt_d)
    far = ~dilate(influence, 2)
    diff = np.abs(e8(mr) - e8(real)).max(-1)
    assert far.mean() > 0.3 and diff[far].max() <= 1
    # the palace is hidden where real geometry stands in front of it, shown where it is nearer
    behind = np.isfinite(virt_d) & (virt_d > real_d * 1.05 + 1.0)
    front = np.isfinite(virt_d) & (virt_d < real_d * 0.95 - 1.0)
    assert front.sum() >= 5 and np.median(alpha[front]) > 0.75 and np.mean(alpha[front] > 0) > 0.95  # thin parts at 16²
    assert np.median(alpha[behind]) < 0.1 if behind.sum() >= 3 else True
    # depth = min(real, virtual)
    solid = front & (alpha > 0.95)
    np.testing.assert_allclose(mr_d[solid], virt_d[solid], rtol=0.02)
    assert np.array_equal(mr_d[alpha < 0.5], real_d[alpha < 0.5]) and np.all(mr_d <= real_d)
    # the MR view is nearer the truth than the real view is, where the palace changes anything
    err_mr = np.abs(e8(mr) - e8(truth_rgb))[front].mean()
    err_real = np.abs(e8(real) - e8(truth_rgb))[front].mean()
    region = dilate(influence, 1)
    err_mr_all = np.abs(e8(mr) - e8(truth_rgb))[region].mean()
    err_real_all = np.abs(e8(real) - e8(truth_rgb))[region].mean()
    print(f"8-bit error vs truth: palace texels MR {err_mr:.1f} real {err_real:.1f}; "
          f"influence region MR {err_mr_all:.1f} real {err_real_all:.1f}")
    assert err_mr < 0.6 * err_real and err_mr_all < err_real_all
    line = (f"point {POINT}: {shadow.sum()} shadowed ground texels (median factor "
            f"{np.median(factor[shadow]):.2f}, truth/real {truth_ratio:.2f}); {far.sum()} far texels, max |Δ8| "
            f"{diff[far].max()}; palace in front {front.sum()} (median α {np.median(alpha[front]):.2f}), behind real "
            f"{behind.sum()} (median α {np.median(alpha[behind]) if behind.any() else float('nan'):.2f}); 8-bit error "
            f"vs truth MR on the palace: MR {err_mr:.1f}, real view {err_real:.1f}; over its whole influence: "
            f"MR {err_mr_all:.1f}, real {err_real_all:.1f}")
    print(line)
    record_property("demo_differential_rendering", line)
