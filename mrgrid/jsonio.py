"""Strict JSON input: every JSON file mrgrid reads goes through ``read_json``.

Python's json module accepts ``NaN`` and ``Infinity``, which are not JSON and which
another reader (a web viewer) would reject; they are refused here, with the file named.
Writing is ``mrgrid.atomic.write_json`` (atomic, NaN refused too).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import InputError


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed in JSON")


def loads_strict(text: str) -> Any:
    """Parse JSON text, refusing NaN/Infinity; raises ValueError (json.JSONDecodeError)."""
    return json.loads(text, parse_constant=_reject_constant)


def read_json(path: str | Path, missing_hint: str = "") -> Any:
    """Read a JSON file; a missing file or bad JSON raises InputError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" + (f" ({missing_hint})" if missing_hint else ""))
    try:
        return loads_strict(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(path, "not UTF-8 text") from None
    except ValueError as exc:
        raise InputError(path, f"not valid JSON: {exc}") from None
