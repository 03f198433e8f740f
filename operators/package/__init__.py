"""Step ``package`` (paper §5, §7.3, §7.5): the compact online dataset from the baked views.

Reads ``mr_views/`` (bake) and ``real_views/`` (resample) — ``mrgrid.views``: one EXR
cube strip per grid point, linear colour + radial float depth — and ``online/mesh.glb``
(simplify); writes the dataset (docs/dataset-format.md, docs/online-dataset.md) into
``online/``::

    online/manifest.json                 encodings, grid, points, checksums, provenance
    online/points/p00004.mr.colour.webp  8-bit sRGB colour per point and variant
    online/points/p00004.depth.webp      16-bit log depth (webp-log16) shared by the variants …
    online/points/p00004.real.depth.webp … or the variant's own where it differs
    online/package.json                  resume state: per point its sources and outputs

Points missing from a source folder (not recorded in ``views.json``, file absent, or
file differing from the recorded digest = corrupt or replaced) stop the step before it
writes anything, naming every one and why; with ``allow_missing`` (``--allow-missing``)
they are left out, listed in ``missing_points`` with the reason in the report, and the
CLI names them on stderr. A view file
that matches its digest but cannot be read stops the step naming the file (the producer
wrote garbage; re-run it). Mip levels are not stored: a viewer generates them at load
(``glGenerateMipmap``, cheap, and sRGB-correct for SRGB8 textures); depth has none
(nearest sampling). A re-run encodes only points whose sources or options changed.

Modules: ``options`` (``PackageOptions``), ``step`` (``run_package``, ``package_status``), ``sources`` (the views read), ``points`` (one point encoded, resume state), ``manifest`` (the manifest and report), ``visibility`` (the viewer's visibility test replayed on the CPU), ``bench`` (``mrgrid bench package``).
"""

from operators.package.options import PackageOptions
from operators.package.step import package_status, run_package

__all__ = ["PackageOptions", "package_status", "run_package"]
