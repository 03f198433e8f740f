"""Step ``reconstruct`` (paper §4.1): camera poses of the 360° captures in the metric site frame.

Reads ``inputs/captures/*``, ``inputs/mask.png``, ``inputs/gps.csv``, the site origin of
``project.json``, when there are some, ground control points (``inputs/gcp.csv`` +
``inputs/gcp_observations.csv``) and, when there is one, the dense mesh ``inputs/real_mesh.*``
(or ``mesh``); or an existing COLMAP model (``existing_model``) instead of running SfM.
Writes into ``reconstruction/``::

    poses.json            world_from_pano (rotation, centre) of every capture, ENU (mrgrid.poses)
    cameras.json          the virtual views: intrinsics, cam_from_pano in our pano frame
    points.ply            sparse points, ENU metres, with colours
    real_mesh.ply         the validated mesh in the site frame (when a mesh was given)
    colmap/rig/           the COLMAP model of the virtual views, ENU
    colmap/equirect/      one EQUIRECTANGULAR image per capture, ENU (for MVS tools and viewers)
    colmap/sfm/           the mapper's model in its own frame (resume, and the "reconstruction frame")
    work/                 rendered views, masks, database.db (scratch; safe to delete)
    state.json            fingerprints: a re-run with the same inputs redoes nothing

and ``reports/reconstruct.json`` + ``reports/reconstruct.txt``. A re-run whose SfM inputs
and options are unchanged reuses ``colmap/sfm`` and only redoes the alignment and mesh.
See ``docs/reconstruct.md``.

Modules: ``options`` (``ReconstructOptions``), ``step`` (``run_reconstruct``, ``reconstruct_status``), ``inputs`` (read and check every input before any work), ``model`` (the SfM ``Model`` and its ``Aligned`` frame), and the stages:

- ``gps``: read and validate ``inputs/gps.csv``; WGS84 → site ENU with pyproj.
- ``align``: robust similarity (Sim3) from the SfM frame to ENU, RANSAC with a metric threshold.
- ``frames``: pycolmap's panorama frame ↔ ours, pose conversion, rotation errors (pure numpy).
- ``rig``: the 6-face cube rig of virtual pinhole views, rendered with the vehicle masked (pycolmap).
- ``colmap``: feature extraction, matching, mapping, model reading (pycolmap).
- ``mesh``: import and validate the dense real mesh, bring it into the site frame.

Everything that needs pycolmap imports it inside the function that uses it, so this
package imports (and its pure parts run and are tested) without pycolmap.
"""

from operators.reconstruct.options import ReconstructOptions
from operators.reconstruct.step import reconstruct_status, run_reconstruct

__all__ = ["ReconstructOptions", "reconstruct_status", "run_reconstruct"]
