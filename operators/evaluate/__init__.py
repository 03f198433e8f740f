"""``mrgrid evaluate PROJECT``: the paper's evaluation (§7, Tables I–III, Figs. 16–18), objectively.

The paper asked people how natural the MR fly-through looked at six grid sizes
(Fig. 18) and timed the pipeline (Tables I–III). This package answers the same
questions with numbers that can be re-measured after every change:

1. **Viewpoints** (``viewpoints``): M positions inside the project's grid (fixed seed),
   each seen in two directions, downward and horizontal (Figs. 16–17), looking towards
   the virtual model.
2. **Reference** (``reference``): Cycles renders of the demo site's truth scene with the
   palace standing in it (the "0 m grid"), and a mask of the pixels where the virtual
   model is what is seen; cached on disk, so an interrupted run resumes.
3. **Grid-size study** (``grids``): for each spacing, a sub-project with that grid sharing
   the project's inputs, reconstruction and sky; only the grid points that neighbour a
   viewpoint are resampled and baked (the others cannot change its image); then the
   simplified mesh and the online dataset, exactly as ``mrgrid run`` makes them.
4. **Viewer renders** (``renders``): the online viewer's output from the same cameras
   (EGL), for the full method and the baselines (nearest grid point only, blending
   without the visibility test, the textured simplified mesh — ``textured``).
5. **Metrics** (``mrgrid.metrics``): FLIP, PSNR, SSIM per view, for the whole image, the
   virtual-model region and the real region.
6. **Report** (``report``): ``evaluation/report.json``, ``report.md`` and plots.

See docs/evaluate.md.
"""
