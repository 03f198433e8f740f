"""Scene properties of the add-on: PropertyGroups *derived* from the step options dataclasses.

Like Flamenco, which builds its job-settings PropertyGroups from a schema at run time,
``options_property_group`` turns an options dataclass (``operators.bake.BakeOptions``)
into a PropertyGroup: one property per field, named after it, with the field's
docstring as the tooltip and its default as the default (a tuple field is a text of
comma-separated values, ``0-3`` ranges allowed for integers). Every step of
``mrgrid.steps`` gets one (``scene.mrgrid.bake`` and ``scene.mrgrid.steps.<step>``), so
every option of every step is settable from the panel. The group only *adapts* the
dataclass: ``to_options()`` returns the dataclass (validated by ``options_from_dict``)
and ``from_options()`` fills the group from one, so the panel, ``mrgrid bake`` and
``blender -b`` can never disagree on a name, a default or a meaning.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from pathlib import Path
from typing import Any

import bpy

from mrgrid.errors import InputError
from mrgrid.options import field_docs, field_type, options_from_dict, options_to_dict
from mrgrid.point_ranges import expand_ranges
from mrgrid.steps import STEPS


def _label(name: str) -> str:
    return name.replace("_", " ").capitalize()


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _property(cls: type, f: dataclasses.Field, doc: str):
    tp, optional = field_type(cls, f.name)
    default = _default(f)
    common = {"name": _label(f.name), "description": doc}
    if tp is bool:
        return bpy.props.BoolProperty(default=bool(default), **common)
    if tp is int and not optional:
        return bpy.props.IntProperty(default=int(default), **common)
    if tp is float and not optional:
        return bpy.props.FloatProperty(default=float(default), precision=4, **common)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        items = [(m.value, m.name.replace("_", " ").title(), "") for m in tp]
        return bpy.props.EnumProperty(items=items, default=(default or next(iter(tp))).value, **common)
    if tp in (int, float) and optional:  # a number or empty (None)
        return bpy.props.StringProperty(default="" if default is None else str(default), **common)
    if typing.get_origin(tp) is tuple:
        text = ", ".join(str(x) for x in (default or ()))
        return bpy.props.StringProperty(default=text, **{**common, "name": f"{common['name']} (a, b, …)"})
    if tp in (str, Path):
        subtype = "FILE_PATH" if tp is Path else "NONE"
        return bpy.props.StringProperty(default="" if default is None else str(default), subtype=subtype, **common)
    raise TypeError(f"{cls.__name__}.{f.name}: no Blender property for {tp!r}")


def options_property_group(cls: type, name: str) -> type:
    """A PropertyGroup class ``name`` with one property per field of dataclass ``cls``."""
    docs = field_docs(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")]
    annotations = {f.name: _property(cls, f, docs.get(f.name, "")) for f in fields}

    def to_options(self) -> Any:
        """The options dataclass of the current values ("" of an optional field = None)."""
        values = {}
        for f in fields:
            v = getattr(self, f.name)
            tp, optional = field_type(cls, f.name)
            if typing.get_origin(tp) is tuple:
                v = _tuple_items(v, typing.get_args(tp)[0], f.name)
            elif optional and isinstance(v, str) and not v.strip():
                v = None
            elif isinstance(v, float):  # Blender stores float32: 0.01 comes back as 0.009999999776
                v = float(f"{v:.7g}")
            values[f.name] = v
        return options_from_dict(cls, values, source="the add-on's panel")

    def from_options(self, options: Any) -> None:
        """Set every property from an options object."""
        for k, v in options_to_dict(options).items():
            if v is None:
                v = ""
            elif isinstance(v, (list, tuple)):
                v = ", ".join(map(str, v))
            elif isinstance(getattr(self, k), str):
                v = str(v)
            setattr(self, k, v)

    return type(name, (bpy.types.PropertyGroup,), {
        "__annotations__": annotations, "__doc__": f"Adapter of {cls.__name__} (see blender_addon.props).",
        "options_class": cls, "field_names": tuple(f.name for f in fields),
        "to_options": to_options, "from_options": from_options,
    })


def _tuple_items(text: str, inner: type, name: str) -> list:
    """``"1, 4-6"`` → ``[1, 4, 5, 6]`` for integers (``mrgrid.point_ranges``); comma-separated values otherwise."""
    if inner is not int:
        return [part for part in (p.strip() for p in text.split(",")) if part]
    try:
        return expand_ranges(text)
    except ValueError as exc:
        raise InputError("the add-on's panel", str(exc), name) from None


def _group_name(step: str) -> str:
    return step.replace("-", "_")


MRGRID_PG_bake = options_property_group(next(s for s in STEPS if s.name == "bake").load("options"), "MRGRID_PG_bake")
#: One group per other step (bake has its own panel), in pipeline order.
STEP_GROUPS = {s.name: options_property_group(s.load("options"), f"MRGRID_PG_step_{_group_name(s.name)}")
               for s in STEPS if s.name != "bake"}
MRGRID_PG_steps = type("MRGRID_PG_steps", (bpy.types.PropertyGroup,), {
    "__annotations__": {_group_name(n): bpy.props.PointerProperty(type=g) for n, g in STEP_GROUPS.items()},
    "__doc__": "The options of every pipeline step but the bake (``scene.mrgrid.steps.<step>``).",
})


def step_group(settings: bpy.types.PropertyGroup, step: str) -> bpy.types.PropertyGroup:
    """The panel's options group of ``step`` (``bake`` included)."""
    return settings.bake if step == "bake" else getattr(settings.steps, _group_name(step))


class MRGRID_PG_settings(bpy.types.PropertyGroup):
    """The add-on's per-scene settings (``scene.mrgrid``)."""

    project_dir: bpy.props.StringProperty(
        name="Project", subtype="DIR_PATH",
        description="The mrgrid project folder (with project.json); empty = the folder of this .blend")
    preview_point: bpy.props.IntProperty(
        name="Point", min=0, default=0, description="Grid point index to preview")
    preview_samples: bpy.props.IntProperty(
        name="Preview samples", min=1, default=8, description="Cycles samples of the preview renders")
    reimport: bpy.props.BoolProperty(
        name="Re-import", default=False,
        description="Set up imports the real mesh and virtual models again (replacing only mrgrid's imports)")
    save_blend: bpy.props.BoolProperty(
        name="Save project.blend", default=False,
        description="Set up saves the file as PROJECT/project.blend afterwards")
    bake: bpy.props.PointerProperty(type=MRGRID_PG_bake)
    bake_check: bpy.props.StringProperty(
        name="Stale points", description="What Check Stale Points found (which points are current, and why not)")
    steps: bpy.props.PointerProperty(type=MRGRID_PG_steps)


classes = (MRGRID_PG_bake, *STEP_GROUPS.values(), MRGRID_PG_steps, MRGRID_PG_settings)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register()
    bpy.types.Scene.mrgrid = bpy.props.PointerProperty(type=MRGRID_PG_settings)


def unregister() -> None:
    del bpy.types.Scene.mrgrid
    _unregister()
