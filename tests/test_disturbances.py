"""The scene and its disturbances (forcelfd.scene, forcelfd.disturbances): loads on the object on the lift-off
clock, sensor faults on what controllers see, configs that name what is wrong."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from forcelfd import registry
from forcelfd.errors import ConfigError, PluginNotFoundError
from forcelfd.robot import NO_LOAD, ObjectLoad, Robot
from forcelfd.scene import Disturbance, Scene, WorldState
from forcelfd.task import TaskConfig, task_from_config
from forcelfd.types import ContactState
from helpers import REPO


def _world(hold_t_s, t_s=1.0):
    return WorldState(t_s, hold_t_s, np.array([0.5, 0.0, 0.05, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(6), True)


def _build(node, task=TaskConfig(), seed=0) -> Disturbance:
    d = registry.build("disturbance", node)
    d.reset(task, seed)
    return d


def test_water_mass_ramps_over_the_window_and_impact_peaks_at_the_start():
    pour = _build({"name": "water_pour", "mass_kg": 0.3, "start_s": 12.0, "duration_s": 2.0, "impact_n": 0.3,
                   "jitter": 0.0})
    assert pour.mass_at(11.9) == 0.0
    assert pour.mass_at(13.0) == pytest.approx(0.15)
    assert pour.mass_at(20.0) == pytest.approx(0.3)
    assert pour.impact_at(12.0) == pytest.approx(0.3)
    assert pour.impact_at(13.9) == pytest.approx(0.15, rel=1e-3)
    assert pour.impact_at(11.0) == 0.0 and pour.impact_at(14.5) == 0.0
    assert pour.load(_world(None)) == NO_LOAD  # never lifted: no water
    at = pour.load(_world(12.5))
    (force, point), = at.forces
    assert at.fill_kg == pytest.approx(0.075) and force[2] < 0 and point[2] == pytest.approx(0.05 + 0.05)


def test_a_pour_on_the_trial_clock_starts_at_the_trials_time_and_still_needs_a_lift():
    """clock=trial (Tada et al.'s fig. 9 axis): the water comes at start_s since the trial's start, whatever
    the lift-off's time; an object never lifted still gets none."""
    pour = _build({"name": "water_pour", "mass_kg": 0.2, "start_s": 12.0, "duration_s": 2.0, "clock": "trial",
                   "impact_n": 0.0})
    assert pour.load(_world(hold_t_s=8.0, t_s=13.0)).fill_kg == pytest.approx(0.1)
    assert pour.load(_world(hold_t_s=None, t_s=13.0)) == NO_LOAD
    on_liftoff = _build({"name": "water_pour", "mass_kg": 0.2, "start_s": 12.0, "impact_n": 0.0})
    assert on_liftoff.load(_world(hold_t_s=8.0, t_s=13.0)).fill_kg == 0.0
    assert on_liftoff.load(_world(hold_t_s=13.0, t_s=17.0)).fill_kg == pytest.approx(0.1)
    with pytest.raises(ConfigError, match="clock"):
        registry.build("disturbance", {"name": "water_pour", "clock": "hold"})


def test_the_task_water_is_the_scenes_pour_with_the_tasks_keys():
    task = task_from_config({"water": {"mass_kg": 0.1, "start_s": 1.0, "duration_s": 1.0, "splash_s": 0.3}})
    (pour,) = Scene(task).disturbances
    assert type(pour).__name__ == "WaterPour" and pour.mass_kg == 0.1 and pour.splash_s == 0.3
    assert Scene(TaskConfig()).disturbances == []  # no water, nothing poured


def test_a_tug_rises_holds_and_falls_on_the_hold_clock_and_a_shake_oscillates():
    tug = _build({"name": "tug", "force_n": [0.0, 0.0, -2.0], "start_s": 1.0, "duration_s": 1.0, "rise_s": 0.2})
    z = [(tug.load(_world(t)).forces or (((0, 0, 0.0), None),))[0][0][2] for t in (0.5, 1.1, 1.5, 1.9, 2.5)]
    assert z[0] == 0.0 and -2.0 < z[1] < 0.0 and z[2] == pytest.approx(-2.0) and -2.0 < z[3] < 0.0 and z[4] == 0.0
    shake = _build({"name": "shake", "amplitude_n": 1.5, "axis": [0, 2, 0], "frequency_hz": 4.0, "start_s": 0.0,
                    "duration_s": 1.0})
    y = np.array([shake.load(_world(t)).forces[0][0][1] for t in np.linspace(0.0, 1.0, 101)])
    assert y.max() == pytest.approx(1.5, abs=0.01) and y.min() == pytest.approx(-1.5, abs=0.01)
    with pytest.raises(ConfigError, match=r"shake\.axis: got \[0, 0, 0\]"):
        registry.build("disturbance", {"name": "shake", "axis": [0, 0, 0]})
    with pytest.raises(ConfigError, match=r"tug\.rise_s"):
        registry.build("disturbance", {"name": "tug", "duration_s": 0.1, "rise_s": 0.2})


def test_receptor_faults_dead_stuck_and_nan_from_their_start():
    volts = [np.full(4, float(k)) for k in range(6)]
    for mode, want in (("dead", 0.0), ("stuck", 2.0), ("nan", np.nan)):
        fault = _build({"name": "receptor_fault", "indices": [1, 3], "mode": mode, "start_s": 0.3,
                        "duration_s": 0.15})
        out = [fault.receptors(0.1 * k, v) for k, v in enumerate(volts)]
        np.testing.assert_array_equal(out[2], volts[2])  # before the fault
        for k in (3, 4):  # the fault: receptors 1 and 3 only
            np.testing.assert_array_equal(out[k][[0, 2]], volts[k][[0, 2]])
            np.testing.assert_array_equal(out[k][[1, 3]], [want, want])
        np.testing.assert_array_equal(out[5], volts[5])  # over
    with pytest.raises(ConfigError, match="index 9 out of range for a sensor with 4"):
        _build({"name": "receptor_fault", "indices": [9]}).receptors(0.0, np.zeros(4))


def test_a_force_sensor_fault_hits_one_finger_and_camera_dropouts_repeat_the_last_state():
    left = ContactState(0.1, 2.0, 0.5, 0.0, True, "left")
    right = ContactState(0.1, 2.1, 0.4, 0.0, True, "right")
    fault = _build({"name": "force_sensor_fault", "finger": 1, "mode": "dead"})
    out = fault.contacts(0.1, (left, right))
    assert out[0] is left and out[1].normal_force_n == 0.0 and out[1].finger == "right"
    nan = _build({"name": "force_sensor_fault", "finger": 0, "mode": "nan"}).contacts(0.1, (left, right))
    assert np.isnan(nan[0].normal_force_n)
    with pytest.raises(ConfigError, match="finger: got 2, the robot has 2 fingertips"):
        _build({"name": "force_sensor_fault", "finger": 2}).contacts(0.1, (left, right))
    states = [1, -1, 0] * 200

    def seen(seed):
        cam = _build({"name": "camera_dropout", "drop_fraction": 0.3}, seed=seed)
        return [cam.vision(0.01 * k, s) for k, s in enumerate(states)]

    got = seen(0)
    lost = np.mean([g != s for g, s in zip(got, states)])
    assert 0.15 < lost < 0.3  # 30 % dropped, of which a third repeat the same state by chance
    assert got == seen(0) and got != seen(1)  # seeded


def test_task_disturbances_are_built_by_name_and_a_bad_one_says_where():
    task = task_from_config({"disturbances": [{"name": "tug", "force_n": [0, 0, -1]},
                                              {"name": "camera_dropout"}]})
    assert [type(d).__name__ for d in Scene(task).disturbances] == ["Tug", "CameraDropout"]
    with pytest.raises(PluginNotFoundError, match="tugg"):
        Scene(task_from_config({"disturbances": [{"name": "tugg"}]}))
    with pytest.raises(ConfigError, match=r"task\.disturbances: got \[3\] \(list\), expected list of dict"):
        task_from_config({"disturbances": [3]})
    with pytest.raises(ConfigError, match=r"task\.disturbances\[0\]\.force_n|force_n"):
        Scene(task_from_config({"disturbances": [{"name": "tug", "force_n": [0, 0]}]}))


def test_a_backend_that_cannot_load_the_object_refuses_a_load_but_not_the_empty_one():
    class RealArm(Robot):
        def reset(self, task, seed): ...
        def step(self, command): ...
        def close(self): ...
        def grasp_pose(self, task): ...
        def open_width_m(self, task): ...

    arm = RealArm()
    arm.apply_load(NO_LOAD)
    with pytest.raises(ConfigError, match="cannot apply the scene's loads"):
        arm.apply_load(ObjectLoad(0.1))


def test_no_experiment_config_sets_a_backend_key_and_compare_has_disturbance_conditions(compose):
    for path in sorted((REPO / "conf" / "experiment").glob("*.yaml")):
        node = yaml.safe_load(path.read_text()) or {}
        assert "robot" not in node, f"{path.name} sets robot keys; put them in a robot preset (conf/robot/)"
    from forcelfd.experiments.compare import CompareExperiment
    from forcelfd.runner import RunContext

    for condition, kind in (("tug", "Tug"), ("numb_receptors", "ReceptorFault")):
        cfg = compose(["+experiment=compare", "experiment.cache_dir=null", f"experiment.condition={condition}"])
        exp = registry.build("experiment", cfg.experiment, path="experiment")
        assert isinstance(exp, CompareExperiment)
        task = exp.condition_task(RunContext(cfg=cfg, run_dir=REPO, seed=0, progress_enabled=False))
        assert kind in [type(d).__name__ for d in Scene(task).disturbances]


def test_each_disturbance_config_lists_its_parameters_with_their_defaults():
    names = registry.names("disturbance")
    files = sorted(p.stem for p in (REPO / "conf" / "disturbance").glob("*.yaml"))
    assert files == sorted(names)
    for name in names:
        node = yaml.safe_load((REPO / "conf" / "disturbance" / f"{name}.yaml").read_text())
        assert node.pop("name") == name
        assert node == {p.name: p.default for p in registry.get("disturbance", name).parameters()}, name
        assert list(node) == [p.name for p in registry.get("disturbance", name).parameters()], name
