"""Errors the command line reports as one line (no traceback unless ``--debug``)."""

from __future__ import annotations

from pathlib import Path


class MrgridError(Exception):
    """A user-facing error: bad input, a failed step. The message says what and where."""


class InputError(MrgridError):
    """Bad input: names the file (and the field, where there is one) and what is wrong."""

    def __init__(self, path: str | Path | None, message: str, field: str | None = None):
        self.path = None if path is None else Path(path)
        self.field = field
        self.message = message
        where = "" if path is None else f"{path}: "
        if field:
            where += f"{field}: "
        super().__init__(f"{where}{message}")
