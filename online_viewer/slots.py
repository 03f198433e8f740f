"""GPU residency of the views: one texture array, bound once, holding ``n`` views in slots.

Slot ``k`` is the six layers ``6k … 6k+5`` (faces +X, −X, +Y, −Y, +Z, −Z) of one RGBA8
``sampler2DArray`` (RGB = sRGB codes, A = log depth; ``online_viewer.streaming``). The
array stays bound to one texture unit for the whole session: changing the neighbours
only changes which slots the blend reads (a uniform), so nothing is rebound while the
viewpoint stays in a cell, or ever. Views needed by the current frame are uploaded at
once; views wanted next (``prefetch``) are uploaded a few per frame when they are
already decoded, so crossing into the next cell usually finds them resident.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable

from .streaming import ViewCache, ViewKey


class ViewSlots:
    """LRU assignment of views to the slots of one texture array."""

    def __init__(self, ctx, cache: ViewCache, n_slots: int, unit: int = 1):
        import moderngl

        s = cache.dataset.face_size
        self.cache = cache
        self.n_slots = int(n_slots)
        self.texture = ctx.texture_array((s, s, 6 * self.n_slots), 4, dtype="f1")
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.texture.repeat_x = self.texture.repeat_y = False
        self.unit = unit
        self.bind()
        self._slot_of: OrderedDict[ViewKey, int] = OrderedDict()
        self._free = list(range(self.n_slots))
        self.uploads = 0

    def bind(self) -> None:
        """Bind the array to its unit, unless it is still bound there (the normal case: never again)."""
        key = (id(self.texture.ctx), self.unit)
        if _BOUND.get(key) is not self:
            self.texture.use(self.unit)
            _BOUND[key] = self

    @property
    def count(self) -> int:
        """Views resident now."""
        return len(self._slot_of)

    def resident(self, key: ViewKey) -> bool:
        return key in self._slot_of

    def ensure(self, key: ViewKey, keep: Iterable[ViewKey] = ()) -> int | None:
        """Slot holding ``key``, uploading it (waiting for its decode) if needed; None if bad.

        Slots of ``keep`` (the other views of this frame) are never reused for it.
        """
        slot = self._slot_of.get(key)
        if slot is not None:
            self._slot_of.move_to_end(key)
            return slot
        view = self.cache.get(key)
        if view is None:
            return None
        return self._upload(key, view, set(keep))

    def prefetch(self, keys: Iterable[ViewKey], keep: Iterable[ViewKey], budget: int) -> int:
        """Upload up to ``budget`` of ``keys`` (most urgent first) that are decoded but not resident.

        Never evicts ``keep`` nor a key more urgent than the one uploaded; returns how many.
        """
        done, protected = 0, set(keep)
        for key in keys:
            if done >= budget:
                break
            if key not in self._slot_of:
                view = self.cache.cached(key)
                if view is not None:
                    if self._upload(key, view, protected) is None:
                        break
                    done += 1
            protected.add(key)
        return done

    def _upload(self, key: ViewKey, view, keep: set[ViewKey]) -> int | None:
        if self._free:
            slot = self._free.pop(0)
        else:
            victim = next((k for k in self._slot_of if k not in keep), None)
            if victim is None:
                return None
            slot = self._slot_of.pop(victim)
        s = self.cache.dataset.face_size
        self.texture.write(view, viewport=(0, 0, 6 * slot, s, s, 6))
        self._slot_of[key] = slot
        self.uploads += 1
        return slot

    def release(self) -> None:
        _BOUND.pop((id(self.texture.ctx), self.unit), None)
        self.texture.release()


#: (context id, texture unit) → the ViewSlots bound there last (several renderers may share a context).
_BOUND: dict[tuple[int, int], ViewSlots] = {}
