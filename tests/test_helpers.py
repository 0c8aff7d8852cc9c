"""The tests' own composition helper gives what Hydra's compose gives, and Hydra's errors."""

from __future__ import annotations

import pytest
from hydra.errors import HydraException
from omegaconf import OmegaConf

from helpers import hydra_compose, compose_config

CASES = [
    ["+experiment=pickplace"],
    ["+experiment=pickplace", "seed=3", "sensor=nail_gls_quick", "sensor.image_size_px=40", "task.duration_s=2.5"],
    ["+experiment=cup_water", "task.water.mass_kg=0.2", "experiment.max_trials=7", "robot.cup_xy_m=[0.5,0.1]"],
    ["+experiment=compare", "experiment.cache_dir=null", "experiment.policy=hebbian", "learner=gmm_gmr6",
     "+task.object.colour=red", "experiment.figures=false"],
]


@pytest.mark.parametrize("overrides", CASES, ids=lambda o: o[0].split("=")[1])
def test_values_set_on_a_cached_composition_equal_hydras_composition(overrides):
    fast, slow = compose_config(overrides), hydra_compose(overrides, False)
    assert OmegaConf.to_container(fast) == OmegaConf.to_container(slow)
    assert OmegaConf.is_struct(fast) == OmegaConf.is_struct(slow)
    fast.seed = 99  # each call gets its own copy
    assert compose_config(overrides).seed != 99


@pytest.mark.parametrize("bad", ["task.no_such_key=1", "seed=[1"])
def test_a_bad_value_override_fails_as_hydra_fails(bad):
    with pytest.raises(HydraException) as fast:
        compose_config(["+experiment=pickplace", bad])
    with pytest.raises(HydraException) as slow:
        hydra_compose(["+experiment=pickplace", bad], False)
    assert (type(fast.value), str(fast.value)) == (type(slow.value), str(slow.value))
