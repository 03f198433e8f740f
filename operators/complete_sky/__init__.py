"""Step ``complete-sky`` (paper §4.2, docs/conventions.md §3.1–3.2): fill the vehicle-occluded sky of every capture.

Reads ``inputs/captures/*``, ``inputs/mask.png``, ``reconstruction/poses.json`` and the
site and capture time of ``project.json``; writes into ``sky/``::

    sky/unified.exr        Eq. 1 sky image (float32): R, G, B (0 where undefined), A (1 = defined), count
    sky/completed.exr      completed sky image (float32): R, G, B, model (share of the model fill)
    sky/unified.png, sky/completed.png   tone-mapped previews (divided by the 99th percentile luminance)
    sky/captures/<stem>.exr  each capture, linear HDR, with the completed sky pasted into its mask
    sky/completion.json    fit and fingerprint, so that a re-run resumes (the report repeats it)

and ``reports/complete-sky.json`` (via ``mrgrid.steps.run_step``). Sky images follow
``mrgrid.conventions.skyimg``; captured colour is linearised sRGB (relative units, not
cd/m²). A re-run with the same inputs and options redoes nothing; one interrupted while
pasting redoes only the captures not yet written.

Modules: ``options`` (``CompleteSkyOptions``), ``step`` (``run_complete_sky``, ``complete_sky_status``), ``inputs`` (captures, mask, poses, sun), ``complete`` (Eq. 1 unified sky and its completion), ``allsky`` (the All Sky Model and CIE sky), ``paste`` (the completed sky back into each capture), ``outputs`` (what is written), ``bench`` (``mrgrid bench sky``).
"""

from operators.complete_sky.options import CompleteSkyOptions
from operators.complete_sky.step import complete_sky_status, run_complete_sky

__all__ = ["CompleteSkyOptions", "complete_sky_status", "run_complete_sky"]
