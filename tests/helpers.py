"""Helpers the tests share: the repository root and a subprocess runner (import with ``from helpers import``)."""

from __future__ import annotations

import contextlib
import functools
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
"""The configs :func:`compose_config` composed in this test process, by their config-group overrides: a Hydra
composition takes about 0.15 s, and most of the suite's differ from an earlier one only in plain values."""


@functools.cache
def _override_parser():
    """Hydra's override parser, made once (about 0.1 ms each)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create()


@functools.cache
def _config_groups() -> frozenset[str]:
    """The project's top-level config groups (the folders of ``conf/``), read once."""
    from forcelfd.app import config_dir

    return frozenset(p.name for p in config_dir().iterdir() if p.is_dir())


def _plain_value(override: str):
    """``(key, value)`` of a plain value override (``a.b=1``, ``seed=3``: no ``+``/``~`` prefix, not a config
    group, not ``hydra``'s own, not a sweep), parsed as Hydra parses it; None for any other override."""
    if override[:1] in "+~" or "=" not in override:
        return None
    key = override.split("=", 1)[0]
    if key.split(".")[0] == "hydra" or "/" in key or "@" in key or key in _config_groups():
        return None
    try:
        parsed = _override_parser().parse_override(override)
    except Exception:  # noqa: BLE001 -- Hydra's own composition raises its own error for it
        return None
    return None if parsed.is_sweep_override() else (parsed.key_or_group, parsed.value())


