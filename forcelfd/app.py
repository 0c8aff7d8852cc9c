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

__all__ = ["config_dir", "experiment_overlays", "mistyped_override", "main"]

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
    if not _asks_hydra(sys.argv[1:]) and not any(a.lstrip("+").startswith("experiment=") for a in sys.argv[1:]):
        print(help_text())  # no experiment: the list of them, and no empty run folder left behind
        sys.exit(2)
    typo = mistyped_override(sys.argv[1:])
    if typo is not None:  # before Hydra's own advice ("use +key=..."), which is the wrong one for a typo
        print(f"forcelfd: {typo}", file=sys.stderr)
        sys.exit(1)
    _hydra_main()


def _asks_hydra(argv: list[str]) -> bool:
    """Whether ``argv`` asks Hydra itself for something (help, the config, info, the version, a shell completion)."""
    return any(a in ("-h", "--help", "--hydra-help", "--version", "-c", "--cfg", "-i", "--info", "-p", "--package",
                     "--shell-completion", "-sc") or a.startswith(("--cfg=", "--info=", "--shell-completion="))
               for a in argv)


def mistyped_override(argv: list[str]) -> str | None:
    """One line for the first ``key=value`` of ``argv`` whose key the composed config does not have but a close one
    (``learner.n_basiss`` -> ``learner.n_basis``), else None. Sweeps (``a=1,2``) and flags are left to Hydra."""
    import difflib

    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException
    from omegaconf import OmegaConf

    parser = OverridesParser.create()
    plain = []
    for arg in argv:
        if arg.startswith("-") or "=" not in arg or arg.split("=", 1)[0].startswith("hydra"):
            continue
        try:
            parsed = parser.parse_override(arg)
        except Exception:  # noqa: BLE001 -- Hydra reports a malformed override itself
            return None
        if not parsed.is_sweep_override():
            plain.append(arg)
    if not any(a.lstrip("+").startswith("experiment=") for a in plain):
        return None

    def composed(overrides):
        GlobalHydra.instance().clear()
        try:
            with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
                return compose("config", overrides=overrides)
        finally:
            GlobalHydra.instance().clear()

    try:
        composed(plain)
        return None
    except ConfigCompositionException as exc:
        text = str(exc) + " " + str(exc.__cause__ or "")
    except Exception:  # noqa: BLE001 -- anything else is Hydra's to report
        return None
    bad = next((a for a in plain if f"Could not override '{a.split('=', 1)[0]}'" in text), None)
    if bad is None:
        return None
    key = bad.split("=", 1)[0]
    parent, _, leaf = key.rpartition(".")
    try:
        node = OmegaConf.select(composed([a for a in plain if a != bad]), parent) if parent else None
    except Exception:  # noqa: BLE001
        return None
    keys = [str(k) for k in node.keys()] if OmegaConf.is_dict(node) else []
    close = difflib.get_close_matches(leaf, keys, n=1, cutoff=0.6)
    if not close:
        return None
    return (f"{key}: no such key; did you mean {parent}.{close[0]}? ({parent} has {', '.join(keys)}; to add a new "
            f"key on purpose: +{bad})")


def _register_search_path() -> None:
    """Make sure Hydra runs the search-path plugin that adds installed plugin packages' ``conf/`` folders.

    Hydra finds plugins by listing the ``hydra_plugins`` folders on ``sys.path``; an editable install of
    forcelfd is not among them, so the plugin is registered here as well (registering it twice is harmless).
    """
    from hydra.core.plugins import Plugins

    from hydra_plugins.forcelfd_searchpath import ForcelfdSearchPathPlugin

    Plugins.instance().register(ForcelfdSearchPathPlugin)
