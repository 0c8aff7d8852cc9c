"""The guarded place of the shared episode: a cup tilted in the hand counts as set down on its rim."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from forcelfd.experiments.episode import set_down
from forcelfd.task import ObjectConfig, TaskConfig


def _obs(z_m: float, pitch_rad: float = 0.0, lifted: bool = True) -> SimpleNamespace:
    return SimpleNamespace(object_pose=np.array([0.5, 0.0, z_m, 0.0, pitch_rad, 0.0]), object_lifted=lifted)


def test_a_cup_back_on_the_table_is_set_down_and_one_held_above_it_is_not():
    task = TaskConfig(object=ObjectConfig(radius_m=0.03, height_m=0.1))
    rest = 0.05
    assert set_down(_obs(rest, lifted=False), task, rest)
    assert not set_down(_obs(rest + 0.02), task, rest)


def test_a_tilted_cup_lands_on_its_rim_while_its_centre_is_still_high():
    task = TaskConfig(object=ObjectConfig(radius_m=0.03, height_m=0.1))
    rest, tilt = 0.05, 0.15
    rim_on_table = 0.05 * math.cos(tilt) + 0.03 * math.sin(tilt)  # centre height with the rim at z = 0
    assert rim_on_table > rest + 0.002  # the backend still reports it lifted
    assert set_down(_obs(rim_on_table, pitch_rad=tilt), task, rest)
    assert not set_down(_obs(rim_on_table + 0.01, pitch_rad=tilt), task, rest)
