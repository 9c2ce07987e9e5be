"""Typed, validated loading of plain data into dataclasses.

`params.yaml` is pure data; the dataclasses in :mod:`avlib.config` (and the per-area config modules they
gather) are its schema. :func:`from_data` walks both together and stops at the first problem with one line
that names the key path, the bad value and what is allowed, e.g.
``params.yaml: algos.ppo.clip: -0.2 is out of range (0, 1)``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from typing import Any, Literal, get_args, get_origin

import yaml


class ParamsError(ValueError):
    """A parameter file or override is invalid; the message names the key path and what is allowed."""


QUOTE_LIMIT = 80
"""Characters of a user's value quoted in an error message; a longer value is cut with an ellipsis."""


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters, so a message never quotes a huge value in full."""
    big = isinstance(value, int) and value.bit_length() > 200  # str() of a huge int is slow, or refused
    text = f"<an integer of {value.bit_length()} bits>" if big else repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


MAX_INT_DIGITS = 19
"""Digits an integer in a parameter file may have (64-bit range); a longer one is refused before it is built."""


MAX_DEPTH = 32
"""How deeply a parsed YAML document may nest (params files nest 4 levels; a few hundred exhaust Python's stack)."""


class BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a document nested more than :data:`MAX_DEPTH` levels deep (``[[[[...``) as a
    ``yaml.YAMLError`` naming the line, instead of a ``RecursionError``."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.MarkedYAMLError(problem=f"nested more than {MAX_DEPTH} levels deep",
                                           problem_mark=self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _ParamsLoader(BoundedLoader):
    """PyYAML's safe loader, stricter for parameter files: no aliases (``*name``; params files use none, and
    they allow "billion laughs" bombs), no duplicate keys (PyYAML silently keeps the last) and no integer
    beyond 64 bits."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise ParamsError(f"line {event.start_mark.line + 1}: YAML alias *{event.anchor[:40]} is not "
                              "allowed in a params file; write the value out in full")
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            if isinstance(key, typing.Hashable) and key in seen:
                raise ParamsError(f"line {line}: key {quote(key)} is given twice (first on line {seen[key]}); "
                                  "keep one of them")
            if isinstance(key, typing.Hashable):
                seen[key] = line
        return super().construct_mapping(node, deep)

    def construct_yaml_int(self, node: Any) -> int:
        digits = sum(c.isdigit() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise ParamsError(f"line {node.start_mark.line + 1}: the integer {str(node.value)[:40]}... has {digits} "
                              f"digits, more than {MAX_INT_DIGITS}; use a value within 64 bits")
        return super().construct_yaml_int(node)


_ParamsLoader.add_constructor("tag:yaml.org,2002:int", _ParamsLoader.construct_yaml_int)
# YAML 1.2 reads 3e-4 as a number; PyYAML (YAML 1.1) wants a dot (3.0e-4) and would give the text "3e-4".
_ParamsLoader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
                                    list("-+0123456789"))


def read_yaml(text: str, source: str) -> Any:
    """Parse a parameter file's text with the strict loader; one-line :class:`ParamsError` naming ``source``."""
    return _yaml(yaml.load, text, source)


def compose_yaml(text: str, source: str) -> yaml.Node | None:
    """The node tree of a parameter file (for line numbers), with the same checks as :func:`read_yaml`."""
    return _yaml(yaml.compose, text, source)


def _yaml(fn: Any, text: str, source: str) -> Any:
    try:
        return fn(text, Loader=_ParamsLoader)
    except ParamsError as exc:
        raise ParamsError(f"{source} {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ParamsError(f"{source}{where}: not valid YAML ({problem[:QUOTE_LIMIT]})") from None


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
    bad = ((isinstance(value, float) and not math.isfinite(value))
           or (lo is not None and (value < lo or (lo_open and value == lo)))
           or (hi is not None and (value > hi or (hi_open and value == hi))))
    if bad:
        raise ParamsError(f"{where}: {quote(value)} is out of range {_range_text(rng)}")


def check_field(cls: type, name: str, value: float, where: str) -> None:
    """Refuse ``value`` (e.g. from the command line, named ``where``) unless it is in the range of ``cls``'s field
    ``name`` (of a list field: of its items), as a params file's value would be.

    Raises:
        ParamsError: one line naming ``where``, the value and the range.
    """
    field = next(f for f in dataclasses.fields(cls) if f.name == name)
    _check_range(value, field.metadata.get("range") or (None,) * 4, where)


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
            raise ParamsError(f"{where}: {quote(value)} is not allowed; choose {_type_name(tp)}")
        return value
    if dataclasses.is_dataclass(tp):
        return from_data(tp, value, where)
    if origin in (list, tuple):
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected a list")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ParamsError(f"{where}: {quote(value)} must have exactly {len(args)} items")
            items = [_convert(a, v, f"{where}[{i}]", rng) for i, (a, v) in enumerate(zip(args, value, strict=True))]
            return tuple(items)
        item_tp = args[0] if args else Any
        items = [_convert(item_tp, v, f"{where}[{i}]", rng) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, dict):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected a mapping")
        return {_convert(key_tp, k, where, None): _convert(val_tp, v, _join(where, k), rng) for k, v in value.items()}
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected an integer")
        if rng:
            _check_range(value, rng, where)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected a number")
        try:
            value = float(value)
        except OverflowError:
            raise ParamsError(f"{where}: {quote(value)} is out of range {_range_text(rng or (None,) * 4)}") from None
        if rng:
            _check_range(value, rng, where)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParamsError(f"{where}: {quote(value)} has the wrong type; expected a string")
        return value
    raise TypeError(f"schema type {tp!r} at {where} is not supported")


def _join(where: str, key: object) -> str:
    key = str(key) if len(str(key)) <= QUOTE_LIMIT else str(key)[:QUOTE_LIMIT - 3] + "..."
    return f"{where}.{key}" if where else key


def from_data(cls: type, data: Any, where: str = "") -> Any:
    """Build dataclass ``cls`` from plain ``data`` (a mapping), validating every key.

    Missing keys take the dataclass default; unknown keys, wrong types and out-of-range values raise
    :class:`ParamsError` naming ``where.key``.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ParamsError(f"{where or 'top level'}: {quote(data)} has the wrong type; expected a mapping")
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


def merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, mapping by mapping (plain data; a value that is not a mapping replaces)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out
