"""Declared parameters and their validation.

A plugin (or a core config section such as the task) declares its parameters once,
as a dataclass whose fields are made with :func:`param`. :func:`validate` turns a
config mapping into an instance of that dataclass, failing with a
:class:`~forcelfd.errors.ConfigError` that names the key, the value and what was
accepted. Nothing is re-listed by hand in validation code.

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass
... class Cup:
...     mass_kg: float = param(0.2, gt=0, unit="kg", doc="cup mass")
>>> validate(Cup, {"mass_kg": 0.3}, path="task.object").mass_kg
0.3
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, Union, get_args, get_origin

from forcelfd.errors import ConfigError

__all__ = ["param", "validate", "describe", "ParamInfo", "to_plain"]


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """What :func:`describe` reports of one parameter."""

    name: str
    type: Any
    default: Any
    unit: str = ""
    doc: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def range_text(self) -> str:
        lo = f"[{self.ge:g}" if self.ge is not None else (f"({self.gt:g}" if self.gt is not None else "(-inf")
        hi = f"{self.le:g}]" if self.le is not None else (f"{self.lt:g})" if self.lt is not None else "inf)")
        return f"{lo}, {hi}"


_MISSING = dataclasses.MISSING


def param(default: Any = _MISSING, *, ge: float | None = None, gt: float | None = None,
          le: float | None = None, lt: float | None = None, unit: str = "", doc: str = "",
          default_factory: Any = _MISSING) -> Any:
    """A dataclass field with a numeric range, a unit and a one-line doc.

    Bounds apply to numbers and, element-wise, to lists of numbers.
    """
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "unit": unit, "doc": doc}
    if default_factory is not _MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    if isinstance(default, (list, dict, set)):
        frozen = default
        return dataclasses.field(default_factory=lambda: type(frozen)(frozen), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def describe(schema: type) -> list[ParamInfo]:
    """The declared parameters of a dataclass ``schema``, in order."""
    hints = typing.get_type_hints(schema, include_extras=False)
    out = []
    for f in dataclasses.fields(schema):
        if not f.init or f.name.startswith("_"):
            continue
        default = f.default
        if f.default_factory is not _MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        m = f.metadata
        out.append(ParamInfo(f.name, hints.get(f.name, Any), default, m.get("unit", ""), m.get("doc", ""),
                             m.get("ge"), m.get("gt"), m.get("le"), m.get("lt")))
    return out


def to_plain(node: Any) -> Any:
    """An OmegaConf node (or anything) as plain Python containers, interpolations resolved."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - omegaconf is a dependency
        return node
    if isinstance(node, (DictConfig, ListConfig)):
        return OmegaConf.to_container(node, resolve=True)
    return node


def validate(schema: type, values: Mapping[str, Any] | None, *, path: str = "") -> Any:
    """Build ``schema`` from ``values``, checking names, types and ranges.

    Parameters
    ----------
    schema : dataclass type
        Declares the parameters with :func:`param`.
    values : mapping or None
        Config values; missing keys take their defaults.
    path : str
        Dotted config path used in error messages (``"sensor"``, ``"task.object"``).
    """
    values = to_plain(values) or {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{path or 'config'}: expected a mapping of parameters, got {values!r}")
    infos = {p.name: p for p in describe(schema)}
    nested = _nested_schemas(schema)
    unknown = [k for k in values if k not in infos]
    if unknown:
        key = unknown[0]
        hint = difflib.get_close_matches(str(key), list(infos), n=1)
        did = f" Did you mean {hint[0]!r}?" if hint else ""
        raise ConfigError(f"{_join(path, key)}: unknown parameter.{did} "
                          f"Accepted parameters: {', '.join(infos) or '(none)'}.")
    kwargs = {}
    for name, info in infos.items():
        key = _join(path, name)
        if name not in values:
            if info.default is _MISSING:
                raise ConfigError(f"{key}: required parameter is missing")
            continue
        value = values[name]
        if name in nested:
            kwargs[name] = validate(nested[name], value, path=key)
        else:
            kwargs[name] = _check_value(key, value, info)
    try:
        return schema(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path or schema.__name__}: {exc}") from exc


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else str(key)


def _nested_schemas(schema: type) -> dict[str, type]:
    hints = typing.get_type_hints(schema)
    return {n: t for n, t in hints.items() if isinstance(t, type) and dataclasses.is_dataclass(t)}


def _type_name(tp: Any) -> str:
    if get_origin(tp) is Literal:
        return " | ".join(repr(a) for a in get_args(tp))
    if get_origin(tp) in (Union, types.UnionType):
        return " | ".join(_type_name(a) for a in get_args(tp))
    if get_origin(tp) in (list, tuple):
        args = get_args(tp)
        return f"list of {_type_name(args[0])}" if args else "list"
    return getattr(tp, "__name__", str(tp))


def _check_value(key: str, value: Any, info: ParamInfo) -> Any:
    converted = _coerce(value, info.type)
    if converted is _BAD:
        raise ConfigError(f"{key}: got {value!r} ({type(value).__name__}), expected {_type_name(info.type)}")
    _check_range(key, converted, info)
    return converted


class _Bad:
    pass


_BAD = _Bad()


def _coerce(value: Any, tp: Any) -> Any:
    """``value`` converted to type ``tp`` or ``_BAD``; ints widen to float, bools never become numbers."""
    if tp is Any:
        return value
    origin = get_origin(tp)
    if origin is Literal:
        return value if any(value == a and type(value) is type(a) for a in get_args(tp)) else _BAD
    if origin in (Union, types.UnionType):
        if value is None and type(None) in get_args(tp):
            return None
        for arg in get_args(tp):
            if arg is type(None):
                continue
            out = _coerce(value, arg)
            if out is not _BAD:
                return out
        return _BAD
    if origin in (list, tuple) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            return _BAD
        args = get_args(tp)
        item_tp = args[0] if args else Any
        items = [_coerce(v, item_tp) for v in value]
        if any(i is _BAD for i in items):
            return _BAD
        return list(items) if origin is list or tp is list else tuple(items)
    if origin is dict or tp is dict:
        return dict(value) if isinstance(value, Mapping) else _BAD
    if tp is bool:
        return value if isinstance(value, bool) else _BAD
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return _BAD
        return float(value)
    if tp is int:
        if isinstance(value, bool):
            return _BAD
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        return _BAD
    if tp is str:
        return value if isinstance(value, str) else _BAD
    if isinstance(tp, type):
        return value if isinstance(value, tp) else _BAD
    return value


def _check_range(key: str, value: Any, info: ParamInfo) -> None:
    if all(b is None for b in (info.ge, info.gt, info.le, info.lt)):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{key}: got {value!r}, expected a finite number")
        return
    numbers = value if isinstance(value, (list, tuple)) else [value]
    for v in numbers:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            continue
        ok = math.isfinite(v)
        ok &= info.ge is None or v >= info.ge
        ok &= info.gt is None or v > info.gt
        ok &= info.le is None or v <= info.le
        ok &= info.lt is None or v < info.lt
        if not ok:
            unit = f" {info.unit}" if info.unit else ""
            raise ConfigError(f"{key}: got {value!r}{unit}, expected a value in {info.range_text()}{unit}")
