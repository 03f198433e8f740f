"""The dataset manifest's JSON Schema and the ``Issue`` it reports, in plain words.

``mrgrid/schema/dataset-1.schema.json`` is the machine description another reader
(a web viewer) can implement; ``schema_issues`` turns jsonschema's errors into one
``Issue`` per problem, named by a dotted field path (``grid.counts``,
``points[3].variants.mr.colour.path``), with the expectation and the offending value.
"""

from __future__ import annotations

import functools
import json
import math
import re
from dataclasses import dataclass
from importlib import resources
from typing import Any

from mrgrid.errors import InputError

SCHEMA_FILE = "dataset-1.schema.json"


@dataclass(frozen=True)
class Issue:
    """One problem found in a manifest or in the files it names."""

    source: str
    """The manifest file (or another label for an in-memory manifest)."""
    field: str | None
    """Dotted path of the offending field, e.g. ``grid.spacing``; None for the whole file."""
    message: str
    """What is wrong and what was expected."""

    def __str__(self) -> str:
        return f"{self.source}: {self.field}: {self.message}" if self.field else f"{self.source}: {self.message}"

    def to_error(self) -> InputError:
        """The same problem as an ``InputError``."""
        return InputError(self.source, self.message, self.field)


class NonFinite:
    """A ``NaN``/``Infinity`` literal the JSON reader met (JSON has no such numbers)."""

    def __init__(self, literal: str):
        self.literal = literal

    def __repr__(self) -> str:
        return self.literal


@functools.lru_cache(maxsize=2)
def load_schema(relaxed: bool = False) -> dict[str, Any]:
    """The manifest JSON Schema; ``relaxed`` drops ``additionalProperties: false`` (newer minors)."""
    text = resources.files("mrgrid").joinpath("schema", SCHEMA_FILE).read_text("utf-8")
    schema = json.loads(text)
    return _relax(schema) if relaxed else schema


def _relax(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _relax(v) for k, v in node.items() if not (k == "additionalProperties" and v is False)}
    return [_relax(v) for v in node] if isinstance(node, list) else node


def field_name(path: Any) -> str:
    """Dotted form of a JSON path: ``("points", 3, "depth")`` → ``points[3].depth``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def show(v: Any) -> str:
    """A short JSON-like rendering of a value for messages (NaN shown as NaN)."""
    if isinstance(v, NonFinite):
        return v.literal
    if isinstance(v, float) and not math.isfinite(v):
        return "NaN" if math.isnan(v) else ("Infinity" if v > 0 else "-Infinity")
    if isinstance(v, list):
        return "[" + ", ".join(show(x) for x in v) + "]"
    text = json.dumps(v, ensure_ascii=False)
    return text if len(text) <= 80 else text[:77] + "..."


def path_problem(p: str) -> str | None:
    """Why ``p`` is not a safe path relative to the dataset folder, or None when it is."""
    if p == "":
        return "empty path"
    if p.startswith("/"):
        return f"absolute path {p!r} not allowed: paths are relative to the dataset folder"
    if "\\" in p:
        return f"backslash in {p!r} not allowed: use '/' as the separator"
    if re.match(r"^[A-Za-z]:", p):
        return f"drive letter in {p!r} not allowed: paths are relative to the dataset folder"
    parts = p.split("/")
    if ".." in parts:
        return f"'..' in {p!r} not allowed: paths may not leave the dataset folder"
    if "." in parts or "" in parts:
        return f"'.' or empty component in {p!r} not allowed: write the plain relative path"
    if any(ord(c) < 32 or c == ":" for c in p):
        return f"control character or ':' in {p!r} not allowed"
    return None


# ----------------------------------------------------------------------- schema
def schema_issues(obj: dict, source: str, relaxed: bool = False) -> list[Issue]:
    from jsonschema import Draft202012Validator

    validator = Draft202012Validator(load_schema(relaxed))
    seen: dict[tuple[str, str], Issue] = {}
    for err in sorted(validator.iter_errors(obj), key=_error_order):
        for issue in _describe(err, obj, source):
            seen.setdefault((issue.field or "", issue.message), issue)
    return list(seen.values())


def _error_order(err: Any) -> list[tuple[int, Any]]:
    return [(0, p) if isinstance(p, int) else (1, p) for p in err.absolute_path]


def _describe(err: Any, root: dict, source: str) -> list[Issue]:
    path, kind, inst, want = list(err.absolute_path), err.validator, err.instance, err.validator_value
    if kind == "required":
        return [Issue(source, field_name([*path, k]), "missing field") for k in want if k not in inst]
    if kind == "additionalProperties":
        known = set(err.schema.get("properties", {}))
        return [Issue(source, field_name([*path, k]), "unknown field") for k in inst if k not in known]
    if path and isinstance(path[-1], int) and isinstance(inst, (int, float)) and kind != "type":
        parent = _at(root, path[:-1])  # one line for a numeric vector: grid.counts: …, got [0, 0]
        return [Issue(source, field_name(path[:-1]), f"each {_expectation(kind, want, inst)}, got {show(parent)}")]
    if kind == "pattern":
        return [Issue(source, field_name(path), _pattern_message(path, inst))]
    if kind == "propertyNames":
        return [Issue(source, field_name(path), f"invalid name {show(inst)}: expected [a-z][a-z0-9_-]*")]
    return [Issue(source, field_name(path), f"{_expectation(kind, want, inst)}, got {show(inst)}")]


def _expectation(kind: str, want: Any, inst: Any) -> str:
    texts = {
        "type": lambda: f"expected {'an' if str(want)[0] in 'aeiou' else 'a'} {want}",
        "const": lambda: f"expected {show(want)}",
        "enum": lambda: "expected one of " + ", ".join(show(w) for w in want),
        "minimum": lambda: f"must be ≥ {want}",
        "maximum": lambda: f"must be ≤ {want}",
        "exclusiveMinimum": lambda: f"must be > {want}",
        "exclusiveMaximum": lambda: f"must be < {want}",
        "minItems": lambda: f"expected at least {want} items",
        "maxItems": lambda: f"expected at most {want} items",
        "uniqueItems": lambda: "expected unique items",
        "minProperties": lambda: "expected at least one entry",
        "minLength": lambda: "expected a non-empty string",
        "maxLength": lambda: f"expected at most {want} characters",
    }
    return texts[kind]() if kind in texts else f"fails {kind} {show(want)}"


def _pattern_message(path: list, inst: str) -> str:
    last = path[-1] if path else ""
    if last == "path":
        return path_problem(inst) or f"not a valid relative path: {show(inst)}"
    if last == "sha256":
        return f"expected 64 lowercase hexadecimal digits, got {show(inst)}"
    if last in ("created_utc", "started_utc"):
        return f"expected an ISO 8601 UTC time like 2025-05-01T02:30:00Z, got {show(inst)}"
    return f"expected a lowercase name ([a-z][a-z0-9_-]*, ≤ 32 characters), got {show(inst)}"


def _at(root: Any, path: list) -> Any:
    for p in path:
        root = root[p]
    return root


class ManifestError(InputError):
    """A manifest failed validation; ``issues`` lists every problem, the message the first."""

    def __init__(self, issues: list[Issue]):
        first = issues[0]
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        super().__init__(first.source, first.message + more, first.field)
        self.issues = list(issues)
        """Every problem found."""
