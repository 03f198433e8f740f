"""Step ``resample`` (paper §4.3, Eq. 5; docs/conventions.md §3.3): the real world's cube map at every grid point.

Reads ``reconstruction/poses.json``, the captures (``sky/captures/*.exr`` from
complete-sky, or ``inputs/captures/*`` — ``ResampleOptions.source``), ``inputs/mask.png``
and the dense mesh ``inputs/real_mesh.{ply,obj,glb,gltf}``; writes ``real_views/``
through ``mrgrid.views``: ``p<index>.exr`` per grid point (linear RGB, radial depth Z
with +inf for sky, and ``cameras`` = how many captures each texel blends, 0 where no
capture saw the surface) and ``views.json``. The GPU work is ``session`` and ``renderer``
(view-dependent texture mapping with per-pixel visibility, on llvmpipe or any GPU).

Resumable: a point is done when its file matches ``views.json`` and was made from the
same inputs and options (``fingerprint``); a re-run renders only the others. Each
point's seconds, cameras, sky share and warnings (inside geometry, mesh not covering
the view) go into ``views.json`` and ``reports/resample.json``.

Modules: ``options`` (``ResampleOptions``), ``step`` (``run_resample``, ``resample_status``). Pure numpy (no GL): ``geometry`` (cube-face clip matrices, the Eq. 5 penalty, k-best
camera choice, mesh loading), ``captures`` (which image per pose, validity from the
vehicle mask, resolution), ``synthetic`` (an analytic test site), ``accuracy`` (FLIP and
PSNR against the truth and the nearest-capture baselines). GL (moderngl, imported when
used): ``gl`` (context, shader assembly), ``renderer`` (the passes), ``session`` (a
project's captures and mesh on the GPU, per-point statistics). ``bench`` is
``mrgrid bench resample``. See ``docs/resample.md``.
"""

from operators.resample.options import ResampleOptions
from operators.resample.step import resample_status, run_resample

__all__ = ["ResampleOptions", "resample_status", "run_resample"]
