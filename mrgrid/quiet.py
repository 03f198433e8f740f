"""Silence Blender's own prints on stdout around a call (pure Python; no bpy).

Cycles and Blender's I/O print a line per rendered or saved file ("Fra:", "Saved: …",
"Info: Saved copy") on file descriptor 1, which buries the CLI's progress. ``quiet()``
points fd 1 at /dev/null for the duration of a ``with`` block (flushing Python's stdout
first, so lines printed before or after are kept). Set ``MRGRID_BLENDER_VERBOSE=1`` to
see Blender's output again.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Blender's stdout prints dropped inside the block (unless ``MRGRID_BLENDER_VERBOSE`` is set)."""
    if os.environ.get("MRGRID_BLENDER_VERBOSE"):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            try:
                yield
            finally:
                sys.stdout.flush()
                os.dup2(saved, 1)
    finally:
        os.close(saved)
