"""The papers as written, as presets: conf/experiment/cup_water_paper.yaml, pickplace_paper.yaml and
conf/learner/hebbian_paper.yaml compose on top of their experiments and run end to end (reduced)."""

import pytest

from forcelfd.runner import run_experiment

# pickplace's reduced run (tests/experiments/test_pickplace.py)
SMALL_PICKPLACE = ["sensor.image_size_px=48", "sensor.calib_duration_s=8", "sensor.oracle=false",
                   "experiment.n_demos=2", "experiment.figures=false"]


def test_cup_water_paper_changes_only_the_departures(compose):
    paper, default = compose(["+experiment=cup_water_paper"]), compose(["+experiment=cup_water"])
    assert paper.experiment.name == "cup_water" and paper.sensor.name == "soft_fingertip"
    assert paper.learner.name == "hebbian"
    assert (paper.learner.grip_rule, paper.learner.strain_threshold_v, paper.learner.hold_pickup) == \
        ("sign", 1.5, "learned")
    assert paper.experiment.hold_settle_s == 0.0
    assert paper.robot.hand_hz == 50.0 and paper.robot.grip_lag_compensation is False
    changed = {"learner": {"grip_rule", "strain_threshold_v", "hold_pickup"}, "experiment": {"hold_settle_s"},
               "robot": {"hand_hz", "grip_lag_compensation"}}
    for group in ("learner", "experiment", "robot", "task", "sensor"):
        for key in default[group]:
            if key not in changed.get(group, ()):
                assert paper[group][key] == default[group][key], f"{group}.{key}"
    assert set(paper.learner) == set(default.learner)


def test_pickplace_paper_changes_only_the_departures(compose):
    paper, default = compose(["+experiment=pickplace_paper"]), compose(["+experiment=pickplace"])
    assert paper.experiment.name == "pickplace" and paper.learner.n_components == 4
    assert paper.experiment.tare_s == 0.0 and paper.experiment.demonstrator.transport_m == 0.0
    assert paper.experiment.landing_m == 0.0 and default.experiment.landing_m == 0.005
    for key in default.experiment:
        if key not in ("tare_s", "demonstrator", "landing_m"):
            assert paper.experiment[key] == default.experiment[key], key
    assert paper.learner == default.learner and paper.robot == default.robot
    lin = {"calib_friction": 0.0, "region_grid": 48, "sigma": "diag", "lag_compensation": False}  # nail_gls_paper
    for key in default.sensor:
        assert paper.sensor[key] == lin.get(key, default.sensor[key]), key
    assert all(default.sensor[k] != v for k, v in lin.items())


def test_learner_preset_alone_on_cup_water(compose):
    cfg = compose(["+experiment=cup_water", "learner=hebbian_paper"])
    assert cfg.learner.grip_rule == "sign" and cfg.experiment.hold_settle_s == 4.0


@pytest.mark.slow
def test_cup_water_paper_runs_end_to_end(compose, tmp_path):
    cfg = compose(["+experiment=cup_water_paper", "experiment.figures=false", "experiment.max_trials=3",
                   "task.duration_s=6", "task.water.start_s=2", "task.water.duration_s=1"])
    m = run_experiment(cfg, tmp_path, progress=False)
    assert m["experiment"] == "cup_water" and "error" not in m
    for key in ("success", "trials_to_converge", "lifted", "hold_force_ratio", "slip_mm", "dropped"):
        assert key in m, key
    assert m["learning_trials"] <= 3 and m["lifted"]


@pytest.mark.slow
def test_pickplace_paper_runs_end_to_end(compose, tmp_path):
    m = run_experiment(compose(["+experiment=pickplace_paper", *SMALL_PICKPLACE]), tmp_path, progress=False)
    assert m["experiment"] == "pickplace" and "error" not in m and m["n_components"] == 4
    for key in ("success", "gls_rms_n", "tracking_force_rms_n", "lifted", "placed"):
        assert key in m, key
