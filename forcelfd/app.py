"""The Hydra application behind ``python -m forcelfd`` and the ``forcelfd`` console script."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from forcelfd import registry
from forcelfd.errors import ConfigError
from forcelfd.runner import RunFailed, completed_run, run_experiment

__all__ = ["config_dir", "experiment_overlays", "main"]

log = logging.getLogger("forcelfd")


def config_dir() -> Path:
    """The folder of the Hydra configs: inside the installed package, or ``conf/`` of a source checkout."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "conf", here.parent / "conf"):
        if (candidate / "config.yaml").is_file():
            return candidate
    raise RuntimeError(f"forcelfd: the Hydra configs are missing (looked in {here / 'conf'} and "
                       f"{here.parent / 'conf'}); reinstall forcelfd")


def experiment_overlays() -> list[str]:
    """Names of the experiment overlays ``conf/experiment/NAME.yaml``."""
    return sorted(p.stem for p in (config_dir() / "experiment").glob("*.yaml"))


def help_text() -> str:
    names = experiment_overlays()
    return "\n".join([
        "forcelfd: teach robots how hard to grip.",
        "",
        "Choose an experiment with +experiment=NAME. Available experiments: " + ", ".join(names) + ".",
        "",
        "  python -m forcelfd +experiment=pickplace                       run the main job",
        "  python -m forcelfd +experiment=pickplace task.object.mass_kg=0.3 seed=7",
        "  python -m forcelfd -m +experiment=pickplace seed=0,1,2         a sweep (multirun)",
        "  python -m forcelfd +experiment=pickplace --cfg job             show the composed config",
        "  python -m forcelfd --help                                      Hydra's help and config groups",
        "  python -m forcelfd.plugins                                     list installed plugins",
    ])


@hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="config")
def _hydra_main(cfg: DictConfig) -> dict | None:
    if cfg.get("experiment") is None:
        print(help_text())
        sys.exit(2)
    hc = HydraConfig.get()
    if hc.mode == RunMode.MULTIRUN and cfg.get("resume", True):
        done = completed_run(cfg, hc.runtime.output_dir)
        if done is not None:  # a sweep run again into the same folder: this job completed before
            print(f"forcelfd: {hc.runtime.output_dir}: completed before with this config, skipped (resume=false "
                  f"runs it again)", flush=True)
            return done
    try:
        return run_experiment(cfg, hc.runtime.output_dir, progress=True)
    except (RunFailed, ConfigError) as exc:  # ConfigError: a bad value caught before the run started
        print(f"\nforcelfd: {exc}", file=sys.stderr, flush=True)
        if hc.mode == RunMode.MULTIRUN:  # keep the sweep going; this job's metrics.json says it failed
            return None
        sys.exit(1)


def main() -> None:
    """Console entry point."""
    registry.discover()
    _register_search_path()
    _hydra_main()


def _register_search_path() -> None:
    """Make sure Hydra runs the search-path plugin that adds installed plugin packages' ``conf/`` folders.

    Hydra finds plugins by listing the ``hydra_plugins`` folders on ``sys.path``; an editable install of
    forcelfd is not among them, so the plugin is registered here as well (registering it twice is harmless).
    """
    from hydra.core.plugins import Plugins

    from hydra_plugins.forcelfd_searchpath import ForcelfdSearchPathPlugin

    Plugins.instance().register(ForcelfdSearchPathPlugin)
