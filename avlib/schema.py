"""Typed, validated loading of plain data into dataclasses.

`params.yaml` is pure data; the dataclasses in :mod:`avlib.config` (and the per-area config modules they
gather) are its schema. :func:`from_data` walks both together and stops at the first problem with one line
that names the key path, the bad value and what is allowed, e.g.
``params.yaml: algos.ppo.clip: -0.2 is out of range (0, 1)``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, get_args, get_origin


class ParamsError(ValueError):
    """A parameter file or override is invalid; the message names the key path and what is allowed."""


def bounded(default: Any, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
            hi_open: bool = False, doc: str = "") -> Any:
    """A dataclass field with an allowed numeric range.

    Args:
        default: the default value.
        lo, hi: inclusive bounds (``None`` for unbounded).
        lo_open, hi_open: make the corresponding bound exclusive.
        doc: one-line description, shown by ``avlib params show``.
    """
    meta = {"range": (lo, hi, lo_open, hi_open), "doc": doc}
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _range_text(rng: tuple) -> str:
    lo, hi, lo_open, hi_open = rng
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def _check_range(value: float, rng: tuple, where: str) -> None:
    lo, hi, lo_open, hi_open = rng
    bad = (not math.isfinite(value)
           or (lo is not None and (value < lo or (lo_open and value == lo)))
           or (hi is not None and (value > hi or (hi_open and value == hi))))
    if bad:
        raise ParamsError(f"{where}: {value!r} is out of range {_range_text(rng)}")


def _type_name(tp: Any) -> str:
    if get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _convert(tp: Any, value: Any, where: str, rng: tuple | None = None) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in (o for o in options if o is not type(None)):
            try:
                return _convert(option, value, where, rng)
            except ParamsError as exc:
                errors.append(str(exc))
        raise ParamsError(errors[0])
    if origin is Literal:
        if value not in get_args(tp):
            raise ParamsError(f"{where}: {value!r} is not allowed; choose {_type_name(tp)}")
        return value
    if dataclasses.is_dataclass(tp):
        return from_data(tp, value, where)
    if origin in (list, tuple):
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected a list")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ParamsError(f"{where}: {value!r} must have exactly {len(args)} items")
            items = [_convert(a, v, f"{where}[{i}]", rng) for i, (a, v) in enumerate(zip(args, value, strict=True))]
            return tuple(items)
        item_tp = args[0] if args else Any
        items = [_convert(item_tp, v, f"{where}[{i}]", rng) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, dict):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected a mapping")
        return {_convert(key_tp, k, where, None): _convert(val_tp, v, _join(where, k), rng) for k, v in value.items()}
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected an integer")
        if rng:
            _check_range(value, rng, where)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected a number")
        value = float(value)
        if rng:
            _check_range(value, rng, where)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParamsError(f"{where}: {value!r} has the wrong type; expected a string")
        return value
    raise TypeError(f"schema type {tp!r} at {where} is not supported")


def _join(where: str, key: object) -> str:
    return f"{where}.{key}" if where else str(key)


def from_data(cls: type, data: Any, where: str = "") -> Any:
    """Build dataclass ``cls`` from plain ``data`` (a mapping), validating every key.

    Missing keys take the dataclass default; unknown keys, wrong types and out-of-range values raise
    :class:`ParamsError` naming ``where.key``.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ParamsError(f"{where or 'top level'}: {data!r} has the wrong type; expected a mapping")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParamsError(f"{_join(where, unknown[0])}: unknown key; allowed keys are {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], _join(where, name), f.metadata.get("range"))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ParamsError(f"{_join(where, name)}: missing required key")
    try:
        obj = cls(**kwargs)
    except ParamsError as exc:
        raise ParamsError(f"{where}.{exc}" if where else str(exc)) from None
    return obj


def to_data(obj: Any) -> Any:
    """The plain-data (YAML-ready) form of a config dataclass tree."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_data(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, list | tuple):
        return [to_data(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_data(v) for k, v in obj.items()}
    return obj