def hydra_compose(overrides, return_hydra_config=False):
    """The project's config composed by Hydra's compose API from ``overrides``, uncached."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides), return_hydra_config=return_hydra_config)
    GlobalHydra.instance().clear()
    return cfg


def compose_config(overrides=(), return_hydra_config=False):
    """The project's config composed with Hydra's compose API from ``overrides``; each call gets its own copy.

    Hydra composes the config-group overrides once per process (cached); the plain value overrides are then set
    on a copy as Hydra itself sets them after composing (``OmegaConf.update`` with ``merge=True``, values parsed
    by Hydra's override parser). Anything else, or an override that fails there, goes through a whole Hydra
    composition, so its errors are Hydra's (tests/test_helpers.py compares both ways)."""
    import copy

    from omegaconf import OmegaConf

    if return_hydra_config:
        return hydra_compose(overrides, True)
    plain = [_plain_value(o) for o in overrides]
    groups = tuple(o for o, v in zip(overrides, plain) if v is None)
    if groups not in _COMPOSED:
        _COMPOSED[groups] = hydra_compose(groups, False)
    cfg = copy.deepcopy(_COMPOSED[groups])
    try:
        for key, value in (v for v in plain if v is not None):
            OmegaConf.update(cfg, key, value, merge=True)
    except Exception:  # noqa: BLE001 -- Hydra's own composition raises its own error for it
        return hydra_compose(overrides, False)
    return cfg


def config_runner(tmp_path_factory, base: list[str], reuse: bool = False):
    """``run(overrides, name, hide_truth=False) -> (metrics, run folder)``: the project's config composed from
    ``base + overrides`` and run into a fresh folder ``name`` (for module-scoped fixtures); ``hide_truth``: inside
    :func:`truth_hidden`. ``reuse``: each name is run once, later calls with it return that run (for tests of one
    module that judge the same run)."""
    from forcelfd.runner import run_experiment

    done = {}

    def run(overrides, name, hide_truth=False):
        if reuse and name in done:
            return done[name]
        cfg = compose_config([*base, *overrides])
        out = tmp_path_factory.mktemp(name)
        with truth_hidden() if hide_truth else contextlib.nullcontext():
            done[name] = run_experiment(cfg, out, progress=False), out
        return done[name]

    return run


TRUTH = frozenset({"object_pose", "object_velocity_m_s", "object_mass_kg", "object_lifted", "liftoff_t_s",
                   "true_contacts", "felt_contacts", "scene", "sense", "gripper_wrench", "object_pose0",
                   "disturbances"})
"""What a controller must never read: the simulator's truth, on observations, robots, the engine and the scene."""


class TruthRead(AssertionError):
    """A controller read the simulator's truth."""


@contextlib.contextmanager
def truth_hidden():
    """Every controller the engine runs (its ``command`` and ``observe``, and what they call: grip policies,
    learners, the trajectory clock) runs with the simulator's truth hidden: reading a name of :data:`TRUTH` on a
    robot observation, a robot backend, the engine or the scene raises :class:`TruthRead`. Outside the
    controllers (the engine's own tick, the sensor models, the judge) the truth reads as always."""
    from unittest import mock

    from forcelfd.engine import Engine
    from forcelfd.robot import Robot, RobotObservation
    from forcelfd.scene import Scene

    active = [False]
    run = Engine.run

    def guarded(fn):
        def call(*args, **kwargs):
            active[0] = True
            try:
                return fn(*args, **kwargs)
            finally:
                active[0] = False
        return call

    def hidden_run(self, controller, **kwargs):
        wrapped = _Guarded(controller, guarded)
        return run(self, wrapped, **kwargs)

    def getattribute(base):
        def get(obj, name):
            if active[0] and name in TRUTH:
                raise TruthRead(f"a controller read {type(obj).__name__}.{name}: simulator truth")
            return base(obj, name)
        return get

    patches = [mock.patch.object(Engine, "run", hidden_run)]
    for cls in (RobotObservation, Robot, Engine, Scene):
        patches.append(mock.patch.object(cls, "__getattribute__", getattribute(cls.__getattribute__)))
    with contextlib.ExitStack() as stack:
        for patch in patches:
            stack.enter_context(patch)
        yield


class _Guarded:
    """A controller whose ``command``, ``observe`` and ``extras`` run guarded (:func:`truth_hidden`)."""

    def __init__(self, controller, guarded):
        self.name = controller.name
        self.command = guarded(controller.command)
        for hook in ("observe", "extras"):
            if hasattr(controller, hook):
                setattr(self, hook, guarded(getattr(controller, hook)))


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


PICKPLACE_SMALL = ["+experiment=pickplace", *REDUCED_NAIL, "experiment.n_demos=2"]
"""The pickplace experiment's reduced run (tests/experiments/test_pickplace.py; tests/test_objects.py carries the
bottle with it)."""

COMBINED_SMALL = ["+experiment=combined", *REDUCED_NAIL, "experiment.pickplace.n_demos=2"]
"""The combined experiment's reduced run (tests/experiments/test_combined.py; test_determinism.py repeats it)."""

COMPARE_HEBBIAN = ["+experiment=compare", "experiment.cache_dir=null", "experiment.policy=hebbian",
                   "experiment.condition=nominal", "seed=0", "experiment.pickplace.n_demos=2", "sensor=flexiforce"]
"""One job of the compare sweep, the Hebbian baseline (tests/experiments/test_compare.py; test_determinism.py
repeats it), from two demonstrations measured by the thin-film sensor instead of three by the nail camera: the
Hebbian grip uses only their motion."""


@contextlib.contextmanager
def nan_learner(name: str = "nan_out"):
    """A demonstration learner registered as ``name`` while the block runs, whose trajectory is NaN (for the tests
    of what a plugin's bad output reports)."""
    import dataclasses

    import numpy as np

    from forcelfd import registry
    from forcelfd.types import Trajectory

    @registry.register("learner", name)
    @dataclasses.dataclass
    class NanOut:
        """A learner whose trajectory is NaN."""

        def fit(self, demos):
            return self

        def generate(self, t_s=None):
            t = np.linspace(0.0, 6.0, 50)
            return Trajectory(t, np.full((50, 6), np.nan), np.zeros((50, 3)))

    try:
        yield NanOut
    finally:
        registry.unregister("learner", name)
