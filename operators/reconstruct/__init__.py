"""Real-world virtualization (paper §4.1): the parts of ``mrgrid reconstruct``.

- ``gps``: read and validate ``inputs/gps.csv``; WGS84 → site ENU with pyproj.
- ``align``: robust similarity (Sim3) from the SfM frame to ENU, RANSAC with a metric threshold.
- ``frames``: pycolmap's panorama frame ↔ ours, pose conversion, rotation errors (pure numpy).
- ``rig``: the 6-face cube rig of virtual pinhole views, rendered with the vehicle masked (pycolmap).
- ``colmap``: feature extraction, matching, mapping, model reading (pycolmap).
- ``mesh``: import and validate the dense real mesh, bring it into the site frame.

Everything that needs pycolmap imports it inside the function that uses it, so this
package imports (and its pure parts run and are tested) without pycolmap.
"""
