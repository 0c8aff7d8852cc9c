"""The lift-with-water figure (forcelfd.plots.robot) from a real panda run."""

from __future__ import annotations

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.errors import DataError
from forcelfd.plots.robot import lift_with_water_figure
from forcelfd.task import ObjectConfig, TaskConfig, WaterConfig


def test_figure_of_a_lift_with_water(tmp_path):
    task = TaskConfig(duration_s=2.0, object=ObjectConfig(mass_kg=0.2, lateral_friction=0.7),
                      water=WaterConfig(mass_kg=0.2, start_s=0.5, duration_s=1.0, impact_n=0.3))
    with registry.build("robot", {"name": "panda", "start": "around"}) as robot:
        log = robot.grasp_and_lift(task, 0, grip_force_n=2.2, lift_s=0.5, settle_s=0.2, hold_s=2.0)
    lo = log.liftoff_t_s
    fig = lift_with_water_figure(log.t_s, log.grip_force_des_n, log.normal_n.mean(axis=1), log.slip_velocity_m_s,
                                 log.cup_z_m, object_mass_kg=log.object_mass_kg, friction=0.7,
                                 pour_s=(lo + 0.5, lo + 1.5), liftoff_t_s=lo, ee_z_m=log.ee_z_m)
    force_ax, slip_ax, z_ax = fig.axes[:3]
    assert [ln.get_label() for ln in force_ax.get_lines()][:3] == ["measured", "desired", "slip limit m·g/(2μ)"]
    np.testing.assert_allclose(z_ax.get_lines()[0].get_ydata(), log.cup_z_m * 1e3)
    # the water shows: the slip limit rises with the poured mass and the grip of 2.2 N falls below it
    limit = force_ax.get_lines()[2].get_ydata()
    assert limit[-1] > 2.2 > limit[0]
    assert slip_ax.get_lines()[0].get_ydata().max() > 1.0  # mm/s: the cup slipped
    fig.savefig(tmp_path / "lift.png")
    assert (tmp_path / "lift.png").stat().st_size > 10_000


def test_figure_rejects_mismatched_series():
    t = np.linspace(0, 1, 10)
    with pytest.raises(DataError, match="grip_force_meas_n"):
        lift_with_water_figure(t, np.ones(10), np.ones(9), np.zeros(10), np.zeros(10))
