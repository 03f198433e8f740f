"""Options dataclasses → command-line flags (and, in the add-on, Blender properties).

Every pipeline step has one options dataclass whose fields each carry a docstring
(the string literal right under the field, as in nerfstudio/tyro). This module reads
those docstrings and derives argparse flags from the fields, so the CLI, the Blender
panel and ``blender -b`` are driven by the same object and never by a second copy.

Supported field types: bool, int, float, str, pathlib.Path, enum.Enum subclasses,
``X | None`` of those, and ``tuple[float, ...]``/``tuple[int, ...]``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import enum
import functools
import inspect
import itertools
import textwrap
import types
import typing
from pathlib import Path
from typing import Any


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """Map each field of dataclass ``cls`` (and its bases) to the docstring under it."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body  # type: ignore[attr-defined]
        for node, nxt in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(nxt.value.value)
    return docs


def field_type(cls: type, name: str) -> tuple[Any, bool]:
    """(resolved type of field ``name``, whether it accepts None)."""
    hints = typing.get_type_hints(cls)
    tp = hints[name]
    optional = False
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        optional = len(args) < len(typing.get_args(tp))
        tp = args[0] if len(args) == 1 else tp
    return tp, optional


def flag_name(name: str) -> str:
    """The CLI flag of a field: ``k_best`` → ``--k-best``."""
    return "--" + name.replace("_", "-")


def add_options_arguments(parser: argparse.ArgumentParser, cls: type, group_title: str | None = None) -> None:
    """Add one flag per field of options dataclass ``cls``; defaults stay None (= unset)."""
    group = parser.add_argument_group(group_title or f"{cls.__name__} options")
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if not f.init or f.name.startswith("_"):
            continue
        tp, _ = field_type(cls, f.name)
        default = _field_default(f)
        help_text = docs.get(f.name, "").replace("%", "%%")
        help_text += f" (default: {_show(default)})"
        kwargs: dict[str, Any] = {"dest": f"opt_{f.name}", "default": None, "help": help_text}
        if tp is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        elif isinstance(tp, type) and issubclass(tp, enum.Enum):
            kwargs["choices"] = [m.value for m in tp]
        elif typing.get_origin(tp) is tuple:
            kwargs["type"] = typing.get_args(tp)[0]
            kwargs["nargs"] = "+"
        else:
            kwargs["type"] = _scalar_parser(tp)
            kwargs["metavar"] = getattr(tp, "__name__", "VALUE").upper()
        group.add_argument(flag_name(f.name), **kwargs)


def options_from_args(cls: type, args: argparse.Namespace, base: Any | None = None, **overrides: Any) -> Any:
    """Build ``cls`` from ``base`` (or its defaults), then flags given on the command line."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        v = getattr(args, f"opt_{f.name}", None)
        if v is not None:
            tp, _ = field_type(cls, f.name)
            values[f.name] = coerce(tp, v)
    values.update(overrides)
    return dataclasses.replace(base, **values) if base is not None else cls(**values)


def options_from_dict(cls: type, d: dict[str, Any], source: str | None = None) -> Any:
    """Build ``cls`` from a JSON dict (project.json); unknown keys are an error naming them."""
    from .errors import InputError

    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(d) - names)
    if unknown:
        raise InputError(source, f"unknown option(s) {unknown} for {cls.__name__}")
    values = {}
    for k, v in d.items():
        tp, optional = field_type(cls, k)
        try:
            values[k] = None if (v is None and optional) else coerce(tp, v)
        except (TypeError, ValueError) as exc:
            raise InputError(source, f"invalid value {v!r}: {exc}", k) from None
    return cls(**values)


def options_to_dict(opts: Any) -> dict[str, Any]:
    """JSON-ready dict of an options object (enums by value, paths as strings)."""
    out = {}
    for f in dataclasses.fields(opts):
        v = getattr(opts, f.name)
        if isinstance(v, enum.Enum):
            v = v.value
        elif isinstance(v, Path):
            v = str(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


def coerce(tp: Any, v: Any) -> Any:
    """Convert a CLI/JSON value to field type ``tp``."""
    if typing.get_origin(tp) is tuple:
        inner = typing.get_args(tp)[0]
        return tuple(inner(x) for x in v)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(v)
    if tp is bool:
        if not isinstance(v, bool):
            raise TypeError("expected true or false")
        return v
    return tp(v)


def _scalar_parser(tp: Any):
    if tp is Path:
        return Path
    return tp if tp in (int, float, str) else str


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _show(v: Any) -> str:
    return str(v.value) if isinstance(v, enum.Enum) else str(v)
