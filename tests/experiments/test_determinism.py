"""Determinism: an experiment run twice with the same seed gives the same metrics (wall times aside); the second
run hides the simulator's truth from every controller (helpers.truth_hidden: a controller that reads it fails), so
the same metrics also show that no controller decides from the truth.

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
    return {k: v for k, v in metrics.items() if not k.endswith("wall_s") and k != "config_sha256"}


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
    second, _ = fresh_run([*overrides, *(["experiment.figures=false"] if name == "combined" else [])], "b",
                          hide_truth=True)
    assert timeless(first) == timeless(second)


def test_a_controller_that_reads_the_truth_is_caught():
    """The guard of the repeats above is live: a controller that reads the object's pose fails the run, one that
    reads its percept runs."""
    from forcelfd import registry
    from forcelfd.engine import Engine
    from forcelfd.robot import RobotCommand
    from forcelfd.task import TaskConfig
    from helpers import TruthRead, truth_hidden

    class Still:
        name = "still"

        def __init__(self, engine, peek):
            self.engine, self.peek, self.n = engine, peek, 0

        def command(self, percept):
            self.n += 1
            return None if self.n > 3 else RobotCommand(pose=percept.ee_pose, open_width_m=0.08)

        def observe(self, percept):
            if self.peek:
                self.engine.last.obs.object_pose  # the truth, through the engine's last tick

    with registry.build("robot", {"name": "panda"}) as robot, truth_hidden():
        engine = Engine(robot)
        engine.reset(TaskConfig(), 0)
        assert engine.run(Still(engine, peek=False)).t_s == pytest.approx(0.03)
        with pytest.raises(TruthRead, match="RobotObservation.object_pose"):
            engine.run(Still(engine, peek=True))
