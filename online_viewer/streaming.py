"""Streaming the views: decode point files on background threads into an LRU cache.

Only the neighbourhood of the viewpoint is ever in memory. A view (one grid point in
one variant) is decoded into one (6, S, S, 4) uint8 array, the layout the GPU slots
take as is (``online_viewer.slots``): RGB = the sRGB-encoded colour codes, A = an
8-bit logarithmic radial depth (``encode_log_depth``; 255 = sky). The cache holds
decoded views up to a byte budget and drops the least recently used.

``ViewCache.prefetch(keys)`` replaces the wish list of the decode threads (first =
most urgent); ``ViewCache.get(key)`` returns a view, decoding it in the calling thread
when no worker has it yet. With ``processes`` (the streaming viewer: window, ``bench
viewer --fly``) the decode threads run each decode in a worker process and wait for it
without holding the GIL. A file that is missing or cannot be decoded marks its view
*bad*: one warning names the file and the reason, ``get`` returns None from then on,
and the renderer blends the remaining neighbours. Before decoding, each file's size is
checked against the manifest, and with ``checksums`` (``ViewerOptions.verify_checksums``)
its SHA-256 too: a corrupt file that still decodes is caught only that way.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from mrgrid.errors import InputError
from online_viewer.decode import ViewFormat, decode_view

from .dataset import ViewerDataset

log = logging.getLogger("mrgrid.viewer")


class ViewKey(NamedTuple):
    """One view: a grid point in a variant."""

    index: int
    variant: str


@dataclass
class CacheStats:
    """Counters of a ``ViewCache`` (for the HUD, the bench and tests)."""

    hits: int = 0
    misses: int = 0
    decoded: int = 0
    decode_s: float = 0.0
    evicted: int = 0
    bad: int = 0
    waits: int = 0
    bytes: int = 0
    peak_bytes: int = 0
    bad_keys: list[ViewKey] = field(default_factory=list)


class ViewCache:
    """LRU cache of decoded views with background decoding (see the module docstring)."""

    def __init__(self, dataset: ViewerDataset, capacity_bytes: int, depth_range: tuple[float, float],
                 threads: int = 2, processes: bool = False, checksums: bool = False):
        self.dataset = dataset
        self._format = ViewFormat.of(dataset.manifest)
        self.checksums = checksums  # each file's SHA-256 checked against the manifest before decoding
        # processes: the decode threads hand each decode to a worker process and wait for it
        # without the GIL, so a render thread holding the GIL (GL calls) cannot starve them
        self._pool = _process_pool(threads) if processes else None
        self.capacity = int(capacity_bytes)
        self.depth_range = (float(depth_range[0]), float(depth_range[1]))
        self.stats = CacheStats()
        self._views: OrderedDict[ViewKey, np.ndarray] = OrderedDict()
        self._pending: set[ViewKey] = set()
        self._bad: dict[ViewKey, str] = {}
        self._wanted: list[ViewKey] = []
        self._cond = threading.Condition()
        self._closed = False
        self._workers = [threading.Thread(target=self._work, name=f"mrgrid-decode-{n}", daemon=True)
                         for n in range(max(1, threads))]
        for w in self._workers:
            w.start()

    @property
    def view_bytes(self) -> int:
        s = self.dataset.face_size
        return 6 * s * s * 4

    # ------------------------------------------------------------------ queries
    def is_bad(self, key: ViewKey) -> bool:
        return key in self._bad

    def cached(self, key: ViewKey) -> np.ndarray | None:
        """The decoded view if it is in memory now (never waits, never decodes)."""
        with self._cond:
            view = self._views.get(key)
            if view is not None:
                self._views.move_to_end(key)
            return view

    def get(self, key: ViewKey) -> np.ndarray | None:
        """The decoded view, waiting for or doing its decode; None when its files are bad."""
        with self._cond:
            while True:
                if key in self._bad:
                    return None
                view = self._views.get(key)
                if view is not None:
                    self._views.move_to_end(key)
                    self.stats.hits += 1
                    return view
                if key not in self._pending:
                    break
                self.stats.waits += 1
                self._cond.wait()
            self.stats.misses += 1
            self._pending.add(key)
        self._decode(key)
        with self._cond:
            return self._views.get(key)

    def prefetch(self, keys: Iterable[ViewKey]) -> None:
        """Replace the decode threads' wish list (most urgent first)."""
        with self._cond:
            self._wanted = [k for k in dict.fromkeys(keys) if k not in self._views and k not in self._bad]
            if self._wanted:
                self._cond.notify_all()

    def idle(self) -> bool:
        """True when nothing is being decoded and the wish list is done."""
        with self._cond:
            return not self._pending and not any(
                k not in self._views and k not in self._bad for k in self._wanted)

    def wait_idle(self, timeout_s: float = 60.0) -> bool:
        """Wait until ``idle()``; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while not self.idle():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for w in self._workers:
            w.join(timeout=5.0)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    # ---------------------------------------------------------------- internals
    def _work(self) -> None:
        while True:
            with self._cond:
                key = self._next_wanted()
                while key is None and not self._closed:
                    self._cond.wait()
                    key = self._next_wanted()
                if self._closed:
                    return
                self._pending.add(key)
            self._decode(key)

    def _next_wanted(self) -> ViewKey | None:
        while self._wanted:
            key = self._wanted.pop(0)
            if key not in self._views and key not in self._pending and key not in self._bad:
                return key
        return None

    def _decode(self, key: ViewKey) -> None:
        t0 = time.perf_counter()
        view, problem = None, None
        files = self.dataset.point_files(key.index, key.variant)
        try:
            self.dataset.check_point_files(key.index, key.variant, self.checksums)
            if self._pool is not None and threading.current_thread() in self._workers:
                view = self._pool.submit(decode_view, files[0], files[1], self._format, self.depth_range).result()
            else:
                view = decode_view(files[0], files[1], self._format, self.depth_range)
        except (InputError, ValueError, OSError) as exc:
            problem = str(exc)
        except Exception as exc:  # noqa: BLE001 - a corrupt file must not stop the viewer
            problem = f"{type(exc).__name__}: {exc}"
        with self._cond:
            self._pending.discard(key)
            if view is None:
                self._mark_bad(key, problem or "unknown error")
            else:
                self._store(key, view, time.perf_counter() - t0)
            self._cond.notify_all()

    def _mark_bad(self, key: ViewKey, problem: str) -> None:
        if key not in self._bad:
            self._bad[key] = problem
            self.stats.bad += 1
            self.stats.bad_keys.append(key)
            log.warning("grid point %d (%s): %s; blending the other neighbours without it",
                        key.index, key.variant, problem)

    def _store(self, key: ViewKey, view: np.ndarray, seconds: float) -> None:
        self._views[key] = view
        self._views.move_to_end(key)
        self.stats.decoded += 1
        self.stats.decode_s += seconds
        self.stats.bytes += view.nbytes
        while self.stats.bytes > self.capacity and len(self._views) > 1:
            _, old = self._views.popitem(last=False)
            self.stats.bytes -= old.nbytes
            self.stats.evicted += 1
        self.stats.peak_bytes = max(self.stats.peak_bytes, self.stats.bytes)


#: Niceness added to the decode processes: the frame's drawing (llvmpipe's threads on a
#: machine without a GPU) keeps the CPU it needs, and decoding takes the rest.
DECODE_NICENESS = 10


def _lower_priority() -> None:
    try:
        os.nice(int(os.environ.get("MRGRID_DECODE_NICE", DECODE_NICENESS)))
    except (OSError, ValueError, AttributeError):  # not permitted, a bad value, or no os.nice (Windows)
        pass


def _process_pool(workers: int):
    """Decode processes, started by ``forkserver`` (never forked from a process holding a GL context)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("forkserver"),
                               initializer=_lower_priority)


