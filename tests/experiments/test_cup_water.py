"""The cup_water experiment (Tada et al. end to end) on the PyBullet Panda."""

import json

import pytest

from forcelfd.io import load_arrays
from forcelfd.runner import RunFailed, run_experiment

TARGETS = "trials <= 5, hold force 1.0-1.3x m g / (2 mu) before and after the water, no drop, slip < 3 mm"


def run(compose, tmp_path, *overrides):
    cfg = compose(["+experiment=cup_water", *overrides])
    return run_experiment(cfg, tmp_path, progress=False)


def assert_targets(m):
    assert m["trials_to_converge"] is not None and m["trials_to_converge"] <= 5  # the paper: five trials
    assert 1.0 <= m["hold_force_n"] / m["min_hold_force_n"] <= 1.3
    assert 1.0 <= m["hold_force_after_water_n"] / m["min_hold_force_after_water_n"] <= 1.3
    assert not m["dropped"] and m["slip_mm"] < 3.0
    # faster than the human grip reflex of about 70 ms (Johansson & Westling 1987: 74 +/- 9 ms)
    assert m["slip_reaction_ms"] is None or m["slip_reaction_ms"] < 60.0
    assert m["success"] is True


@pytest.mark.slow
def test_default_cup_learns_its_minimum_grip_and_tracks_the_water(compose, tmp_path):
    m = run(compose, tmp_path)
    assert_targets(m)
    # after learning, the grip follows the heavier cup from touch alone
    assert m["hold_force_after_water_n"] > m["hold_force_n"] * 1.2
    assert json.loads((tmp_path / "metrics.json").read_text())["experiment"] == "cup_water"
    for fig in ("fig7_receptor_outputs", "fig8_learning", "fig9_after_learning"):
        assert (tmp_path / "figures" / f"{fig}.png").stat().st_size > 10_000
    learning, meta = load_arrays(tmp_path / "data" / "learning.npz", "cup_water_learning")
    hold, _ = load_arrays(tmp_path / "data" / "hold.npz", "cup_water_hold")
    assert len(meta["receptors"]) == 24 and meta["selected_strain"] and len(meta["selected_pvdf"]) == 1
    assert learning["trial0.volts"].shape[1] == 24 and hold["w_s"].shape[1] == len(meta["selected_strain"])


@pytest.mark.slow
def test_heavier_slippery_cup_with_more_water_without_retuning(compose, tmp_path):
    m = run(compose, tmp_path, "task.object.mass_kg=0.3", "task.object.lateral_friction=0.4",
            "task.water.mass_kg=0.2", "experiment.figures=false")
    assert_targets(m)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known limit: a 0.1 kg cup slides more than 3 mm while its grip chatters "
                                       "at the slip limit during the pour")
def test_light_cup_slip_stays_below_3_mm(compose, tmp_path):
    m = run(compose, tmp_path, "task.object.mass_kg=0.1", "task.object.lateral_friction=1.0",
            "task.water.mass_kg=0.1", "experiment.figures=false")
    assert m["slip_mm"] < 3.0


def test_needs_a_hebbian_learner_and_a_camera(compose, tmp_path):
    with pytest.raises(RunFailed, match="learner must be a Hebbian grasp learner"):
        run(compose, tmp_path, "learner=gmm_gmr")
    with pytest.raises(RunFailed, match=r"experiment\.vision: SoftFingertip cannot read a robot observation"):
        run(compose, tmp_path, "experiment.vision={name: soft_fingertip}")


def test_overlay_lists_every_parameter_with_its_default(compose):
    import yaml

    from conftest import REPO
    from forcelfd import registry

    conf = yaml.safe_load((REPO / "conf/experiment/cup_water.yaml").read_text())
    assert conf["defaults"] == [{"override /sensor": "soft_fingertip"}, {"override /learner": "hebbian"}]
    exp = dict(conf["experiment"])
    assert exp.pop("name") == "cup_water"
    assert exp == {p.name: p.default for p in registry.get("experiment", "cup_water").parameters()}
    cfg = compose(["+experiment=cup_water"])
    assert cfg.sensor.name == "soft_fingertip" and cfg.learner.name == "hebbian"
    assert cfg.task.water.mass_kg == 0.1 and cfg.task.water.start_s == 12.0 and cfg.task.water.duration_s == 2.0
