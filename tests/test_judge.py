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
        monitor, to_end = DropMonitor(TASK, REST_Z), DropMonitor(TASK, REST_Z, DropRule(hold_to_end=True))
        for i in range(end):
            for m in (monitor, to_end):
                m.update(run.t_s[i], run.ee_pose[i], run.object_pose[i], run.in_contact[i], run.meta["liftoff_t_s"])
        want = judge_drop(run, TASK, end=end)
        assert (monitor.dropped, monitor.drop_t_s, monitor.drop_reason) == \
            (want["dropped"], want["drop_t_s"], want["drop_reason"])
        to_end.finish()  # the hold ends at ``end``: the same verdict as the judge of the whole record
        want = judge_drop(run, TASK, DropRule(hold_to_end=True), end=end)
        assert (to_end.dropped, to_end.drop_t_s, to_end.drop_reason) == \
            (want["dropped"], want["drop_t_s"], want["drop_reason"])
        assert monitor.carry_slip_mm == pytest.approx(want["carry_slip_mm"], abs=1e-9) or \
            monitor.carry_slip_mm is want["carry_slip_mm"] is None


def _slides_onto_the_table(rise_m=0.017):
    """Lifted ``rise_m`` (below drop_m), then the object slides down in the hand onto the table and the fingers,
    still closed above it, lose it there: the cup_water paper preset's failure at 0.3 kg, friction 0.7."""
    n = 200  # the fingers slide 33 mm up the cup before it lifts off, then carry it up rise_m
    lift = np.concatenate([np.zeros(40), np.linspace(0, rise_m, 20), np.full(n - 60, rise_m)])
    ee_z = 0.08 + np.concatenate([np.zeros(10), np.linspace(0, 0.05 - rise_m, 30), 0.05 - rise_m + lift[40:]])
    obj_z = REST_Z + lift
    obj_z[140:160] = REST_Z + np.linspace(rise_m, 0.0, 20)
    obj_z[160:] = REST_Z
    contact = np.ones(n)
    contact[165:] = 0
    return _execution(ee_z, obj_z, contact, liftoff_t_s=0.42)


def test_a_hold_that_ends_with_the_object_on_the_table_is_a_drop_of_a_hold_to_its_end():
    """hold_to_end (cup_water, the env's hold): a cup that slid out onto the table from below drop_m is dropped
    where its last stretch out of the hand began; a task with a set-down (the default rule) does not say so."""
    from forcelfd.judge import NOT_HELD_AT_END, DropMonitor

    run = _slides_onto_the_table()
    assert judge_drop(run, TASK)["dropped"] is False  # 17 mm: below drop_m, and never lost in the air
    held = judge_drop(run, TASK, DropRule(hold_to_end=True))
    assert held["dropped"] is True and held["drop_reason"] == NOT_HELD_AT_END
    # the last tick held in the air: the object's base still above_table_m over the table, both fingertips on it
    assert held["drop_t_s"] == pytest.approx(run.t_s[np.flatnonzero(run.object_pose[:, 2] > REST_Z + 0.01)[-1] + 1])
    ee_z, obj_z = _lift_then(0.1, 0.007)
    assert judge_drop(_execution(ee_z, obj_z, np.ones(200)), TASK, DropRule(hold_to_end=True))["dropped"] is False
    monitor = DropMonitor(TASK, REST_Z, DropRule(hold_to_end=True))
    for i in range(len(run.t_s)):
        monitor.update(run.t_s[i], run.ee_pose[i], run.object_pose[i], run.in_contact[i], run.meta["liftoff_t_s"])
    assert monitor.dropped is False and monitor.finish() is True
    assert (monitor.drop_t_s, monitor.drop_reason) == (held["drop_t_s"], held["drop_reason"])


def test_a_saved_hold_is_judged_again_with_its_rule(tmp_path, capsys):
    """An execution whose meta says hold_to_end (cup_water saves so) is judged again with it; --hold-to-end asks
    for it on a file that does not say so."""
    run = _slides_onto_the_table()
    Execution(**{**run.__dict__, "meta": {**run.meta, "task": {}, "hold_to_end": True}}).save(tmp_path / "hold.npz")
    assert judge_file(tmp_path / "hold.npz")["dropped"] is True
    Execution(**{**run.__dict__, "meta": {**run.meta, "task": {}}}).save(tmp_path / "plain.npz")
    assert judge_file(tmp_path / "plain.npz")["dropped"] is False
    assert main([str(tmp_path / "plain.npz"), "--hold-to-end"]) == 0
    assert "was not held in the air at the end" in capsys.readouterr().out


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
