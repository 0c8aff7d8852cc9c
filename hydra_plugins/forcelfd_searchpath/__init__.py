"""Hydra search-path plugin: config groups shipped by third-party forcelfd plugins.

A package that registers plugins through the ``forcelfd.plugins`` entry point may
ship a ``conf/`` folder next to its module (``my_pkg/conf/sensor/my_sensor.yaml``);
this adds it to Hydra's search path so ``sensor=my_sensor`` works. The module is
located without importing it.
"""

from __future__ import annotations

import importlib.metadata as im
import importlib.util
from pathlib import Path

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


def _plugin_conf_dirs() -> list[Path]:
    dirs = []
    for ep in im.entry_points(group="forcelfd.plugins"):
        if getattr(ep.dist, "name", "") == "forcelfd":
            continue
        try:
            spec = importlib.util.find_spec(ep.module.split(".")[0])
        except (ImportError, ValueError):
            continue
        if spec is None:
            continue
        roots = list(spec.submodule_search_locations or []) or ([str(Path(spec.origin).parent)] if spec.origin else [])
        dirs += [Path(r) / "conf" for r in roots if (Path(r) / "conf").is_dir()]
    return dirs


class ForcelfdSearchPathPlugin(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        known = {element.path for element in search_path.get_path()}
        for d in dict.fromkeys(_plugin_conf_dirs()):  # once each, though the plugin may be registered twice
            path = f"file://{d}"
            if path not in known:
                search_path.append(provider="forcelfd-plugin", path=path)
                known.add(path)
