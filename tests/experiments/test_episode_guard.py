"""The guarded place of the shared episode, from the robot's own sensors (CarryWatch): lifted off once the hand
rose with the fingertips on the cup, set down once the hand is back where it lifted from or the fingers' load
falls (a cup that slid down in the hand lands early)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from forcelfd.engine import Percept
from forcelfd.experiments.episode import CarryWatch


def _percept(t_s, z_m, load_n, touching=True, slip_m_s=0.0):
    finger = SimpleNamespace(in_contact=touching, normal_force_n=2.0, tangential_force_n=0.5 * load_n,
                             slip_velocity_m_s=slip_m_s)
    return Percept(t_s, (finger, finger), np.array([0.5, 0.0, z_m, np.pi, 0.0, 0.0]), 0.06, 2.0, False)


def _carry(watch, heights, loads, descending_from):
    for k, (z, f) in enumerate(zip(heights, loads)):
        watch.update(_percept(0.01 * k, z, f), lifting=k >= 10, descending=k >= descending_from)


def test_lift_off_is_the_hand_rising_with_the_fingertips_on_the_cup():
    watch = CarryWatch(0.01)
    _carry(watch, [0.07] * 10 + [0.07 + 0.001 * k for k in range(10)], [0.0] * 10 + [2.0] * 10, descending_from=99)
    assert watch.liftoff_t_s == 0.01 * 12 and watch.carrying  # 2 mm above the height where the lift started
    untouched = CarryWatch(0.01)
    for k in range(20):
        untouched.update(_percept(0.01 * k, 0.07 + 0.001 * max(k - 10, 0), 0.0, touching=False), k >= 10, False)
    assert untouched.liftoff_t_s is None and not untouched.carrying
    sliding = CarryWatch(0.01)  # the fingers slide up the cup for 5 ticks before it sticks and comes along
    for k in range(25):
        z = 0.07 + 0.001 * max(k - 10, 0)
        sliding.update(_percept(0.01 * k, z, 2.0, slip_m_s=0.01 if k < 17 else 0.0), k >= 10, False)
    assert sliding.liftoff_t_s == 0.01 * 17


def test_set_down_where_it_was_lifted_from_or_when_the_table_takes_the_load_early():
    up, down = [0.07 + 0.002 * k for k in range(20)], [0.11 - 0.0025 * k for k in range(20)]
    heights, loads = [0.07] * 10 + up + down, [0.0] * 10 + [2.0] * 40
    watch = CarryWatch(0.01)
    _carry(watch, heights, loads, descending_from=30)
    first_low = next(k for k in range(30, 50) if heights[k] - 0.07 <= 0.002)  # within 2 mm of where it lifted from
    assert watch.set_down_t_s == 0.01 * first_low
    slid = CarryWatch(0.01)
    loads = [0.0] * 10 + [2.0] * 30 + [0.2] * 10  # landed 20 mm early: the table carries the cup
    _carry(slid, heights, loads, descending_from=30)
    assert 0.40 < slid.set_down_t_s < 0.45 and not slid.carrying
    held = CarryWatch(0.01)
    _carry(held, heights, [0.0] * 10 + [2.0] * 20 + [0.2] * 20, descending_from=99)  # a pull at the top
    assert held.set_down_t_s is None and held.carrying
