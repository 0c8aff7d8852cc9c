"""The plugin registry: plugins by kind and name, built from validated config.

Kinds are plain strings (``"sensor"``, ``"learner"``, ``"robot"``, ``"experiment"``;
more may come). A plugin registers with :func:`register` on a class or factory::

    @register("sensor", "vision")
    @dataclass
    class VisionSensor:
        '''Slip-state camera: +1 lift success, 0 hand stopped, -1 failure.'''
        delay_s: float = param(0.03, ge=0, unit="s")

Its parameters are declared once: either the target is itself a dataclass of
:func:`forcelfd.params.param` fields (built as ``Target(**params)``), or
``register(..., params=Schema)`` names a dataclass and the target is called as
``target(schema_instance)``.

Installed packages register through the entry-point group ``forcelfd.plugins``:
each entry point names a module, and importing it registers its plugins. Discovery
is lazy (first lookup), happens once, and a broken third-party plugin only warns.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.metadata as im
import inspect
import threading
import warnings
from collections.abc import Callable, Mapping
from typing import Any

from forcelfd.errors import ConfigError, DuplicatePluginError, PluginNotFoundError
from forcelfd.params import describe, to_plain, validate

__all__ = ["PluginSpec", "register", "get", "names", "kinds", "specs", "build", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "forcelfd.plugins"
BUILTIN = "built-in"
_OWN_DISTRIBUTION = "forcelfd"


@dataclasses.dataclass(frozen=True)
class PluginSpec:
    """One registered plugin."""

    kind: str
    name: str
    target: Callable[..., Any]
    schema: type | None
    description: str
    source: str

    @property
    def qualname(self) -> str:
        return f"{self.target.__module__}.{self.target.__qualname__}"

    def parameters(self):
        """The declared parameters (:class:`forcelfd.params.ParamInfo`), empty if none."""
        return describe(self.schema) if self.schema is not None else []


_plugins: dict[str, dict[str, PluginSpec]] = {}
_lock = threading.RLock()
_discovered = False
_loading_source: list[str] = []


def _first_line(doc: str | None) -> str:
    doc = inspect.cleandoc(doc or "")
    return doc.splitlines()[0].strip() if doc else ""


def register(kind: str, name: str, *, params: type | None = None,
             description: str | None = None) -> Callable[[Any], Any]:
    """Register the decorated class or factory as plugin ``name`` of ``kind``.

    Parameters
    ----------
    kind, name : str
        Plugin kind (``"sensor"``, ...) and its short name (``"nail_gls"``).
    params : dataclass type, optional
        Parameter schema when the target is not itself a dataclass; the target is
        then called with the validated schema instance.
    description : str, optional
        One line for listings; defaults to the first line of the docstring.
    """
    if not (isinstance(kind, str) and kind.isidentifier()):
        raise ValueError(f"plugin kind must be an identifier string, got {kind!r}")
    if not (isinstance(name, str) and name and name.replace("-", "_").isidentifier()):
        raise ValueError(f"plugin name must be a short identifier, got {name!r}")
    if params is not None and not dataclasses.is_dataclass(params):
        raise TypeError(f"params of plugin {kind}/{name} must be a dataclass type, got {params!r}")

    def decorator(target: Any) -> Any:
        schema = params
        if schema is None and isinstance(target, type) and dataclasses.is_dataclass(target):
            schema = target
        spec = PluginSpec(kind, name, target, schema,
                          description if description is not None else _first_line(target.__doc__),
                          _loading_source[-1] if _loading_source else BUILTIN)
        with _lock:
            known = _plugins.setdefault(kind, {})
            old = known.get(name)
            if old is not None and old.qualname != spec.qualname:
                raise DuplicatePluginError(
                    f"{kind} plugin {name!r} is registered twice: by {old.qualname} ({old.source}) "
                    f"and by {spec.qualname} ({spec.source})")
            known[name] = spec
        return target

    return decorator


def unregister(kind: str, name: str) -> None:
    """Remove a plugin (for tests and interactive sessions)."""
    with _lock:
        _plugins.get(kind, {}).pop(name, None)


def discover() -> None:
    """Import every ``forcelfd.plugins`` entry point once; broken ones warn, naming their package."""
    global _discovered
    with _lock:
        if _discovered:
            return
        _discovered = True
        for ep in sorted(im.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            dist = getattr(ep.dist, "name", None) or "unknown distribution"
            source = BUILTIN if dist.replace("_", "-").lower() == _OWN_DISTRIBUTION else dist
            _loading_source.append(source)
            try:
                ep.load()
            except Exception as exc:  # a third-party bug must not take the app down
                warnings.warn(f"forcelfd: plugin entry point {ep.name!r} ({ep.value}) of package "
                              f"{dist!r} failed to load and was skipped: {type(exc).__name__}: {exc}",
                              RuntimeWarning, stacklevel=2)
            finally:
                _loading_source.pop()


def kinds() -> list[str]:
    """Registered plugin kinds, sorted."""
    discover()
    return sorted(k for k, v in _plugins.items() if v)


def names(kind: str) -> list[str]:
    """Registered plugin names of ``kind``, sorted."""
    discover()
    return sorted(_plugins.get(kind, {}))


def specs(kind: str | None = None) -> list[PluginSpec]:
    """All registered plugins (of one kind if given), sorted by kind then name."""
    discover()
    return [s for k in sorted(_plugins) if kind in (None, k) for _, s in sorted(_plugins[k].items())]


def get(kind: str, name: str) -> PluginSpec:
    """The plugin ``name`` of ``kind``; unknown names fail listing the known ones."""
    discover()
    known = _plugins.get(kind, {})
    if name not in known:
        close = difflib.get_close_matches(str(name), list(known), n=1)
        did = f" Did you mean {close[0]!r}?" if close else ""
        listed = ", ".join(sorted(known)) or "(none registered)"
        raise PluginNotFoundError(f"unknown {kind} plugin {name!r}.{did} Known {kind} plugins: {listed}.")
    return known[name]


def build(kind: str, node: Mapping[str, Any] | Any, *, path: str | None = None) -> Any:
    """Build plugin ``node["name"]`` of ``kind`` from a config node, validating its parameters.

    ``node`` is a mapping (or OmegaConf node) holding ``name`` and the plugin's
    parameters. Errors name the config path (``path``, default the kind).
    """
    path = path or kind
    values = to_plain(node)
    if not isinstance(values, Mapping) or "name" not in values:
        raise ConfigError(f"{path}: expected a config node with a 'name' key naming a {kind} plugin, "
                          f"got {values!r}")
    values = dict(values)
    spec = get(kind, values.pop("name"))
    if spec.schema is None:
        if values:
            raise ConfigError(f"{path}.{next(iter(values))}: unknown parameter. "
                              f"{kind} plugin {spec.name!r} takes no parameters.")
        return spec.target()
    validated = validate(spec.schema, values, path=path)
    return validated if spec.target is spec.schema else spec.target(validated)
