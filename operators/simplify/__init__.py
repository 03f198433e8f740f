"""Step ``simplify`` (paper §5, §6.1): one combined real + virtual mesh for the online viewer.

Reads ``inputs/real_mesh.ply|obj|glb`` and ``inputs/virtual/*.glb|gltf|obj|ply`` (site ENU,
``mrgrid.meshes``), merges them into one mesh, decimates it with quadric error
metrics (Garland & Heckbert 1997, as the paper; fast-simplification = Fast Quadric Mesh
Simplification) to ``target_ratio`` of the triangles (the paper's 1.4 %; at least ``min_triangles``) or to
``target_triangles``, and writes::

    online/mesh.glb        the simplified mesh, binary glTF with glTF's Y-up axes
    online/simplify.json   triangle counts, geometric error, sanity checks, fingerprint

``reports/simplify.json`` repeats it. The geometric error is measured on surface
samples both ways (original → simplified and back, ``mrgrid.meshes.closest_points``): mean and
Hausdorff (the largest sampled distance) in metres. Sanity: the decimator refuses
collapses that flip a face; we also count simplified faces whose normal opposes the
original surface at the nearest point (``flipped_share``), and the number of open
(border) edges may not grow, so no hole is opened (``preserve_border`` pins them all). A re-run with the same
inputs and options does nothing.

Modules: ``options`` (``SimplifyOptions``), ``step`` (``run_simplify``, ``simplify_status``, inputs, state), ``decimate`` (the decimation and its error).
"""

from operators.simplify.options import SimplifyOptions
from operators.simplify.step import run_simplify, simplify_status

__all__ = ["SimplifyOptions", "run_simplify", "simplify_status"]
