"""Exceptions of forcelfd.

Every error a user can cause (bad config, bad file, bad array) derives from
:class:`ForcelfdError`, so the command line can print it as one clear paragraph
instead of a traceback. They also derive from the matching builtin (``ValueError``,
``KeyError``) so library users can catch them the usual way.
"""

from __future__ import annotations


class ForcelfdError(Exception):
    """Base class of the errors forcelfd raises for bad input."""


class ConfigError(ForcelfdError, ValueError):
    """A config node, parameter or value is wrong (names the key, value and what was expected)."""


class PluginNotFoundError(ConfigError, LookupError):
    """No plugin of that kind and name is registered (lists the known names)."""


class DuplicatePluginError(ForcelfdError, ValueError):
    """Two plugins registered under the same kind and name."""


class FileFormatError(ForcelfdError, ValueError):
    """A file is missing, corrupt, truncated, foreign or of a newer schema (names the file)."""


class DataError(ForcelfdError, ValueError):
    """An array has the wrong shape, dtype or non-finite values (names the field)."""


class PluginError(ForcelfdError, RuntimeError):
    """A plugin's method raised or returned something unusable (names the plugin, its class, the method and the
    config key to change)."""
