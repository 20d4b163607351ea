"""Build typed dataclasses from YAML mappings, with one clear error per bad field.

Design choices:
- The dataclass *is* the schema: field names, type hints and defaults say what a config may hold, so
  the validator and the documentation cannot drift apart. Supported hints: ``bool``, ``int``,
  ``float``, ``str``, ``Literal[...]``, ``X | None``, ``tuple[X, ...]``, ``tuple[X, Y]``,
  ``list[X]``, ``dict[str, X]``, ``Any`` and nested dataclasses.
- Every error is an :class:`~spiking_attitude.errors.InputError` naming the config file and the
  dotted field path (``optim.lr``), what was expected and what was found.
- A float field accepts a string such as ``1e-4``: PyYAML (YAML 1.1) reads ``1e-4`` without a dot as
  a string, a trap for every config writer. No other coercion is made (``"8"`` is not an int).
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from spiking_attitude.errors import InputError

T = TypeVar("T")


def _type_name(hint: Any) -> str:
    origin = get_origin(hint)
    if hint is type(None):
        return "null"
    if hint is Any:
        return "any value"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(hint))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(hint))
    if origin in (tuple, list):
        args = get_args(hint)
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} ({', '.join(_type_name(a) for a in args)})"
        return f"a list of {_type_name(args[0])}" if args else "a list"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(hint):
        return "a mapping"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        hint, getattr(hint, "__name__", str(hint))
    )


def _found(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def coerce(hint: Any, value: Any, source: str | None, field: str) -> Any:
    """``value`` checked (and lists turned into tuples) against the type ``hint``."""
    origin = get_origin(hint)
    if hint is Any:
        return value
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return from_mapping(hint, value, source, field)
    if origin in (Union, types.UnionType):
        args = get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(arg, value, source, field)
            except InputError as err:
                errors.append(err)
        # a nested error (inside a mapping) is more useful than "expected X or Y"
        nested = [e for e in errors if e.field != field]
        if nested:
            raise nested[0]
        raise InputError(source, field, _type_name(hint), _found(value))
    if origin is Literal:
        allowed = get_args(hint)
        same_kind = any(type(a) is type(value) for a in allowed)  # True is not the literal 1
        if not same_kind or value not in allowed:
            raise InputError(source, field, _type_name(hint), _found(value))
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise InputError(source, field, _type_name(hint), _found(value))
        args = get_args(hint)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise InputError(source, field, _type_name(hint), _found(value))
            return tuple(coerce(a, v, source, f"{field}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        item = args[0] if args else Any
        items = [coerce(item, v, source, f"{field}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise InputError(source, field, "a mapping", _found(value))
        key_hint, value_hint = get_args(hint) or (str, Any)
        return {
            coerce(key_hint, k, source, f"{field}.{k}"): coerce(value_hint, v, source, f"{field}.{k}")
            for k, v in value.items()
        }
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(source, field, "true or false", _found(value))
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(source, field, "an integer", _found(value))
        return value
    if hint is float:
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                raise InputError(source, field, "a number", _found(value)) from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(source, field, "a number", _found(value))
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise InputError(source, field, "a string", _found(value))
        return value
    if hint is type(None):
        if value is not None:
            raise InputError(source, field, "null", _found(value))
        return None
    raise TypeError(f"schema: unsupported type hint {hint!r} for field {field}")


def from_mapping(cls: type[T], data: Any, source: str | None, prefix: str = "") -> T:
    """An instance of the dataclass ``cls`` from ``data``; unknown or missing fields are errors."""
    where = prefix or None
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError(source, where, "a mapping of fields", _found(data))
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            raise InputError(
                source, f"{prefix}.{key}" if prefix else str(key), f"one of the fields {', '.join(fields)}"
            )
    values = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        if name in data:
            values[name] = coerce(hints[name], data[name], source, path)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise InputError(source, path, f"{_type_name(hints[name])} (a required field)", "nothing")
    return cls(**values)


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain dicts, lists and scalars (for YAML, JSON and checkpoints)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    return obj


def schema_defaults(cls: type, prefix: str = "") -> dict[str, Any]:
    """Dotted field path -> the plain default of every field of ``cls`` that has one, nested included.

    Used when a run resumes: a field absent from the config a run recorded (added to the schema after
    the run started) counts as its default. A field added later must therefore default to what the
    code did before it existed.
    """
    hints = get_type_hints(cls)
    defaults: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        path = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(hints[f.name]):
            defaults.update(schema_defaults(hints[f.name], path))
        elif f.default is not dataclasses.MISSING:
            defaults[path] = to_plain(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            defaults[path] = to_plain(f.default_factory())
    return defaults
