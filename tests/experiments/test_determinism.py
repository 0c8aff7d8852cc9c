"""Determinism: an experiment run twice with the same seed gives the same metrics (wall times aside).

Where another test already makes a run of the experiment (tests/experiments/test_combined.py's reduced run,
test_compare.py's Hebbian baseline job), the first run is that one (conftest's ``shared_run``, in the same xdist
group) and this test makes the second, independent one: still two runs of one config compared, one run fewer."""

import pytest

from helpers import COMBINED_SMALL, COMPARE_HEBBIAN, config_runner

# (overrides, xdist group of the tests sharing the first run, or None: both runs made here)
CASES = {
    "check": (["+experiment=check", "seed=5"], None),
    "cup_water": (["+experiment=cup_water", "seed=5", "task.duration_s=4", "task.water.start_s=1",
                   "task.water.duration_s=1", "experiment.figures=false"], None),
    # test_combined.py's SMALL: the nail camera's own reduced run and two demonstrations
    "combined": (COMBINED_SMALL, "combined_small"),
    # one job of the compare sweep (its Hydra multirun runs many such jobs), a baseline policy this time:
    # test_compare.py's Hebbian baseline
    "compare": (COMPARE_HEBBIAN, "compare_hebbian"),
}


def timeless(metrics):
    return {k: v for k, v in metrics.items() if not k.endswith("wall_s")}


@pytest.fixture(scope="module")
def fresh_run(tmp_path_factory):
    return config_runner(tmp_path_factory, [])


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.xdist_group(g)] if g else [])
                                  for n, (_, g) in sorted(CASES.items())])
def test_same_seed_same_metrics(shared_run, fresh_run, name):
    overrides, group = CASES[name]
    first = shared_run(overrides)[0] if group else fresh_run(overrides, "a")[0]
    # the repeat draws no figures (which change no metric: tests/experiments/test_pickplace.py shows it too)
    second, _ = fresh_run([*overrides, *(["experiment.figures=false"] if name == "combined" else [])], "b")
    assert timeless(first) == timeless(second)
