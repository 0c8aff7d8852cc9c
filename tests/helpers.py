"""Helpers the tests share: the repository root and a subprocess runner (import with ``from helpers import``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_cli(args, cwd=None, env=None, timeout=300):
    """Run ``python <args>`` in a subprocess; returns CompletedProcess with text output."""
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=full_env, capture_output=True, text=True,
                          timeout=timeout)


REDUCED_NAIL = ["sensor.image_size_px=48", "sensor.calib_duration_s=8", "sensor.oracle=false"]
"""The nail camera's own reduced run (conf/sensor/nail_gls_quick.yaml's values), for fast pickplace runs."""


_COMPOSED: dict[tuple[str, ...], object] = {}
"""The configs :func:`compose_config` made in this test process, by overrides (without the Hydra node): a
composition takes about 0.15 s, and a fifth of the suite's are repeats (``+experiment=pickplace`` six times)."""


def compose_config(overrides=(), return_hydra_config=False):
    """The project's config composed with Hydra's compose API from ``overrides``; each call gets its own copy (a
    repeat of an earlier composition in this process is copied from it)."""
    import copy

    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir

    key = tuple(overrides)
    if not return_hydra_config and key in _COMPOSED:
        return copy.deepcopy(_COMPOSED[key])
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides), return_hydra_config=return_hydra_config)
    GlobalHydra.instance().clear()
    if not return_hydra_config:
        _COMPOSED[key] = copy.deepcopy(cfg)
    return cfg


def config_runner(tmp_path_factory, base: list[str]):
    """``run(overrides, name) -> (metrics, run folder)``: the project's config composed from ``base +
    overrides`` and run into a fresh folder ``name`` (for module-scoped fixtures)."""
    from forcelfd.runner import run_experiment

    def run(overrides, name):
        cfg = compose_config([*base, *overrides])
        out = tmp_path_factory.mktemp(name)
        return run_experiment(cfg, out, progress=False), out

    return run


def load_bench(monkeypatch, script: str):
    """``bench/<script>.py`` as a module, with one BLAS/OpenMP thread and ``bench/`` on ``sys.path`` (for its
    shared helpers) only while the test runs."""
    import importlib.util

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    monkeypatch.syspath_prepend(str(REPO / "bench"))
    spec = importlib.util.spec_from_file_location(f"bench_{script}", REPO / "bench" / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


COMBINED_SMALL = ["+experiment=combined", *REDUCED_NAIL, "experiment.pickplace.n_demos=2"]
"""The combined experiment's reduced run (tests/experiments/test_combined.py; test_determinism.py repeats it)."""

COMPARE_HEBBIAN = ["+experiment=compare", "experiment.cache_dir=null", "experiment.policy=hebbian",
                   "experiment.condition=nominal", "seed=0"]
"""One job of the compare sweep, the Hebbian baseline (tests/experiments/test_compare.py; test_determinism.py
repeats it)."""
