"""Checking a configured plugin against the protocol an experiment needs, before any stage runs.

:func:`require` fails with one :class:`~forcelfd.errors.ConfigError` that names the config key,
the plugin and every missing method or attribute, so ``python -m forcelfd`` prints one line and
no traceback (the runner shows any :class:`~forcelfd.errors.ForcelfdError` as its message).
"""

from __future__ import annotations

from typing import Any

from forcelfd.errors import ConfigError, PluginError

__all__ = ["protocol_members", "missing_members", "require", "call"]


def protocol_members(protocol: type) -> list[str]:
    """The public methods and attributes a ``typing.Protocol`` class declares (its bases' included), in order."""
    names: list[str] = []
    for cls in reversed(protocol.__mro__):
        if cls is object or not getattr(cls, "_is_protocol", False) or cls.__name__ in ("Protocol", "Generic"):
            continue
        for name in [*cls.__dict__.get("__annotations__", {}), *cls.__dict__]:
            if not name.startswith("_") and name not in names:
                names.append(name)
    return names


def missing_members(obj: Any, protocol: type) -> list[str]:
    """Members of ``protocol`` that ``obj`` lacks (methods must be callable)."""
    missing = []
    for name in protocol_members(protocol):
        declared = _declared(protocol, name)
        if not hasattr(obj, name):
            missing.append(name)
        elif (callable(declared) or isinstance(declared, classmethod)) and not callable(getattr(obj, name)):
            missing.append(name)
    return missing


def require(obj: Any, protocol: type, *, key: str, needed_by: str, example: str = "") -> Any:
    """``obj`` if it has every member of ``protocol``, else a ConfigError naming ``key``, the plugin and the
    missing members (``needed_by``: who needs it, e.g. "pickplace"; ``example``: a plugin that fits)."""
    missing = missing_members(obj, protocol)
    if not missing:
        return obj
    cls = type(obj)
    methods = [f"{m}()" if callable(_declared(protocol, m)) or isinstance(_declared(protocol, m), classmethod)
               else m for m in missing]
    hint = f", e.g. {example}" if example else ""
    raise ConfigError(f"{key}: plugin {cls.__module__}.{cls.__qualname__} lacks {', '.join(methods)}; "
                      f"{needed_by} needs a {_title(protocol)} ({protocol.__module__}.{protocol.__qualname__}: "
                      f"{', '.join(protocol_members(protocol))}){hint}")


def _declared(protocol: type, name: str) -> Any:
    for cls in protocol.__mro__:
        if name in cls.__dict__:
            return cls.__dict__[name]
    return None


def _title(protocol: type) -> str:
    """``DemonstrationLearner`` -> ``demonstration learner``."""
    out = []
    for ch in protocol.__name__:
        if ch.isupper() and out:
            out.append(" ")
        out.append(ch.lower())
    return "".join(out)


def call(plugin: Any, method: str, *args: Any, key: str, expect: type | None = None, **kwargs: Any) -> Any:
    """``plugin.method(*args, **kwargs)``; when it raises, or returns something that is not an ``expect``, one
    :class:`~forcelfd.errors.PluginError` that names the config key, the plugin's registered name and class, the
    method and what went wrong, e.g. ``learner (nan_out: my_pkg.NanOut).generate(): pose: non-finite value ...``."""
    try:
        out = getattr(plugin, method)(*args, **kwargs)
    except (KeyboardInterrupt, SystemExit, ConfigError):
        raise
    except Exception as exc:  # noqa: BLE001 -- the plugin's own error, with who raised it
        raise PluginError(f"{_who(plugin, key)}.{method}(): {type(exc).__name__}: {exc} (the plugin's error: "
                          f"change {key}=... or its parameters {key}.*)") from exc
    if expect is not None and not isinstance(out, expect):
        raise PluginError(f"{_who(plugin, key)}.{method}() returned a {type(out).__module__}."
                          f"{type(out).__qualname__}, expected a {expect.__module__}.{expect.__qualname__}")
    return out


def _who(plugin: Any, key: str) -> str:
    """``key (name: module.Class)``: the plugin as a config key, its registered name and its class."""
    from forcelfd import registry

    cls = type(plugin)
    name = next((s.name for s in registry.specs() if s.target is cls), cls.__name__)
    return f"{key} ({name}: {cls.__module__}.{cls.__qualname__})"
