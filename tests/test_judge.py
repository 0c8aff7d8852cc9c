"""The judge (forcelfd.judge): drops, carry slips and places decided from what happened, and judged again from the
saved execution file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcelfd.errors import DataError, FileFormatError
from forcelfd.judge import DropRule, Execution, judge_drop, judge_file, judge_place, main
from forcelfd.task import TaskConfig
from forcelfd.types import Trajectory

TASK = TaskConfig()
REST_Z = 0.5 * TASK.object.height_m


def _execution(ee_z, obj_z, in_contact, dt=0.01, **meta):
    """A synthetic execution: hand and object heights (m) per tick, both fingertips' contact per tick."""
    n = len(ee_z)
    ee = np.zeros((n, 6))
    ee[:, 0], ee[:, 2], ee[:, 3] = 0.5, ee_z, math.pi
    obj = np.zeros((n, 6))
    obj[:, 0], obj[:, 2] = 0.5, obj_z
    contact = np.repeat(np.asarray(in_contact, dtype=bool)[:, None], 2, axis=1)
    grip = np.where(contact, 2.0, 0.0)
    return Execution(t_s=dt * np.arange(1, n + 1), ee_pose=ee, object_pose=obj, desired_pose=ee, grip_cmd_n=grip,
                     grip_measured_n=grip, grip_true_n=grip, in_contact=contact, force_mode=contact[:, 0],
                     object_mass_kg=np.full(n, 0.2), meta={"rest_z_m": REST_Z, "liftoff_t_s": 0.1, **meta})


def _lift_then(rise_m, slide_m, n=200):
    """Rest 10 ticks, lift by ``rise_m`` over 50 ticks, then the object slides ``slide_m`` down in the hand."""
    lift = np.concatenate([np.zeros(10), np.linspace(0, rise_m, 50), np.full(n - 60, rise_m)])
    slide = np.concatenate([np.zeros(100), np.linspace(0, slide_m, 20), np.full(n - 120, slide_m)])
    return 0.08 + lift, REST_Z + lift - slide


def test_a_slide_in_the_hand_is_reported_in_mm_and_is_no_drop_below_the_rule():
    ee_z, obj_z = _lift_then(0.1, 0.007)
    verdict = judge_drop(_execution(ee_z, obj_z, np.ones(200)), TASK)
    assert verdict["carry_slip_mm"] == pytest.approx(7.0, abs=1e-9)
    assert verdict["dropped"] is False and verdict["drop_reason"] is None


def test_a_slide_past_drop_m_is_a_drop_when_it_happens():
    ee_z, obj_z = _lift_then(0.1, 0.03)
    verdict = judge_drop(_execution(ee_z, obj_z, np.ones(200)), TASK)
    assert verdict["dropped"] is True and verdict["drop_reason"] == "slid out of the hand"
    assert 1.1 < verdict["drop_t_s"] < 1.2  # the slide passes 20 mm two thirds of the way through ticks 100-120
    assert judge_drop(_execution(ee_z, obj_z, np.ones(200)), TASK, DropRule(drop_m=0.05))["dropped"] is False


def test_an_object_that_leaves_the_fingers_in_the_air_is_dropped_but_a_contact_flicker_is_not():
    ee_z, obj_z = _lift_then(0.1, 0.0)
    contact = np.ones(200)
    contact[150:153] = 0  # three ticks (30 ms) without both fingertips: a flicker
    assert judge_drop(_execution(ee_z, obj_z, contact), TASK)["dropped"] is False
    contact[150:160] = 0
    verdict = judge_drop(_execution(ee_z, obj_z, contact), TASK)
    assert verdict["dropped"] is True and verdict["drop_reason"] == "left the fingers in the air"


def test_a_release_on_the_table_is_placed_and_never_lifted_is_neither():
    ee_z, obj_z = _lift_then(0.1, 0.0, n=300)
    down = np.clip(np.arange(300) - 200, 0, 50) / 50 * 0.1  # back down to the table over ticks 200-250
    contact = np.arange(300) < 270  # released on the table
    run = _execution(ee_z - down, obj_z - down, contact)
    verdict = judge_place(run, TASK, [0.5, 0.0], lift_m=0.05, place_tolerance_m=0.02)
    assert verdict["lifted"] and verdict["placed"] and not verdict["dropped"]
    flat = _execution(np.full(100, 0.08), np.full(100, REST_Z), np.ones(100), liftoff_t_s=None)
    verdict = judge_place(flat, TASK, [0.5, 0.0], lift_m=0.05, place_tolerance_m=0.02)
    assert not verdict["lifted"] and not verdict["placed"] and not verdict["dropped"]
    assert verdict["carry_slip_mm"] is None


def test_a_saved_execution_is_judged_again_from_its_file(tmp_path, capsys):
    import dataclasses

    ee_z, obj_z = _lift_then(0.1, 0.03)
    run = _execution(ee_z, obj_z, np.ones(200), task=dataclasses.asdict(TASK))
    path = run.save(tmp_path / "execution.npz")
    again = judge_file(path)
    assert again["dropped"] is True and again["carry_slip_mm"] == pytest.approx(30.0)
    assert main([str(path)]) == 0
    assert "dropped" in capsys.readouterr().out
    with pytest.raises(FileFormatError, match="no such file"):
        judge_file(tmp_path / "missing.npz")
    with pytest.raises(DataError, match="expected 3 ticks"):
        Execution(t_s=np.zeros(3), ee_pose=np.zeros((2, 6)), object_pose=np.zeros((3, 6)),
                  desired_pose=np.zeros((3, 6)), grip_cmd_n=np.zeros((3, 2)), grip_measured_n=np.zeros((3, 2)),
                  grip_true_n=np.zeros((3, 2)), in_contact=np.zeros((3, 2), bool), force_mode=np.zeros(3, bool),
                  object_mass_kg=np.zeros(3))


