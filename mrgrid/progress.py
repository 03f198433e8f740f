"""Progress and cancellation for long work, shared by the CLI, Blender and farm workers.

A step receives a ``Progress`` and calls ``advance()`` once per unit of work (a grid
point, an image). Where the output goes depends on who runs the step:

* the CLI on a terminal: a tqdm bar on stderr;
* the CLI without a terminal (a farm, CI, ``blender -b``): one parseable line per
  update, ``MRGRID-PROGRESS step=<name> done=<n> total=<N> eta_s=<s>``;
* Blender: a callback that moves the status-bar progress;
* tests: nothing (``Progress.silent()``).

Cancellation is cooperative: the caller sets ``cancel_event`` (Ctrl-C handler, the
Blender operator's Esc, a farm shutdown) and the step sees ``Cancelled`` raised from
``advance()``/``check()`` between units, after the unit in hand has been written.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import TextIO

PROGRESS_PREFIX = "MRGRID-PROGRESS"


class Cancelled(Exception):
    """Raised inside a step when the user asked to stop; completed units stay written."""


class Progress:
    """Counts units of work for one step; reports them and checks for cancellation."""

    def __init__(
        self,
        step: str,
        total: int,
        mode: str = "auto",
        callback: Callable[[int, int], None] | None = None,
        cancel_event: threading.Event | None = None,
        stream: TextIO | None = None,
    ):
        self.step, self.total, self.done = step, int(total), 0
        self.callback = callback
        self.cancel_event = cancel_event or threading.Event()
        self.stream = stream or sys.stderr
        self._t0 = time.monotonic()
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "lines"
        self.mode = mode
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=step, file=self.stream, unit="pt", dynamic_ncols=True)

    @classmethod
    def silent(cls, step: str = "", total: int = 0) -> Progress:
        """A Progress that reports nothing (for tests and nested work)."""
        return cls(step, total, mode="none")

    def check(self) -> None:
        """Raise ``Cancelled`` if cancellation was requested."""
        if self.cancel_event.is_set():
            raise Cancelled(f"{self.step}: cancelled after {self.done}/{self.total}")

    def set_total(self, total: int) -> None:
        self.total = int(total)
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.refresh()

    def advance(self, n: int = 1, note: str = "") -> None:
        """Record ``n`` finished units, report them, then check for cancellation."""
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
            if note:
                self._bar.set_postfix_str(note, refresh=False)
        elif self.mode == "lines":
            self.stream.write(self.line(note) + "\n")
            self.stream.flush()
        if self.callback is not None:
            self.callback(self.done, self.total)
        self.check()

    def eta_seconds(self) -> float | None:
        if self.done <= 0 or self.total <= 0:
            return None
        rate = (time.monotonic() - self._t0) / self.done
        return max(self.total - self.done, 0) * rate

    def line(self, note: str = "") -> str:
        """The parseable progress line for the current state."""
        eta = self.eta_seconds()
        text = f"{PROGRESS_PREFIX} step={self.step} done={self.done} total={self.total}"
        text += f" eta_s={eta:.1f}" if eta is not None else " eta_s=?"
        return text + (f" note={note}" if note else "")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def parse_progress_line(line: str) -> dict[str, str] | None:
    """Parse a ``MRGRID-PROGRESS`` line into its key=value fields, or None."""
    if not line.startswith(PROGRESS_PREFIX + " "):
        return None
    fields = {}
    for token in line[len(PROGRESS_PREFIX) + 1 :].split(" "):
        key, sep, value = token.partition("=")
        if sep:
            fields[key] = value
    return fields
