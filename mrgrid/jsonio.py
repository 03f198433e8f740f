"""Strict JSON input: every JSON file mrgrid reads goes through ``read_json``.

Python's json module accepts ``NaN`` and ``Infinity``, which are not JSON and which
another reader (a web viewer) would reject, and silently keeps the last of a key
repeated in one object. Both are refused here, with the file (and line) named. A
caller that wants to report non-finite literals by field instead passes
``parse_constant`` (the dataset validator turns them into markers it reports).
Writing is ``mrgrid.atomic.write_json`` (atomic, NaN refused too).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import InputError


class _DuplicateKey(ValueError):
    pass


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed in JSON")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def loads_strict(text: str, parse_constant: Callable[[str], Any] = _reject_constant) -> Any:
    """Parse JSON text strictly; raises ValueError on NaN/Infinity or a repeated key."""
    return json.loads(text, parse_constant=parse_constant, object_pairs_hook=_no_duplicates)


def read_json(
    path: str | Path, missing_hint: str = "", parse_constant: Callable[[str], Any] = _reject_constant
) -> Any:
    """Read a JSON file strictly; any problem raises InputError naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, "file not found" + (f" ({missing_hint})" if missing_hint else "")) from None
    except UnicodeDecodeError:
        raise InputError(path, "not UTF-8 text") from None
    except OSError as exc:
        raise InputError(path, f"cannot read: {exc.strerror or exc}") from None
    try:
        return loads_strict(text, parse_constant)
    except _DuplicateKey as exc:
        raise InputError(path, f"not valid: key {exc.args[0]!r} appears twice in one JSON object") from None
    except json.JSONDecodeError as exc:
        raise InputError(path, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except ValueError as exc:
        raise InputError(path, f"not valid JSON: {exc}") from None
