"""Determinism: an experiment run twice with the same seed gives the same metrics (wall times aside)."""

import pytest

from forcelfd.runner import run_experiment

REDUCED = {
    "cup_water": ["task.duration_s=4", "task.water.start_s=1", "task.water.duration_s=1", "experiment.figures=false"],
    "combined": ["sensor.image_size_px=48", "sensor.calib_duration_s=8", "sensor.oracle=false", "experiment.pickplace.n_demos=2",
                 "experiment.figures=false", "task.duration_s=3", "task.water.start_s=1", "task.water.duration_s=1"],
    "check": [],
}
# one job of the compare sweep (its Hydra multirun runs many such jobs), a baseline policy this time
REDUCED["compare"] = [*REDUCED["combined"], "experiment.policy=hebbian", "experiment.condition=random",
                      "experiment.cache_dir=null"]


def _run(overrides, out):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from forcelfd.app import config_dir

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("config", overrides=overrides)
    finally:
        GlobalHydra.instance().clear()
    metrics = run_experiment(cfg, out, progress=False)
    return {k: v for k, v in metrics.items() if not k.endswith("wall_s")}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REDUCED))
def test_same_seed_same_metrics(tmp_path, name):
    overrides = [f"+experiment={name}", "seed=5", *REDUCED[name]]
    first = _run(overrides, tmp_path / "a")
    second = _run(overrides, tmp_path / "b")
    assert first == second
