"""OpenEXR read/write for the offline, linear scene-referred data (OpenEXR 3.5 ``OpenEXR.File``).

Images are numpy arrays: (H, W, 3) → channels R, G, B; (H, W, 4) → R, G, B, A;
(H, W) → Y; or an explicit ``{name: (H, W) array}`` mapping. Writes go through
``mrgrid.atomic.atomic_path`` (never a torn file under the final name) with ZIP
compression; ``half=True`` stores 16-bit floats (≈ 3 significant digits, range ±65504),
enough for colour; use ``half=False`` for data that is analysed later.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .errors import InputError

#: Channel names by the last dimension of an (H, W, C) image.
_NAMES = {3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def _as_channels(image: np.ndarray | Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    if isinstance(image, Mapping):
        chans = {str(k): np.asarray(v) for k, v in image.items()}
    else:
        arr = np.asarray(image)
        if arr.ndim == 2:
            chans = {"Y": arr}
        elif arr.ndim == 3 and arr.shape[2] in _NAMES:
            chans = {n: arr[..., i] for i, n in enumerate(_NAMES[arr.shape[2]])}
        else:
            raise ValueError(f"{arr.shape=} but expected (H, W), (H, W, 3) or (H, W, 4).")
    shapes = {v.shape for v in chans.values()}
    if not chans or len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ValueError(f"channel shapes {sorted(shapes)} but expected one common (H, W).")
    return chans


def write_exr(
    path: str | Path,
    image: np.ndarray | Mapping[str, np.ndarray],
    half: bool = True,
    header: Mapping[str, Any] | None = None,
    float_channels: tuple[str, ...] = (),
) -> Path:
    """Write ``image`` (see the module docstring) to ``path`` atomically; returns the path.

    ``header`` adds string attributes (provenance, colour space notes) to the file's header.
    ``float_channels`` stay 32-bit even when ``half`` (e.g. depth ``Z`` beside half RGB).
    """
    import OpenEXR

    def dtype(name: str) -> type:
        return np.float16 if half and name not in float_channels else np.float32

    chans = {k: np.ascontiguousarray(v, dtype=dtype(k)) for k, v in _as_channels(image).items()}
    hdr: dict[str, Any] = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for k, v in (header or {}).items():
        hdr[str(k)] = str(v)
    with atomic_path(path) as tmp:
        with OpenEXR.File(hdr, chans) as f:
            f.write(str(tmp))
    return Path(path)


def read_exr(path: str | Path) -> dict[str, np.ndarray]:
    """Every channel of the (first part of the) file as float32 (H, W) arrays, by name.

    Raises InputError naming the file when it is missing or not a readable OpenEXR file.
    """
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "EXR file not found")
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            return {name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}
    except (RuntimeError, ValueError, OSError) as exc:
        raise InputError(path, f"not a readable OpenEXR file ({exc})") from None


def read_exr_rgb(path: str | Path) -> np.ndarray:
    """The R, G, B channels as one float32 (H, W, 3) array; InputError if one is missing."""
    chans = read_exr(path)
    missing = [n for n in "RGB" if n not in chans]
    if missing:
        raise InputError(path, f"missing channel(s) {missing}; has {sorted(chans)}")
    return np.stack([chans[n] for n in "RGB"], axis=-1)


def exr_header(path: str | Path) -> dict[str, Any]:
    """The header only (cheap validation); InputError naming the file when unreadable."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "EXR file not found")
    try:
        with OpenEXR.File(str(path), header_only=True) as f:
            return dict(f.header())
    except (RuntimeError, ValueError, OSError) as exc:
        raise InputError(path, f"not a readable OpenEXR file ({exc})") from None


def exr_size(path: str | Path) -> tuple[int, int]:
    """(width, height) from the header's data window."""
    lo, hi = exr_header(path)["dataWindow"]
    return int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)