def neighbourhood(dataset: ViewerDataset, position: np.ndarray, velocity: np.ndarray, variant: str,
                  lookahead_s: float, ring: bool = True) -> list[ViewKey]:
    """Views to have ready, most urgent first: the cells along the predicted motion, then the ring.

    The predicted motion samples ``position + velocity·t`` for t up to ``lookahead_s``;
    the ring is the grid points around the current cell (4 × 4 in 2D; the same at
    the cell's two levels in 3D).
    """
    grid = dataset.grid
    keys: list[ViewKey] = []
    p = np.asarray(position, float)
    v = np.asarray(velocity, float)
    for t in np.linspace(0.0, lookahead_s, 7):
        cell = grid.cell(p + v * t)
        keys += [ViewKey(i, variant) for i, w in sorted(zip(cell.indices, cell.weights, strict=True),
                                                        key=lambda iw: -iw[1])]
    if ring:
        keys += _ring(grid, p, variant)
    return [k for k in dict.fromkeys(keys) if dataset.has_point(k.index)]


def _ring(grid, p: np.ndarray, variant: str) -> list[ViewKey]:
    nx, ny, nz = grid.shape
    cell = grid.cell(p)
    i0, j0, k0 = cell.base
    levels = (k0, min(k0 + 1, nz - 1)) if grid.is_3d else (0,)
    centre = grid.clamp(p)
    out = []
    for k in dict.fromkeys(levels):
        for j in range(max(j0 - 1, 0), min(j0 + 3, ny)):
            for i in range(max(i0 - 1, 0), min(i0 + 3, nx)):
                idx = grid.index(i, j, k)
                out.append((float(np.linalg.norm(grid.position(idx) - centre)), idx))
    return [ViewKey(idx, variant) for _, idx in sorted(out)]
