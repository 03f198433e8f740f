"""The standalone online viewer (paper §5, §6.2, §8): moderngl view blending on a proxy mesh.

Runs without bpy and pycolmap (``pip install -e ".[viewer]"``). Modules:

- ``dataset``: open a dataset (manifest only; no point file is read), neighbour blend, mesh.
- ``streaming``: background decoding of point files into an LRU cache; bad files warned once.
- ``slots``: GPU residency (one texture array bound once; views in slots).
- ``renderer``: depth pass + one full-screen blend pass with per-pixel visibility; "simple" shading.
- ``camera``: camera model, camera paths (JSON keyframes, Catmull-Rom + slerp).
- ``headless``: render a path through EGL to PNG frames or an mp4.
- ``window``: the interactive moderngl-window viewer; ``hud``: its text and mini-map.
- ``bench``: the paper's Table II on this machine, open time and memory.

See ``docs/viewer.md``.
"""