def _carry_and_open(grasp, open_above_m):
    """A scripted pick-and-place in the robot's frame: lift 0.1 m, carry 0.1 m along +x, come down to
    ``open_above_m`` above the table and open the hand there (the learned force ends)."""
    t = np.linspace(0.0, 7.0, 701)

    def mj(t0, t1):
        x = np.clip((t - t0) / (t1 - t0), 0, 1)
        return x**3 * (10 - 15 * x + 6 * x**2)

    pose = np.tile(grasp, (t.size, 1))
    pose[:, 2] += 0.1 * mj(1.5, 3.0) - (0.1 - open_above_m) * mj(4.0, 5.5)
    pose[:, 0] += 0.1 * mj(3.0, 4.0)
    force = np.zeros((t.size, 3))
    force[:, 0] = np.where((t > 0.2) & (t < 6.0), 3.0, 0.0)
    return Trajectory(t, pose, force)


@pytest.mark.slow
@pytest.mark.xdist_group("judge_robot")
@pytest.mark.parametrize("open_above_m, dropped", [(0.05, True), (0.0, False)])
def test_a_hand_that_opens_above_the_target_drops_the_cup_and_one_that_sets_it_down_places_it(
        compose, open_above_m, dropped):
    from forcelfd import registry
    from forcelfd.experiments.episode import DemonstratedGrip, EpisodePlan, run_episode
    from forcelfd.task import task_from_config

    cfg = compose(["+experiment=pickplace", "robot.start=around"])
    task = task_from_config(cfg.task)
    with registry.build("robot", cfg.robot) as robot:
        robot.reset(task, 0)
        rtraj = _carry_and_open(robot.grasp_pose(), open_above_m)
        rec = run_episode(robot, task, rtraj, DemonstratedGrip(), EpisodePlan(approach_s=0.1, hold_s=None), seed=0)
    target = np.asarray(task.object.xy_m) + [0.1, 0.0]
    verdict = judge_place(rec.execution(task), task, target, lift_m=0.05, place_tolerance_m=0.02)
    assert verdict["lifted"]
    assert verdict["dropped"] is dropped and verdict["placed"] is not dropped
    assert verdict["place_error_m"] < 0.02  # a dropped cup lands near the target: the old rule called it placed
    if dropped:
        assert verdict["drop_reason"] == "left the fingers in the air" and verdict["carry_slip_mm"] > 20.0
    else:
        assert verdict["carry_slip_mm"] < 5.0


def test_the_online_monitor_decides_as_the_judge_of_the_whole_record():
    """The Gymnasium environment's DropMonitor, fed tick by tick, agrees with judge_drop of every prefix."""
    from forcelfd.judge import DropMonitor

    rng = np.random.default_rng(0)
    for _ in range(40):
        ee_z, obj_z = _lift_then(rng.uniform(0.0, 0.1), rng.uniform(0.0, 0.04))
        if rng.random() < 0.5:
            obj_z[rng.integers(100, 190):] = REST_Z  # lands on the table
        contact = np.ones(200)
        start = rng.integers(60, 190)
        contact[start:start + rng.integers(1, 15)] = 0
        run = _execution(ee_z, obj_z, contact, liftoff_t_s=[0.1, 0.3, None][rng.integers(3)])
        end = int(rng.integers(1, 200))
        monitor = DropMonitor(TASK, REST_Z)
        for i in range(end):
            monitor.update(run.t_s[i], run.ee_pose[i], run.object_pose[i], run.in_contact[i], run.meta["liftoff_t_s"])
        want = judge_drop(run, TASK, end=end)
        assert (monitor.dropped, monitor.drop_t_s, monitor.drop_reason) == \
            (want["dropped"], want["drop_t_s"], want["drop_reason"])
        assert monitor.carry_slip_mm == pytest.approx(want["carry_slip_mm"], abs=1e-9) or \
            monitor.carry_slip_mm is want["carry_slip_mm"] is None


def test_the_online_crush_rule_is_the_tasks():
    from forcelfd.judge import CrushMonitor
    from forcelfd.task import task_from_config

    task = task_from_config({"object": {"crush_force_n": 3.0, "crush_window_s": 0.05}})
    rng = np.random.default_rng(1)
    for _ in range(50):
        t = 0.01 * np.arange(1, 101)
        grip = np.clip(2.0 + np.cumsum(rng.normal(0.0, 0.3, t.size)), 0.0, None)
        monitor = CrushMonitor(task, 0.01)
        for ti, gi in zip(t, grip):
            monitor.update(ti, gi)
        want = task.crush_metrics(t, grip)
        assert (monitor.crushed, monitor.crush_t_s) == (want["crushed"], want["crush_t_s"])
