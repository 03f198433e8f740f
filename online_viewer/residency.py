"""Which views a frame blends when it must not wait: resident ones only, faded in (paper §5, §8).

The window and the streaming bench draw with ``ViewerOptions.wait_for_views`` off: the
render thread never decodes and never waits for a decode. Each frame:

1. the views the blend wants (``ViewerDataset.blend``: the cell's corners, bad or missing
   ones renormalised away, else the nearest usable point) that are decoded in the cache
   but not on the GPU are uploaded, at most ``uploads_per_frame`` of them (at least one);
2. the blend takes the wanted views that are resident and renormalises their weights;
   a view that became resident less than ``fade_s`` ago enters with its weight scaled by
   its age / ``fade_s``, so a late neighbour fades in instead of popping;
3. when none of them is resident, the nearest resident view of the variant is shown alone
   (never a blank frame once anything is resident) and, once wanted views arrive, fades out
   as they fade in; ``waiting`` counts the wanted views that were not resident (the bench
   reports frames with ``waiting > 0``).

With ``wait_for_views`` on (``mrgrid render``, tests) the renderer waits for every view
instead, so the same path gives the same frames. Streaming, the first frame (nothing
resident yet) still waits for its views: opening a dataset shows it, not a black frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .dataset import ViewerDataset
from .slots import ViewSlots
from .streaming import ViewCache, ViewKey


@dataclass
class StreamBlend:
    """The non-waiting blend of one frame: [(index, weight)], their slots, wanted views not resident."""

    blend: list[tuple[int, float]]
    slots: list[int]
    waiting: int


class Residency:
    """Tracks when views became resident and builds the non-waiting blend (module docstring)."""

    def __init__(self, dataset: ViewerDataset, cache: ViewCache, slots: ViewSlots, fade_s: float,
                 uploads_per_frame: int):
        self.ds, self.cache, self.slots = dataset, cache, slots
        self.fade_s = float(fade_s)
        self.uploads = max(1, int(uploads_per_frame))
        self._since: dict[ViewKey, float] = {}
        self._standin: ViewKey | None = None

    def blend(self, pos: np.ndarray, variant: str, nearest_only: bool, now: float | None = None) -> StreamBlend:
        now = time.monotonic() if now is None else now
        wanted = self.ds.blend(pos, lambda i: not self.cache.is_bad(ViewKey(i, variant)))
        keys = [ViewKey(i, variant) for i, _ in wanted]
        budget = self.uploads
        for key in keys:  # decoded but not on the GPU: upload now, within the budget
            if budget > 0 and not self.slots.resident(key) and self.cache.cached(key) is not None:
                if self.slots.ensure(key, keys) is not None:
                    budget -= 1
        for key in keys:
            if self.slots.resident(key):
                self._since.setdefault(key, now)
        for key in [k for k in self._since if not self.slots.resident(k)]:
            del self._since[key]
        have = [(i, w, k) for (i, w), k in zip(wanted, keys, strict=True) if self.slots.resident(k)]
        waiting = len(keys) - len(have)
        if not have:
            sb = self._nearest_resident(pos, variant, waiting)
            self._standin = ViewKey(sb.blend[0][0], variant) if sb.blend else None
            return sb
        if nearest_only:
            have = have[:1]
        weighted = [(i, w * self._fade(k, now), k) for i, w, k in have]
        progress = max(self._fade(k, now) for _, _, k in have)
        stand = self._standin
        if stand is not None and progress < 1.0 and self.slots.resident(stand) and stand not in keys \
                and len(weighted) < 8:  # the shaders take 8 views at most
            # the view that stood in fades out while the wanted ones fade in: no pop
            weighted.append((stand.index, (1.0 - progress) * sum(w for _, w, _ in have), stand))
        else:
            self._standin = None
        total = sum(w for _, w, _ in weighted)
        used = [k for _, _, k in weighted]
        blend = [(i, w / total) for i, w, _ in weighted]
        return StreamBlend(blend, [self.slots.ensure(k, used) for k in used], waiting)

    def _fade(self, key: ViewKey, now: float) -> float:
        if self.fade_s <= 0:
            return 1.0
        return min(1.0, max((now - self._since.get(key, now)) / self.fade_s, 1e-3))

    def _nearest_resident(self, pos: np.ndarray, variant: str, waiting: int) -> StreamBlend:
        nearest = self.ds.nearest_point(pos, lambda i: self.slots.resident(ViewKey(i, variant)))
        if nearest is None:
            return StreamBlend([], [], waiting)
        key = ViewKey(nearest, variant)
        return StreamBlend([(nearest, 1.0)], [self.slots.ensure(key, [key])], waiting)
