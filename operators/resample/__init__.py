"""Offline view-dependent texture mapping (paper §4.3, Eq. 5) on the GPU, for ``mrgrid resample``.

Pure numpy (no GL): ``geometry`` (cube-face clip matrices, the Eq. 5 penalty, k-best
camera choice, mesh loading), ``captures`` (which image per pose, validity from the
vehicle mask, resolution), ``synthetic`` (an analytic test site), ``evaluate`` (FLIP and
PSNR against the truth and the nearest-capture baselines). GL (moderngl, imported when
used): ``gl`` (context, shader assembly), ``renderer`` (the passes), ``session`` (a
project's captures and mesh on the GPU, per-point statistics). ``bench`` is
``mrgrid bench resample``. See ``docs/resample.md``.
"""
