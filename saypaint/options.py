"""Typed options: frozen-dataclass configs whose fields double as CLI options (``--set key=value``).

A field's type drives parsing (bool, int, float, str, Literal choices, Optional, tuples) and its
``help`` metadata is what ``saypaint passes`` prints, so the dataclass is the single source of truth
for a pass's options.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, Union, get_args, get_origin

from saypaint.errors import SaypaintError

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def option(default: Any, help: str, **kwargs: Any) -> Any:
    """A config field with a default and a one-line help text."""
    if isinstance(default, (list, dict, set)):
        raise TypeError("use tuples for sequence defaults so configs stay hashable")
    return dataclasses.field(default=default, metadata={"help": help, **kwargs})


def field_help(f: dataclasses.Field) -> str:
    return f.metadata.get("help", "")


def type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "|".join(str(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        return type_name(args[0]) + "|none" if len(args) == 1 else "|".join(type_name(a) for a in args)
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"{type_name(args[0])},..."
        return ",".join(type_name(a) for a in args)
    return getattr(tp, "__name__", str(tp))


def parse_value(tp: Any, text: str) -> Any:
    """Parse one option value; raises ValueError with a short reason."""
    origin = get_origin(tp)
    s = text.strip()
    if origin is Literal:
        choices = get_args(tp)
        for c in choices:
            if str(c) == s:
                return c
        raise ValueError(f"must be one of {', '.join(map(str, choices))}")
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if s.lower() in ("none", "") and len(args) < len(get_args(tp)):
            return None
        errors = []
        for a in args:
            try:
                return parse_value(a, s)
            except ValueError as exc:
                errors.append(str(exc))
        raise ValueError(" or ".join(errors))
    if origin is tuple:
        args = get_args(tp)
        parts = [p for p in s.split(",") if p.strip()] if s else []
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(parse_value(args[0], p) for p in parts)
        if len(parts) != len(args):
            raise ValueError(f"needs {len(args)} comma-separated values")
        return tuple(parse_value(a, p) for a, p in zip(args, parts))
    if tp is bool:
        if s.lower() in _TRUE:
            return True
        if s.lower() in _FALSE:
            return False
        raise ValueError("must be true or false")
    if tp is int:
        try:
            return int(s)
        except ValueError:
            raise ValueError("must be an integer") from None
    if tp is float:
        try:
            v = float(s)
        except ValueError:
            raise ValueError("must be a number") from None
        if not math.isfinite(v):
            raise ValueError("must be finite")
        return v
    if tp is str:
        return s
    raise ValueError(f"has unsupported type {tp}")


def _coerce(tp: Any, value: Any) -> Any:
    """Accept Python values from library callers, checking them like CLI text."""
    if isinstance(value, str) and tp is not str:
        return parse_value(tp, value)
    origin = get_origin(tp)
    if tp is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ValueError("must be finite")
        return float(value)
    if tp is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if tp is bool and isinstance(value, bool):
        return value
    if origin is tuple and isinstance(value, (list, tuple)):
        return parse_value(tp, ",".join(str(v) for v in value))
    if origin is Literal and value in get_args(tp):
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in get_args(tp):
            return None
        for a in get_args(tp):
            if a is type(None):
                continue
            try:
                return _coerce(a, value)
            except ValueError:
                pass
    if tp is str and isinstance(value, str):
        return value
    raise ValueError(f"must be {type_name(tp)}, got {value!r}")


def build_config(config_cls: type, values: dict[str, Any], owner: str, set_prefix: str = "") -> Any:
    """Make a config from keyword values (strings from the CLI or Python values); unknown keys fail.
    ``set_prefix`` is how the command names the option in ``--set`` (compile: ``"STEP."``)."""
    hints = typing.get_type_hints(config_cls)
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    kwargs = {}
    for key, value in values.items():
        if key not in fields:
            known = ", ".join(sorted(fields)) or "none"
            raise SaypaintError(f"{owner} has no option '{key}'",
                                f"options are: {known} (see 'saypaint passes')")
        try:
            kwargs[key] = _coerce(hints[key], value)
        except ValueError as exc:
            raise SaypaintError(f"bad value for {owner} option '{key}': {value!r} {exc}",
                                f"use --set {set_prefix}{key}=<{type_name(hints[key])}>") from None
    try:
        return config_cls(**kwargs)
    except SaypaintError as exc:
        if not set_prefix:
            raise
        raise SaypaintError(f"{owner}: {exc.message}", exc.hint.replace("--set ", f"--set {set_prefix}")) from None
    except (TypeError, ValueError) as exc:
        raise SaypaintError(f"bad options for {owner}: {exc}", "see 'saypaint passes' for the options") from None


def parse_assignments(items: typing.Iterable[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` → ``{"a": "1", "b": "x"}``; a malformed item is a user error."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise SaypaintError(f"--set expects key=value, got {item!r}", "write it as --set key=value")
        out[key.strip()] = value
    return out


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A config as JSON-ready data (tuples become lists), without the options that say only where
    the work runs (``option(..., where=True)``): they never change a result, so the same job
    compiled serially or on workers records the same."""
    out = {}
    for f in dataclasses.fields(cfg):
        if f.metadata.get("where"):
            continue
        v = getattr(cfg, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def describe_options(config_cls: type) -> list[tuple[str, str, str, str]]:
    """(name, type, default, help) for each field, for listings and the README."""
    hints = typing.get_type_hints(config_cls)
    rows = []
    for f in dataclasses.fields(config_cls):
        default = f.default
        shown = ",".join(map(str, default)) if isinstance(default, tuple) else str(default)
        rows.append((f.name, type_name(hints[f.name]), shown, field_help(f)))
    return rows


def check_range(name: str, value: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False) -> None:
    """Raise a SaypaintError when an option is outside its range (used in configs' __post_init__)."""
    bad = (lo is not None and (value <= lo if lo_open else value < lo)) or (hi is not None and value > hi)
    if bad:
        lo_s = "" if lo is None else ("(" if lo_open else "[") + f"{lo}"
        hi_s = "" if hi is None else f"{hi}]"
        raise SaypaintError(f"option '{name}' is {value}, outside {lo_s or '(-inf'}, {hi_s or 'inf)'}",
                            f"use --set {name}=<a value in range>")
